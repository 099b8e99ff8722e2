"""Least trimmed squares regression: FAST-LTS with robustbase's ``ltsReg`` corrections.

:ref:`theory-start` (the thesis' "further research", T 4.3, T 139-142).
"""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
from scipy import special

from ..._linalg import GRAM_RCOND
from ._kernels import concentrate, independent_subsets, subset_normal_fits
from ._results import OUTLIER_CUTOFF, RegressionData, RobustRegressionResults, reweighted_fit

__all__ = ["LTS", "ltscnp2", "ltscnp2_rew", "SubsetError"]

#: Use every elemental subset when there are at most this many of them.
EXHAUSTIVE_LIMIT = 10_000
#: Nested-subsample parameters of FAST-LTS (robustbase: nmini = 300, kmini = 5).
_N_MINI, _K_MINI = 300, 5
_N_BEST = 10
#: Elemental starts drawn at a time when the search stops adaptively (``confidence``).
START_BATCH = 25
#: Relative threshold of :func:`._kernels.independent_subsets` (a kept row's component
#: orthogonal to the rows before it, relative to its norm, on standardised columns).
INDEPENDENCE_TOL = 1e-4


class SubsetError(ValueError):
    """No nonsingular elemental subset was found (the design is, or is nearly, singular)."""

# Small-sample factors of robustbase ``LTScnp2`` / ``LTScnp2.rew``: fp(n) = 1 - exp(c) / n^e.
# [p == 0], [p == 1 with / without intercept] as ((c500, e500), (c875, e875)); for p > 1
# the (alfaq, betaq, qwaarden) pairs of the 0.5 and 0.875 fits, with / without intercept.
_CNP2 = {
    "raw": {
        "p0": ((0.262024211897096, 0.604756680630497), (-0.351584646688712, 1.01646567502486)),
        "p1": {
            True: ((0.630869217886906, 0.650789250442946), (0.565065391014791, 1.03044199012509)),
            False: (
                (-0.0181777452315321, 0.697629772271099),
                (-0.310122738776431, 1.06241615923172),
            ),
        },
        "pq": {
            True: (
                (
                    (-0.746945886714663, 0.56264937192689, 3),
                    (-0.535478048924724, 0.543323462033445, 5),
                ),
                (
                    (-0.458580153984614, 1.12236071104403, 3),
                    (-0.267178168108996, 1.1022478781154, 5),
                ),
            ),
            False: (
                (
                    (-0.487338281979106, 0.405511279418594, 3),
                    (-0.340762058011, 0.37972360544988, 5),
                ),
                (
                    (-0.251778730491252, 0.883966931611758, 3),
                    (-0.146660023184295, 0.86292940340761, 5),
                ),
            ),
        },
    },
    "rew": {
        "p0": ((1.11098143415027, 1.5182890270453), (-0.66046776772861, 0.88939595831888)),
        "p1": {
            True: ((1.58609654199605, 1.46340162526468), (0.391653958727332, 1.03167487483316)),
            False: ((0.6329852387657, 1.40361879788014), (-0.642240988645469, 0.926325452943084)),
        },
        "pq": {
            True: (
                (
                    (-0.773365715932083, 2.02013996406346, 3),
                    (-0.337571678986723, 2.02037467454833, 5),
                ),
                (
                    (-0.474174840843602, 1.39681715704956, 3),
                    (-0.276640353112907, 1.42543242287677, 5),
                ),
            ),
            False: (
                (
                    (-0.417574780492848, 1.83958876341367, 3),
                    (-0.175753709374146, 1.8313809497999, 5),
                ),
                (
                    (-0.267522855927958, 1.17559984533974, 3),
                    (-0.161200683014406, 1.21675019853961, 5),
                ),
            ),
        },
    },
}


