"""Least median of squares regression (Rousseeuw 1984) with a Chebyshev refinement.

:ref:`theory-start`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linprog

from .._scale import MAD_TO_SIGMA
from ._results import RegressionData, RobustRegressionResults, reweighted_fit
from .lts import EXHAUSTIVE_LIMIT, SubsetError, best_distinct, elemental_fits

__all__ = ["LMS"]

#: Rousseeuw & Leroy's cut-off for the reweighted least squares after LMS.
LMS_CUTOFF = 2.5


def _hth(x, y, beta, h):
    """The h-th smallest squared residual of each fit in ``beta`` (K, p)."""
    r2 = (y[None, :] - beta @ x.T) ** 2
    return np.partition(r2, h - 1, axis=1)[:, h - 1]


def _chebyshev(x, y):
    """Minimax (L-infinity) fit: minimise t subject to |y - x beta| <= t."""
    m, p = x.shape
    a_ub = np.block([[x, -np.ones((m, 1))], [-x, -np.ones((m, 1))]])
    cost = np.r_[np.zeros(p), 1.0]
    bounds = [(None, None)] * p + [(0, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=np.r_[y, -y], bounds=bounds, method="highs")
    return res.x[:p] if res.status == 0 else None


def _refine(x, y, beta, h, max_iter):
    """Descend from ``beta``: Chebyshev fit of the h rows with the smallest residuals.

    The new h-th ordered squared residual is at most the minimax value on those rows, which
    is at most the old one, so the objective never increases.
    """
    obj = _hth(x, y, beta[None], h)[0]
    for _ in range(max_iter):
        rows = np.argpartition((y - x @ beta) ** 2, h - 1)[:h]
        cand = _chebyshev(x[rows], y[rows])
        if cand is None:
            break
        new = _hth(x, y, cand[None], h)[0]
        if not new < obj * (1 - 1e-12):
            break
        beta, obj = cand, new
    return beta, obj


class LMS:
    """Least median of squares regression, statsmodels style.

    Minimises the ``h``-th ordered squared residual ``r²_(h)``,
    ``h = n // 2 + (p + 1) // 2`` (Rousseeuw & Leroy 1987), over elemental fits, refines
    the best ones by Chebyshev fits of their ``h`` best rows, then reweights: least
    squares on the rows with ``|r / s0| <= 2.5`` where
    ``s0 = 1.4826 (1 + 5 / (n - p)) sqrt(r²_(h))``.

    Parameters
    ----------
    endog : array_like, shape (N,)
        Response; rows with NaN are left out.
    exog : array_like, shape (N, p)
        Regressors; add a constant column yourself for an intercept.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> x = np.column_stack([np.ones(60), rng.normal(size=60)])
    >>> y = x @ [1.0, 2.0] + 0.1 * rng.normal(size=60)
    >>> y[:20] += 50.0
    >>> res = LMS(y, x).fit(random_state=0)
    >>> np.round(res.params, 1)
    array([1., 2.])
    """

    def __init__(self, endog, exog):
        self.data = RegressionData(endog, exog)
        n, p = self.data.nobs, self.data.k_exog
        self.h = n // 2 + (p + 1) // 2

    def fit(
        self,
        n_starts: int = 3000,
        random_state=None,
        exhaustive: bool | None = None,
        n_refine: int = 10,
        max_iter: int = 50,
    ) -> RobustRegressionResults:
        """Search elemental fits, refine, reweight.

        Parameters
        ----------
        n_starts : int
            Random elemental fits (all of them if there are at most 10 000 subsets).
        random_state : None, int or numpy.random.Generator
            Seed; deterministic for a given seed.
        exhaustive : bool, optional
            Force or forbid the full enumeration of elemental subsets.
        n_refine : int
            Number of best elemental fits that are refined.
        max_iter : int
            Chebyshev refinement steps per fit.

        Returns
        -------
        RobustRegressionResults
            ``raw_params`` (LMS), ``raw_scale`` (``s0``), ``objective`` (``r²_(h)``),
            ``best_subset`` (the h rows of smallest residual), ``h``; ``params``,
            ``scale = sqrt(sum w r² / (sum w - p))``, ``bse``, ``cov_params()`` of the
            reweighted least squares; ``outliers`` = ``|r_raw / s0| > 2.5``.
        """
        if isinstance(n_starts, bool) or not isinstance(n_starts, int | np.integer):
            raise TypeError(f"n_starts must be a positive integer, got {n_starts!r}")
        if n_starts < 1:
            raise ValueError(f"n_starts must be >= 1, got {n_starts}")
        rng = np.random.default_rng(random_state)
        d, h = self.data, self.h
        x, y = d.exog, d.endog
        n, p = x.shape
        if exhaustive is None:
            exhaustive = math.comb(n, p) <= EXHAUSTIVE_LIMIT
        beta = elemental_fits(x, y, n_starts, rng, exhaustive)
        if not beta.size:
            raise SubsetError(
                f"lms found no nonsingular elemental subset among the {n} rows (p = {p})"
            )
        cands = [
            _refine(x, y, b, h, max_iter)
            for b in best_distinct(beta, _hth(x, y, beta, h), n_refine)
        ]
        raw_params, objective = min(cands, key=lambda c: c[1])
        r_raw = y - x @ raw_params
        s0 = MAD_TO_SIGMA * (1.0 + 5.0 / (n - p)) * math.sqrt(objective)
        extra = dict(
            raw_params=raw_params,
            raw_scale=s0,
            objective=float(objective),
            best_subset=np.flatnonzero(d.ok)[np.sort(np.argsort(r_raw**2)[:h])],
            h=h,
        )
        if s0 < 1e-7:
            inl = np.abs(r_raw) <= 1e-7
            return RobustRegressionResults(
                d, "lms", raw_params, 0.0, inl, ~inl, np.zeros((p, p)), **extra
            )
        inl = np.abs(r_raw) <= LMS_CUTOFF * s0
        rew = reweighted_fit(d, inl, "LMS")
        r = y - x @ rew.params
        scale = math.sqrt(np.sum(r[inl] ** 2) / (inl.sum() - p))
        extra["inlier_scale"] = math.sqrt(rew.scale)
        return RobustRegressionResults(
            d, "lms", rew.params, scale, inl, ~inl, rew.cov_params(), **extra
        )
