"""Residual analysis (MATLAB's ``resid``) of :mod:`robustid.validation`: whiteness and input
independence of the one-step prediction errors.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy import stats

from .._validation import check_order
from ._compare import _initial
from ._model import _check_K, _check_y, _Model

# --------------------------------------------------------------------------------------
# residual analysis


def _autocorr(e: np.ndarray, max_lag: int) -> np.ndarray:
    """``r(τ)`` = mean of ``e[t] e[t+τ]`` over the pairs where both are present."""
    ok = np.isfinite(e)
    z = np.where(ok, e, 0.0)
    w = ok.astype(float)
    N = e.size
    r = np.full(max_lag + 1, np.nan)
    for tau in range(min(max_lag, N - 1) + 1):
        pairs = w[: N - tau] @ w[tau:]
        if pairs > 0:
            r[tau] = (z[: N - tau] @ z[tau:]) / pairs
    return r


def _crosscorr(e: np.ndarray, u: np.ndarray, max_lag: int) -> np.ndarray:
    """``r_eu(τ)`` = mean of ``e[t+τ] u[t]`` over present pairs, τ = −M … M."""
    ok = np.isfinite(e)
    z = np.where(ok, e, 0.0)
    w = ok.astype(float)
    N = e.size
    r = np.full(2 * max_lag + 1, np.nan)
    for i, tau in enumerate(range(-max_lag, max_lag + 1)):
        if abs(tau) >= N:
            continue
        if tau >= 0:
            num, pairs = z[tau:] @ u[: N - tau], w[tau:].sum()
        else:
            num, pairs = z[: N + tau] @ u[-tau:], w[: N + tau].sum()
        if pairs > 0:
            r[i] = num / pairs
    return r


class ResidualAnalysis:
    r"""Result of :func:`residuals` (MATLAB's ``resid``).

    Attributes
    ----------
    resid : ndarray (N,)
        One-step prediction errors ``y[k] − ŷ[k|k−1]``; NaN where ``y`` is missing or
        the sample is flagged.
    nobs : int
        Number of residuals used.
    lags : ndarray (max_lag + 1,)
        ``0 … max_lag``.
    acf : ndarray (max_lag + 1,)
        Normalised autocorrelation ``r(τ) / r(0)`` of the residuals (about zero: a
        residual mean is a model error and shows as correlation).
    xcorr_lags : ndarray (2 max_lag + 1,)
        ``−max_lag … max_lag``.
    ccf : ndarray (m, 2 max_lag + 1)
        Normalised cross-correlation ``r_εu(τ) / sqrt(r_ε(0) r_u(0))`` with each
        (mean-removed) input, ``r_εu(τ) = E ε[t+τ] u[t]``: positive lags are the
        effect of past inputs the model missed, negative lags feedback.
    bound : float
        ``z_{1−α/2} / sqrt(nobs)``, the band of a white, input-independent residual.
    q_stat, q_pvalue : float
        Ljung–Box ``Q = N (N + 2) Σ_{τ=1}^{M} ρ_τ² / (N − τ)`` and its ``χ²(M)``
        p-value.
    white : bool
        ``q_pvalue > alpha``.
    n_outside : int
        Lags ``1 … M`` of ``acf`` outside ``± bound``.
    independence_stat, independence_pvalue : ndarray (m,)
        Per input, Ljung's (16.6) statistic ``N R̂ᵀ (r_ε(0) R_u)⁻¹ R̂`` of the
        cross-covariances over the ``2M + 1`` lags, ``R_u`` the input's Toeplitz
        autocovariance, and its ``χ²`` p-value (degrees of freedom: the rank of
        ``R_u``).
    independent : ndarray of bool (m,)
        ``independence_pvalue > alpha``.
    n_outside_xcorr : ndarray of int (m,)
        Lags of ``ccf`` outside ``± bound``, per input.
    alpha, max_lag : float, int
    u_names : tuple of str or None
        Names of the inputs in :meth:`plot` (None: numbered);
        :meth:`Model.residuals <robustid.results.Model.residuals>` sets the model's.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr, validation
    >>> rng = np.random.default_rng(1)
    >>> s = esr.Structure(1)
    >>> u = rng.normal(size=500)
    >>> y = validation.simulate(s, [-0.7, 1.0], u) + 0.1 * rng.normal(size=500)  # output error
    >>> res = residuals(s, [-0.7, 1.0], u, y)                          # ARX predictor
    >>> res.white, bool(res.independent[0])
    (False, True)
    """

    u_names = None

    def __init__(self, **fields):
        for key, value in fields.items():
            setattr(self, key, value)

    def __repr__(self) -> str:
        return (
            f"ResidualAnalysis(nobs={self.nobs}, white={self.white} "
            f"(Q={self.q_stat:.1f}, p={self.q_pvalue:.3g}), "
            f"independent={self.independent.tolist()})"
        )

    def summary(self) -> str:
        """A few lines of text: the whiteness and independence tests.

        Examples
        --------
        >>> import numpy as np
        >>> from robustid import esr, validation
        >>> u = np.random.default_rng(0).normal(size=200)
        >>> y = validation.simulate(esr.Structure(1), [-0.5, 1.0], u)
        >>> y += np.random.default_rng(1).normal(size=200)
        >>> print(residuals(esr.Structure(1), [-0.5, 1.0], u, y).summary().splitlines()[0])
        Residual analysis: 200 residuals, 99 % bounds ±0.182
        """
        conf = 100 * (1 - self.alpha)
        lines = [
            f"Residual analysis: {self.nobs} residuals, {conf:g} % bounds ±{self.bound:.3g}",
            f"  whiteness (Ljung-Box, {self.max_lag} lags): Q = {self.q_stat:.2f}, "
            f"p = {self.q_pvalue:.3g} -> {'white' if self.white else 'NOT white'}; "
            f"{self.n_outside} lags outside the bounds",
        ]
        for j in range(self.ccf.shape[0]):
            lines.append(
                f"  independence of input {j + 1}: stat = {self.independence_stat[j]:.2f}, "
                f"p = {self.independence_pvalue[j]:.3g} -> "
                f"{'independent' if self.independent[j] else 'NOT independent'}; "
                f"{self.n_outside_xcorr[j]} lags outside the bounds"
            )
        return "\n".join(lines)

    def _input(self, j: int) -> str:
        return f"input {j + 1}" if self.u_names is None else repr(self.u_names[j])

    def plot(self, fig=None):
        """MATLAB ``resid``-style figure: autocorrelation, then the cross-correlation with
        each input, as stems with the ``(1 − alpha)`` band shaded.

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Default: a new pyplot figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        m = self.ccf.shape[0]
        if fig is None:
            fig = plt.figure(figsize=(8, 2.4 * (1 + m)), layout="constrained")
        axes = fig.subplots(1 + m, 1, squeeze=False)[:, 0]
        conf = 100 * (1 - self.alpha)

        def stems(ax, lags, values, title):
            ax.axhspan(-self.bound, self.bound, color="C0", alpha=0.15, lw=0)
            ax.vlines(lags, 0, values, color="C0", lw=1.2)
            ax.plot(lags, values, "o", color="C0", ms=3)
            ax.axhline(0, color="0.3", lw=0.6)
            ax.set_title(title, fontsize="medium")

        stems(
            axes[0],
            self.lags,
            self.acf,
            f"autocorrelation of the residuals ({conf:g} % band; Ljung-Box p = "
            f"{self.q_pvalue:.3g})",
        )
        for j in range(m):
            stems(
                axes[1 + j],
                self.xcorr_lags,
                self.ccf[j],
                f"cross-correlation of the residuals with {self._input(j)} "
                f"(p = {self.independence_pvalue[j]:.3g})",
            )
        axes[-1].set_xlabel("lag (samples)")
        return fig


def residuals(
    structure, theta, u, y, *, K=None, outliers=None, max_lag=25, alpha=0.01, x0="estimate",
    offset="model",
) -> ResidualAnalysis:
    r"""Residual analysis (MATLAB's ``resid``): whiteness and input independence.

    The residuals are the one-step prediction errors of the predictor of :func:`predict`
    (``K=None``: the ARX predictor). Flagged (``outliers``) and missing samples are left
    out (NaN) and the predictor runs open loop through them; correlations are computed
    over the pairs where both samples are present.

    Parameters
    ----------
    structure, theta, u, y
        As in :func:`predict`.
    K : array_like (n,), optional
        Innovations gain (None: the ARX predictor).
    outliers : array_like of bool (N,), optional
        Samples to leave out (e.g. ``Identification.outliers``).
    max_lag : int
        Largest lag ``M`` of the correlations and of the tests.
    alpha : float
        Significance level of the tests and the bands (default 1 %: 99 % bounds).
    x0 : "estimate", None or array_like (n,)
        Initial state of the predictor (least squares by default, as MATLAB).
    offset : {"model", "estimate", "none"}
        The operating point (:func:`compare`; ``"estimate"`` fits the record's constant
        with ``x0``, so a level the model misses no longer shows as correlation).

    Returns
    -------
    ResidualAnalysis

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> rng = np.random.default_rng(0)
    >>> s = esr.Structure(2, offset=True)
    >>> theta = [-1.5, 0.7, 1.0, 0.5, 2.0]
    >>> u = rng.normal(size=1000)
    >>> e = 0.1 * rng.normal(size=1000)
    >>> y = np.zeros(1000)
    >>> for k in range(2, 1000):     # ARX data: equation error e
    ...     y[k] = 1.5 * y[k-1] - 0.7 * y[k-2] + u[k-1] + 0.5 * u[k-2] + 2.0 + e[k]
    >>> res = residuals(s, theta, u, y)
    >>> res.white, res.acf.shape, res.ccf.shape
    (True, (26,), (1, 51))
    """
    model = _Model(structure, theta, u)
    y = _check_y(y, model.N)
    K = _check_K(K, model.n)
    M = check_order(max_lag, "max_lag")
    if isinstance(alpha, bool) or not isinstance(alpha, numbers.Real) or not 0 < alpha < 1:
        raise ValueError(f"alpha must be a number in (0, 1), got {alpha!r}")
    if outliers is not None:
        flags = np.asarray(outliers)
        if flags.dtype != bool:
            raise TypeError(f"outliers must be a boolean array, got dtype {flags.dtype}")
        if flags.shape != (model.N,):
            raise ValueError(f"outliers must have shape ({model.N},), got {flags.shape}")
        y = np.where(flags, np.nan, y)
    x0, drive, _ = _initial(model, y, K, 1, x0, offset)
    e = y - model.outputs(y, K, x0, 1, drive)[:, 0]
    e = np.where(np.isfinite(e), e, np.nan)
    N = int(np.isfinite(e).sum())
    if N <= M + 1:
        raise ValueError(f"need more than max_lag + 1 = {M + 1} residuals, got {N}")
    r = _autocorr(e, M)
    if not r[0] > 0:
        raise ValueError("the residuals are all zero: nothing to test")
    acf = r / r[0]
    z = stats.norm.ppf(1 - alpha / 2)
    bound = float(z / math.sqrt(N))
    tau = np.arange(1, M + 1)
    rho = np.nan_to_num(acf[1:])
    q = float(N * (N + 2) * np.sum(rho**2 / (N - tau)))
    q_p = float(stats.chi2.sf(q, M))

    m = model.u.shape[1]
    ccf = np.empty((m, 2 * M + 1))
    ind_stat, ind_p = np.empty(m), np.empty(m)
    for j in range(m):
        uj = model.u[:, j] - model.u[:, j].mean()
        ru = _autocorr(uj, 2 * M)
        rc = _crosscorr(e, uj, M)
        denom = math.sqrt(r[0] * ru[0]) if ru[0] > 0 else math.nan
        ccf[j] = rc / denom
        if ru[0] > 0:
            from scipy.linalg import toeplitz

            Ru = toeplitz(np.nan_to_num(ru))
            w, V = np.linalg.eigh(Ru)
            keep = w > 1e-10 * w.max()
            proj = V[:, keep].T @ np.nan_to_num(rc)
            ind_stat[j] = N * float(np.sum(proj**2 / w[keep])) / r[0]
            ind_p[j] = stats.chi2.sf(ind_stat[j], int(keep.sum()))
        else:  # a constant input carries no information on independence
            ind_stat[j], ind_p[j] = 0.0, 1.0
    return ResidualAnalysis(
        resid=e,
        nobs=N,
        lags=np.arange(M + 1),
        acf=acf,
        xcorr_lags=np.arange(-M, M + 1),
        ccf=ccf,
        bound=bound,
        q_stat=q,
        q_pvalue=q_p,
        white=bool(q_p > alpha),
        n_outside=int(np.sum(np.abs(rho) > bound)),
        independence_stat=ind_stat,
        independence_pvalue=ind_p,
        independent=ind_p > alpha,
        n_outside_xcorr=np.sum(np.abs(np.nan_to_num(ccf)) > bound, axis=1),
        alpha=float(alpha),
        max_lag=M,
    )