def _cnp2(table: dict, p: int, intercept: bool, n: int, alpha: float) -> float:
    if not 0.5 <= alpha <= 1.0:
        raise ValueError(f"alpha must be in [0.5, 1], got {alpha}")
    q = p - 1 if intercept else p
    if q == 0:
        coef = table["p0"]
    elif q == 1:
        coef = table["p1"][intercept]
    else:  # fit log(-alfaq / q^betaq) = c - e log(qwaarden q^2) through the two points
        coef = []
        for pair in table["pq"][intercept]:
            a_mat = np.array([[1.0, -math.log(w * q**2)] for _, _, w in pair])
            rhs = np.array([math.log(-a / q**b) for a, b, _ in pair])
            coef.append(tuple(np.linalg.solve(a_mat, rhs)))
    fp500, fp875 = (1.0 - math.exp(c) / n**e for c, e in coef)
    if alpha <= 0.875:
        fp = fp500 + (fp875 - fp500) / 0.375 * (alpha - 0.5)
    else:
        fp = fp875 + (1.0 - fp875) / 0.125 * (alpha - 0.875)
    return float(1.0 / (math.sqrt(fp) if q == 0 else fp))


def ltscnp2(p: int, intercept: bool, n: int, alpha: float) -> float:
    """Small-sample correction of the raw LTS scale (robustbase ``LTScnp2``).

    Parameters
    ----------
    p : int
        Number of coefficients, intercept included.
    intercept : bool
        Whether one of them is an intercept.
    n : int
        Number of observations.
    alpha : float
        Coverage in [0.5, 1] (``h = h.alpha.n(alpha, n, p)``).

    Returns
    -------
    float
        The factor ``1 / fp(alpha, n)`` multiplying the consistency-corrected scale.

    Examples
    --------
    >>> round(ltscnp2(4, True, 21, 0.5), 4)
    1.8842
    """
    return _cnp2(_CNP2["raw"], p, intercept, n, alpha)


def ltscnp2_rew(p: int, intercept: bool, n: int, alpha: float) -> float:
    """Small-sample correction of the reweighted LTS scale (robustbase ``LTScnp2.rew``).

    Same arguments as :func:`ltscnp2`.

    Examples
    --------
    >>> round(ltscnp2_rew(4, True, 21, 0.5), 4)
    1.1447
    """
    return _cnp2(_CNP2["rew"], p, intercept, n, alpha)


def _consistency(h: int | float, n: int) -> float:
    """``1 / sqrt(1 - 2n / (h / q) phi(q))``, ``q = qnorm((h + n) / 2n)`` (= sqrt(.MCDcons));
    1 for ``h >= n`` (nothing trimmed)."""
    if h >= n:
        return 1.0
    q = float(special.ndtri((h + n) / (2.0 * n)))  # the normal quantile, as stats.norm.ppf
    pdf = math.exp(-0.5 * q * q) / math.sqrt(2.0 * math.pi)
    return 1.0 / math.sqrt(1.0 - 2.0 * n / (h / q) * pdf)


def _subset_fits(x: np.ndarray, y: np.ndarray, idx: np.ndarray):
    """Least squares on each row-subset ``idx`` (K, m): coefficients (K, p), full-rank flags.

    Subsets whose Gram matrix ``X_Sᵀ X_S`` has a condition number below ``1 / GRAM_RCOND``
    are solved by the normal equations (compiled, :func:`._kernels.subset_normal_fits`);
    the others by SVD (:func:`_svd_fits`, minimum-norm when rank-deficient).
    """
    idx = np.ascontiguousarray(idx, dtype=np.int64)  # one compiled signature
    beta, good = subset_normal_fits(x, y, idx, GRAM_RCOND)
    full = np.ones(idx.shape[0], dtype=bool)
    if not good.all():
        beta[~good], full[~good] = _svd_fits(x[idx[~good]], y[idx[~good]])
    return beta, full


def _svd_fits(xs: np.ndarray, ys: np.ndarray):
    """Minimum-norm least squares of each ``xs[k] β = ys[k]`` by SVD, full-rank flags."""
    u, s, vt = np.linalg.svd(xs, full_matrices=False)
    tol = s[:, :1] * max(xs.shape[1:]) * np.finfo(float).eps
    full = np.all(s > tol, axis=1)
    s_inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
    uty = np.einsum("kmp,km->kp", u, ys)
    return np.einsum("kqp,kq->kp", vt, s_inv * uty), full


