"""Shared data handling and the common results object of the offline estimators.

Every offline estimator (:class:`~robustid.robust.offline.LTS`,
:class:`~robustid.robust.offline.LMS`,
:func:`~robustid.robust.offline.fit_mm`, :func:`~robustid.robust.offline.fit_huber`) returns a
:class:`RobustRegressionResults` with the same attribute names, so callers can switch
methods (:ref:`theory-start`).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np
from scipy import stats
from statsmodels.robust import norms
from statsmodels.robust.robust_linear_model import RLM
from statsmodels.tools.tools import pinv_extended

#: Start of the warning of a reweighting on rank-deficient rows (callers may filter it).
RANK_DEFICIENT = "the reweighted fit's rows are rank deficient"
#: Where :func:`reweighted_fit` reports a rank-deficient reweighting inside
#: :func:`reweighting_notes` (None outside it: it warns).
_NOTES: ContextVar[list[str] | None] = ContextVar("reweighting_notes", default=None)

__all__ = ["RobustRegressionResults", "RegressionData", "OUTLIER_CUTOFF"]

#: ``qnorm(0.9875) = 2.2414``: the hard-rejection cut-off of robustbase's ``ltsReg``.
OUTLIER_CUTOFF = float(stats.norm.ppf(0.9875))


class RegressionData:
    """Validated ``(endog, exog)`` with the rows that are complete (no NaN / inf).

    Parameters
    ----------
    endog : array_like, shape (N,)
        Response.
    exog : array_like, shape (N, p)
        Regressors; a constant column only if the caller adds one (statsmodels style).

    Attributes
    ----------
    endog, exog : ndarray
        The complete rows only, shapes ``(nobs,)`` and ``(nobs, p)``.
    ok : ndarray of bool, shape (N,)
        Which input rows are complete; the results expand back to length ``N``.
    k_constant : int
        Number of constant non-zero columns of ``exog`` (an intercept if >= 1).
    """

    def __init__(self, endog, exog, min_rows_factor: int = 2):
        y = _as_float(endog, "endog")
        x = _as_float(exog, "exog")
        if y.ndim == 2 and y.shape[1] == 1:
            y = y[:, 0]
        if y.ndim != 1:
            raise ValueError(f"endog must be 1-D, got shape {y.shape}")
        if x.ndim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[0] != y.shape[0]:
            raise ValueError(
                f"exog must have shape ({y.shape[0]}, p) to match endog, got shape {x.shape}"
            )
        self.ok = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
        self.endog, self.exog = y[self.ok], x[self.ok]
        self.nobs, self.k_exog = self.exog.shape
        if self.k_exog == 0:
            raise ValueError("exog must have at least one column")
        if self.nobs <= min_rows_factor * self.k_exog:
            raise ValueError(
                f"need more than {min_rows_factor} * p = {min_rows_factor * self.k_exog} complete "
                f"rows for p = {self.k_exog} regressors, got {self.nobs}"
            )
        if np.linalg.matrix_rank(self.exog) < self.k_exog:
            raise ValueError("exog is rank deficient (collinear columns)")
        const = (np.ptp(self.exog, axis=0) == 0) & (self.exog[0] != 0)
        self.k_constant = int(const.sum())

    def expand(self, values: np.ndarray, fill) -> np.ndarray:
        """Return a length-``N`` array with ``values`` on the complete rows, ``fill`` elsewhere."""
        out = np.full(self.ok.shape[0], fill, dtype=np.asarray(values).dtype)
        out[self.ok] = values
        return out


def _as_float(value, name: str) -> np.ndarray:
    if isinstance(value, str | bytes):
        raise TypeError(f"{name} must be a numeric array, got a string")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array") from None


class RobustRegressionResults:
    """Results of a robust linear regression (common to LTS, LMS, MM and Huber).

    Attributes
    ----------
    method : str
        ``"lts"``, ``"lms"``, ``"mm"``, ``"huber"`` (``"+M"`` appended after :meth:`refine`).
    params : ndarray, shape (p,)
        Final coefficients (for LTS / LMS: of the reweighted least-squares fit).
    scale : float
        Robust residual scale of the final fit (consistent for Gaussian errors).
    resid : ndarray, shape (N,)
        ``endog - exog @ params``; NaN on incomplete input rows.
    weights : ndarray, shape (N,)
        Weights of the final fit (0 / 1 for LTS / LMS, IRLS weights for M-fits); 0 on
        incomplete rows.
    outliers : ndarray of bool, shape (N,)
        True where the row is flagged as an outlier; False on incomplete rows.
    nobs : int
        Number of complete rows used.
    raw_params, raw_scale, objective, best_subset, h
        Of the raw high-breakdown fit (LTS / LMS only, else None). ``best_subset`` holds
        indices into the input rows.
    inlier_scale : float or None
        LTS / LMS only: ``sqrt(sum w r² / (sum w - p))``, the least-squares scale of the
        reweighted fit (robustbase ``summary.lts``'s sigma). Unlike ``scale``, whose
        consistency factor assumes that the rejected rows are Gaussian tails, it does
        not grow with the share of real outliers.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid.robust.offline import fit_robust
    >>> x = np.column_stack([np.ones(30), np.arange(30.0)])
    >>> y = x @ [1.0, 0.5]
    >>> y[[3, 17]] = 40.0
    >>> res = fit_robust(y, x, "lts", random_state=0)
    >>> np.round(res.params, 6), np.flatnonzero(res.outliers)
    (array([1. , 0.5]), array([ 3, 17]))
    """

    def __init__(
        self, data: RegressionData, method: str, params, scale, weights, outliers, cov, **raw
    ):
        self.data = data
        self.method = method
        self.params = np.asarray(params, dtype=float)
        self.scale = float(scale)
        self.resid = data.expand(data.endog - data.exog @ self.params, np.nan)
        self.weights = data.expand(np.asarray(weights, dtype=float), 0.0)
        self.outliers = data.expand(np.asarray(outliers, dtype=bool), False)
        self.nobs = data.nobs
        self._cov = np.asarray(cov, dtype=float)
        self.raw_params = raw.get("raw_params")
        self.raw_scale = raw.get("raw_scale")
        self.objective = raw.get("objective")
        self.best_subset = raw.get("best_subset")
        self.h = raw.get("h")
        self.inlier_scale = raw.get("inlier_scale")

    @property
    def bse(self) -> np.ndarray:
        """Standard errors of :attr:`params`, shape (p,)."""
        return np.sqrt(np.diag(self._cov))

    def cov_params(self) -> np.ndarray:
        """Covariance matrix of :attr:`params`, shape (p, p)."""
        return self._cov.copy()

    def refine(self, norm: norms.RobustNorm | None = None, maxiter: int = 50):
        """Efficient M-step from this fit: statsmodels RLM started at ``params``, ``scale``.

        The scale is kept fixed (``update_scale=False``), so with a redescending ``norm``
        the result keeps the breakdown point of the start (an MM-type step).

        Parameters
        ----------
        norm : statsmodels.robust.norms.RobustNorm, optional
            Default ``TukeyBiweight()`` (c = 4.685, 95 % Gaussian efficiency).
        maxiter : int
            IRLS iterations.

        Returns
        -------
        RobustRegressionResults
            With ``method`` ``self.method + "+M"``; the raw fields are carried over.
        """
        if self.scale <= 0:
            return self
        rlm = RLM(self.data.endog, self.data.exog, M=norm or norms.TukeyBiweight())
        res = rlm.fit(
            start_params=self.params, start_scale=self.scale, update_scale=False, maxiter=maxiter
        )
        raw = {
            k: getattr(self, k)
            for k in ("raw_params", "raw_scale", "objective", "best_subset", "h", "inlier_scale")
        }
        return from_rlm(self.data, res, self.method + "+M", **raw)


def from_rlm(data: RegressionData, res, method: str, **raw) -> RobustRegressionResults:
    """Wrap a statsmodels ``RLMResults``; outliers are ``|r| > 2.2414 * scale``."""
    resid = data.endog - data.exog @ res.params
    return RobustRegressionResults(
        data,
        method,
        res.params,
        res.scale,
        res.weights,
        np.abs(resid) > OUTLIER_CUTOFF * res.scale,
        res.cov_params(),
        **raw,
    )


class LeastSquares:
    """Ordinary least squares by the pseudo-inverse, computed as statsmodels'
    ``OLS(endog, exog).fit()`` (its default ``method="pinv"``) computes it, bit for bit,
    without its model and results machinery (which took four fifths of the time of the LTS
    start's two reweighted fits on 2000 samples).

    With ``X⁺`` the pseudo-inverse (singular values below ``1e-15`` of the largest
    dropped), ``params = X⁺ y`` (p,), ``rank`` the numerical rank of ``X``,
    ``scale = ‖y − X params‖² / (n − rank)`` and ``cov_params() = scale X⁺ X⁺ᵀ`` (p, p).

    Examples
    --------
    >>> x = np.column_stack([np.ones(4), np.arange(4.0)])
    >>> fit = LeastSquares(x @ [1.0, 2.0] + [0.0, 0.1, -0.1, 0.0], x)
    >>> np.round(fit.params, 6).tolist(), int(fit.rank), round(float(fit.scale), 6)
    ([1.03, 1.98], 2, 0.009)
    """

    __slots__ = ("params", "rank", "scale", "_normalized_cov")

    def __init__(self, endog: np.ndarray, exog: np.ndarray):
        pinv, singular = pinv_extended(exog)
        self._normalized_cov = np.dot(pinv, np.transpose(pinv))
        self.rank = np.linalg.matrix_rank(np.diag(singular))
        self.params = np.dot(pinv, endog)
        resid = endog - np.dot(exog, self.params)
        self.scale = np.dot(resid, resid) / (float(exog.shape[0]) - self.rank)

    def cov_params(self) -> np.ndarray:
        """``scale X⁺ X⁺ᵀ``, shape (p, p)."""
        return self._normalized_cov * self.scale


def reweighted_fit(data: RegressionData, inliers: np.ndarray, method: str) -> LeastSquares:
    """OLS on the rows with ``inliers`` True (the 0/1-weighted least squares of ltsReg).

    On rank-deficient rows (the fit's ``rank`` below the columns) the minimum-norm
    solution, with a ``UserWarning`` in the estimator's words (``method``) pointing at the
    caller of its ``fit`` (statsmodels' own OLS would issue its ``SingularMatrixWarning``
    from inside robustid).
    """
    res = LeastSquares(data.endog[inliers], data.exog[inliers])
    if res.rank < data.k_exog:
        message = (f"{method}: {RANK_DEFICIENT} (collinear regressors, e.g. a piecewise "
                   "constant input); the parameters are not unique (minimum-norm solution)")
        notes = _NOTES.get()
        if notes is None:
            # reweighted_fit, the estimator's fit: its caller
            warnings.warn(message, UserWarning, stacklevel=3)
        else:
            notes.append(message)
    return res


@contextmanager
def reweighting_notes() -> Iterator[list[str]]:
    """The quiet form of the LTS and LMS fits run inside: the ``UserWarning`` message of
    each rank-deficient reweighting (:func:`reweighted_fit`) is appended to the list this
    yields, in place of the warning, for the caller to report once at its surface.

    The list is of this thread's context (a :class:`~contextvars.ContextVar`): fits run
    in other threads warn as usual.

    Examples
    --------
    >>> x = np.r_[np.zeros(5), np.ones(5)]
    >>> data = RegressionData(x + np.arange(10.0),
    ...                       np.column_stack([np.ones(10), x, np.arange(10.0)]))
    >>> with reweighting_notes() as notes:
    ...     res = reweighted_fit(data, np.arange(10) < 5, "LTS")  # x is 0 on these rows
    >>> [note[:49] for note in notes]
    ["LTS: the reweighted fit's rows are rank deficient"]
    """
    notes: list[str] = []
    token = _NOTES.set(notes)
    try:
        yield notes
    finally:
        _NOTES.reset(token)