def _trimmed(x, y, beta, h):
    """The h smallest squared residuals of each fit: subsets (K, h) and objectives (K,)."""
    r2 = (y[None, :] - beta @ x.T) ** 2
    idx = np.argpartition(r2, h - 1, axis=1)[:, :h]
    return idx, np.take_along_axis(r2, idx, axis=1).sum(axis=1)


def c_steps(x, y, h: int, beta: np.ndarray, n_steps: int | None = 2, max_iter: int = 500):
    """Concentration steps of FAST-LTS (Rousseeuw & Van Driessen 2006).

    Each step refits least squares on the ``h`` rows with the smallest squared residuals;
    the trimmed sum of squares never increases. Compiled (:func:`._kernels.concentrate`),
    one start at a time; a start whose Gram matrix becomes ill-conditioned is redone by
    :func:`_c_steps_numpy` (SVD fits).

    Parameters
    ----------
    x : ndarray, shape (n, p)
    y : ndarray, shape (n,)
    h : int
        Coverage.
    beta : ndarray, shape (K, p)
        Starting coefficients.
    n_steps : int or None
        Number of steps, or None to iterate until the h-subsets no longer change.
    max_iter : int
        Cap on the steps when ``n_steps`` is None.

    Returns
    -------
    beta : ndarray, shape (K, p)
    objective : ndarray, shape (K,)
        Sum of the h smallest squared residuals of each returned fit.
    subset : ndarray, shape (K, h)
        Sorted h-subset of each fit.
    """
    x = np.ascontiguousarray(x, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    start = np.ascontiguousarray(beta, dtype=float)
    out, obj, idx, good = concentrate(
        x, y, int(h), start, -1 if n_steps is None else int(n_steps), int(max_iter), GRAM_RCOND
    )
    if not good.all():
        bad = ~good
        out[bad], obj[bad], idx[bad] = _c_steps_numpy(x, y, h, start[bad], n_steps, max_iter)
    return out, obj, idx


def _c_steps_numpy(x, y, h: int, beta: np.ndarray, n_steps: int | None, max_iter: int):
    """:func:`c_steps` vectorised over the starts, SVD fits for ill-conditioned subsets."""
    idx, obj = _trimmed(x, y, beta, h)
    idx = np.sort(idx, axis=1)
    for _ in range(max_iter if n_steps is None else n_steps):
        beta = _subset_fits(x, y, idx)[0]
        new_idx, obj = _trimmed(x, y, beta, h)
        new_idx = np.sort(new_idx, axis=1)
        if n_steps is None and np.array_equal(new_idx, idx):
            break
        idx = new_idx
    return beta, obj, idx


def elemental_fits(x, y, n_starts: int, rng: np.random.Generator, exhaustive: bool):
    """Coefficients of elemental (p-row) fits: all subsets or ``n_starts`` random ones.

    Singular subsets are dropped. Random ones are redrawn (up to ten rounds) while at
    least half of a round is nonsingular; otherwise (and when no subset of an exhaustive
    search is nonsingular) the missing starts are drawn by :func:`independent_fits`,
    which is nonsingular by construction. May return no fit (a singular design).
    """
    n, p = x.shape
    if exhaustive:
        beta, full = _subset_fits(x, y, np.array(list(combinations(range(n), p))))
        if full.any():
            return beta[full]
        return independent_fits(x, y, n_starts, rng)
    found: list[np.ndarray] = []
    need = n_starts
    for _ in range(10):
        idx = np.argpartition(rng.random((need, n)), p - 1, axis=1)[:, :p]
        beta, full = _subset_fits(x, y, idx)
        found.append(beta[full])
        good = int(full.sum())
        if 2 * good < need:
            found.append(independent_fits(x, y, need - good, rng))
            break
        need -= good
        if need <= 0:
            break
    return np.concatenate(found)


def independent_fits(x, y, n_starts: int, rng: np.random.Generator):
    """Elemental fits on rank-revealing random subsets (:func:`._kernels.independent_subsets`).

    Each subset takes, from a random ordering of the rows, the first ``p`` rows that are
    linearly independent of those before (columns standardised for the test): on a
    staircase input, where a random subset almost never holds the few rows around the
    steps that make the design nonsingular, every start is still an elemental fit.
    """
    n, p = x.shape
    scale = np.std(x, axis=0)
    scale = np.where(scale > 0, scale, np.max(np.abs(x), axis=0))
    xs = x / np.where(scale > 0, scale, 1.0)
    order = np.argsort(rng.random((n_starts, n)), axis=1)
    idx, found = independent_subsets(xs, order, INDEPENDENCE_TOL)
    if not found.any():
        return np.empty((0, p))
    beta, full = _subset_fits(x, y, idx[found])
    return beta[full]


def _stepped_starts(x, y, h: int, n_starts: int, rng, exhaustive: bool, confidence):
    """Elemental starts after two C-steps, ``(beta, objective)``: ``n_starts`` of them
    (or every subset), or, with ``confidence``, batches of ``START_BATCH`` until
    :func:`required_starts` of the best fit so far are drawn (at most ``n_starts``)."""
    if confidence is None or exhaustive:
        starts = elemental_fits(x, y, n_starts, rng, exhaustive)
        if not starts.size:
            return starts, np.empty(0)
        return c_steps(x, y, h, starts)[:2]
    betas, objs, drawn = [], [], 0
    best, best_obj = None, math.inf
    while drawn < n_starts:
        size = min(START_BATCH, n_starts - drawn)
        drawn += size
        starts = elemental_fits(x, y, size, rng, False)
        if starts.size:
            beta, obj, _ = c_steps(x, y, h, starts)
            betas.append(beta)
            objs.append(obj)
            if obj.min() < best_obj:
                best, best_obj = beta[np.argmin(obj)], obj.min()
            if best is not None and drawn >= required_starts(x, y, h, best, confidence):
                break
    if not betas:
        return np.empty((0, x.shape[1])), np.empty(0)
    return np.concatenate(betas), np.concatenate(objs)


def required_starts(x, y, h: int, beta, confidence: float) -> float:
    """RANSAC's number of random elemental subsets that holds, with probability
    ``confidence``, one free of outliers: ``log(1 − confidence) / log(1 − wᵖ)``, ``w`` the
    share of rows within ``OUTLIER_CUTOFF`` scales of the fit ``beta`` (scale: the
    consistency-corrected root mean of its ``h`` smallest squared residuals).

    Examples
    --------
    >>> import numpy as np
    >>> x = np.column_stack([np.ones(100), np.arange(100.0)])
    >>> y = 1.0 + 2.0 * x[:, 1] + np.where(np.arange(100) < 20, 50.0, 0.0)
    >>> y[20:] += np.random.default_rng(0).normal(size=80)
    >>> n = required_starts(x, y, 51, np.array([1.0, 2.0]), 0.999)   # w = 0.8, p = 2
    >>> bool(np.isclose(n, np.log(0.001) / np.log(1 - 0.8**2)))
    True
    """
    n, p = x.shape
    r2 = (y - x @ beta) ** 2
    scale2 = np.partition(r2, h - 1)[:h].mean() * _consistency(h, n) ** 2
    w = float(np.mean(r2 <= OUTLIER_CUTOFF**2 * scale2))
    clean = w**p
    if clean >= 1.0:
        return 1.0
    if clean <= 0.0:
        return math.inf
    return math.log1p(-confidence) / math.log1p(-clean)


def best_distinct(beta, obj, k: int = _N_BEST):
    """The ``k`` fits with the smallest objective, duplicates removed."""
    order = np.argsort(obj, kind="stable")
    kept, seen = [], set()
    for i, row in zip(order, np.round(beta[order], 10).tolist(), strict=True):
        if tuple(row) not in seen:  # rows equal to 10 decimals count once
            seen.add(tuple(row))
            kept.append(i)
            if len(kept) == k:
                break
    return beta[kept]


_NO_SUBSET = (
    "lts found no nonsingular elemental subset among the {n} rows (p = {p}): the design is "
    "(nearly) singular"
)


class LTS:
    """Least trimmed squares regression (FAST-LTS), statsmodels style.

    Minimises ``sum_{i<=h} r²_(i)`` (the ``h`` smallest squared residuals), then applies
    robustbase ``ltsReg``'s reweighting step (:ref:`theory-start`).

    Parameters
    ----------
    endog : array_like, shape (N,)
        Response; rows with NaN in endog or exog are left out (missing).
    exog : array_like, shape (N, p)
        Regressors; add a constant column yourself for an intercept.
    h : int, optional
        Coverage, ``(n + p + 1) // 2 <= h <= n``; default ``(n + p + 1) // 2``
        (breakdown point ~ 50 %, robustbase ``alpha = 0.5``).

    References
    ----------
    .. [1] P. J. Rousseeuw and K. Van Driessen, "Computing LTS regression for large data
       sets", *Data Mining and Knowledge Discovery* 12, 29–45, 2006.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x = np.column_stack([np.ones(60), rng.normal(size=60)])
    >>> y = x @ [1.0, 2.0] + 0.1 * rng.normal(size=60)
    >>> y[:20] += 50.0
    >>> res = LTS(y, x).fit(random_state=0)
    >>> np.round(res.params, 1)
    array([1., 2.])
    >>> int(res.outliers[:20].sum())
    20
    """

    def __init__(self, endog, exog, *, h: int | None = None):
        self.data = RegressionData(endog, exog)
        n, p = self.data.nobs, self.data.k_exog
        low = (n + p + 1) // 2
        if h is None:
            self.h, self.alpha = low, 0.5
        else:
            if isinstance(h, bool) or not isinstance(h, int | np.integer):
                raise TypeError(f"h must be an integer, got {h!r}")
            if not low <= h <= n:
                raise ValueError(f"h must be in [{low}, {n}] for n = {n}, p = {p}, got {h}")
            self.h = int(h)
            self.alpha = (self.h - 2 * low + n) / (2.0 * (n - low))

    def _search(self, n_starts: int, rng: np.random.Generator, exhaustive: bool,
                confidence: float | None):
        x, y, h = self.data.exog, self.data.endog, self.h
        n, p = x.shape
        if n < 2 * _N_MINI:
            beta, obj = _stepped_starts(x, y, h, n_starts, rng, exhaustive, confidence)
            if not beta.size:
                raise SubsetError(_NO_SUBSET.format(n=n, p=p))
            return best_distinct(beta, obj)
        # nested subsamples: k groups of a merged subsample of at most 1500 rows
        k = min(_K_MINI, n // _N_MINI)
        merged = rng.permutation(n)[: min(n, _N_MINI * _K_MINI)]
        kept = []
        for group in np.array_split(merged, k):
            hg = math.ceil(group.size * h / n)
            beta, obj = _stepped_starts(
                x[group], y[group], hg, max(n_starts // k, 1), rng, False, confidence
            )
            if beta.size:
                kept.append(best_distinct(beta, obj))
        if not kept:  # every subsample singular: elemental starts on all rows
            starts = independent_fits(x, y, n_starts, rng)
            if not starts.size:
                raise SubsetError(_NO_SUBSET.format(n=n, p=p))
            kept.append(starts)
        hm = math.ceil(merged.size * h / n)
        beta, obj, _ = c_steps(x[merged], y[merged], hm, np.concatenate(kept))
        return best_distinct(beta, obj)

    def fit(
        self,
        n_starts: int = 500,
        random_state=None,
        exhaustive: bool | None = None,
        max_iter: int = 500,
        confidence: float | None = None,
    ) -> RobustRegressionResults:
        """Run FAST-LTS and the reweighting step.

        Parameters
        ----------
        n_starts : int
            Random elemental starts (each followed by two C-steps; the best 10 are
            iterated to convergence).
        random_state : None, int or numpy.random.Generator
            Seed; the fit is deterministic for a given seed.
        exhaustive : bool, optional
            Use every elemental subset; default when there are at most 10 000 of them.
        max_iter : int
            Cap on the C-steps of the final iterations.
        confidence : float in (0, 1), optional
            Stop drawing starts (at most ``n_starts``, in batches of ``START_BATCH``)
            once, with this probability, one of them was an elemental subset free of
            outliers: RANSAC's adaptive bound ``N >= log(1 − confidence) / log(1 − wᵖ)``
            with ``w`` the inlier share of the best fit so far (Hartley & Zisserman
            2004, § 4.7.1). None (default): all ``n_starts``, as robustbase. An
            exhaustive search uses every subset regardless.

        Returns
        -------
        RobustRegressionResults
            ``params``, ``scale``, ``bse``, ``cov_params()`` of the reweighted fit (least
            squares on the rows with ``|r / raw_scale| <= 2.2414``), ``raw_params``,
            ``raw_scale``, ``objective``, ``best_subset``, ``h``; ``weights`` are those of
            the reweighted fit and ``outliers`` the rows with
            ``|r / scale| > 2.2414`` under it (robustbase's ``lts.wt == 0``).
        """
        if isinstance(n_starts, bool) or not isinstance(n_starts, int | np.integer):
            raise TypeError(f"n_starts must be a positive integer, got {n_starts!r}")
        if n_starts < 1:
            raise ValueError(f"n_starts must be >= 1, got {n_starts}")
        if confidence is not None and (
            isinstance(confidence, bool)
            or not isinstance(confidence, int | float | np.integer | np.floating)
            or not 0.0 < confidence < 1.0
        ):
            raise ValueError(f"confidence must be None or a number in (0, 1), got {confidence!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, int | np.integer) or max_iter < 0:
            raise ValueError(f"max_iter must be an integer >= 0, got {max_iter!r}")
        rng = np.random.default_rng(random_state)
        d, h = self.data, self.h
        n, p = d.nobs, d.k_exog
        if exhaustive is None:
            exhaustive = math.comb(n, p) <= EXHAUSTIVE_LIMIT
        beta, obj, subset = c_steps(
            d.exog,
            d.endog,
            h,
            self._search(n_starts, rng, exhaustive, confidence),
            n_steps=None,
            max_iter=max_iter,
        )
        best = int(np.argmin(obj))
        raw = reweighted_fit(d, np.isin(np.arange(n), subset[best]), "LTS")
        r_raw = d.endog - d.exog @ raw.params
        objective = float(np.sort(r_raw**2)[:h].sum())
        intercept = d.k_constant > 0
        raw_scale = (
            math.sqrt(objective / h) * _consistency(h, n) * ltscnp2(p, intercept, n, self.alpha)
        )
        extra = dict(
            raw_params=raw.params,
            raw_scale=raw_scale,
            objective=objective,
            best_subset=np.flatnonzero(d.ok)[subset[best]],
            h=h,
        )
        if raw_scale < 1e-7:  # exact fit of more than h points
            inl = np.abs(r_raw) <= 1e-7
            cov = np.zeros((p, p))
            return RobustRegressionResults(d, "lts", raw.params, 0.0, inl, ~inl, cov, **extra)
        inl = np.abs(r_raw / raw_scale) <= OUTLIER_CUTOFF
        rew = reweighted_fit(d, inl, "LTS")
        r = d.endog - d.exog @ rew.params
        m = int(inl.sum())
        scale = math.sqrt(np.sum(r[inl] ** 2) / (m - 1))
        if m < n:
            scale *= _consistency(m, n) * ltscnp2_rew(p, intercept, n, self.alpha)
        out = np.abs(r / scale) > OUTLIER_CUTOFF
        extra["inlier_scale"] = math.sqrt(rew.scale)
        return RobustRegressionResults(
            d, "lts", rew.params, scale, inl, out, rew.cov_params(), **extra
        )
