"""Residual analysis (MATLAB's ``resid``) of :mod:`robustid.validation`: whiteness and input
independence of the one-step prediction errors.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from scipy import stats

from .._checks import check_order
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
    """``r_eu(τ)`` = mean of ``e[t+τ] u[t]`` over the pairs where both are present,
    τ = −M … M."""
    we, wu = np.isfinite(e), np.isfinite(u)
    ze, zu = np.where(we, e, 0.0), np.where(wu, u, 0.0)
    we, wu = we.astype(float), wu.astype(float)
    N = e.size
    r = np.full(2 * max_lag + 1, np.nan)
    for i, tau in enumerate(range(-max_lag, max_lag + 1)):
        if abs(tau) >= N:
            continue
        if tau >= 0:
            num, pairs = ze[tau:] @ zu[: N - tau], we[tau:] @ wu[: N - tau]
        else:
            num, pairs = ze[: N + tau] @ zu[-tau:], we[: N + tau] @ wu[-tau:]
        if pairs > 0:
            r[i] = num / pairs
    return r


class ResidualAnalysis:
    r"""Result of :func:`residuals` (MATLAB's ``resid``).

    Each claim is one test, and its bound is the band the plot draws: the whiteness of the
    residuals is the largest ``|acf|`` over the lags ``1 … M`` against a simultaneous
    (Šidák) band, their independence of an input the largest ``|ccf|`` over the lags
    ``−M … M`` against its simultaneous band. A claim fails exactly when a stem leaves its
    band. The cross-correlation is with the *prewhitened* input (Box and Jenkins): the
    input filtered by its own least-squares AR model, so that a staircase or another
    slowly varying input, whose raw cross-correlations with any coloured residual are
    large, does not fake a dependence; positive lags are still the effect of past inputs
    the model missed.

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
    bound : float
        ``z_{1−a/2} / sqrt(nobs)`` with ``a = 1 − (1 − alpha)^{1/M}``: a white residual
        keeps all ``M`` lags of ``acf`` inside ``± bound`` with probability ``1 − alpha``.
    white_stat, white_pvalue : float
        ``sqrt(nobs) max_τ |acf(τ)|`` and its Šidák p-value
        ``1 − (1 − 2 Φ(−stat))^M``.
    white : bool
        ``n_outside == 0``, i.e. ``white_pvalue > alpha``.
    n_outside : int
        Lags ``1 … M`` of ``acf`` outside ``± bound``.
    xcorr_lags : ndarray (2 max_lag + 1,)
        ``−max_lag … max_lag``.
    ccf : ndarray (m, 2 max_lag + 1)
        Normalised cross-correlation ``r_εv(τ) / sqrt(r_ε(0) r_v(0))`` with each
        prewhitened input ``v``, ``r_εv(τ) = E ε[t+τ] v[t]``: positive lags are the
        effect of past inputs the model missed, negative lags feedback. Whatever the
        colour of the residuals, each lag has variance ``1 / nobs`` when they are
        independent of the input (``v`` is white).
    prewhiten_order : ndarray of int (m,)
        Order of each input's AR prewhitening filter (chosen by AIC, at most ``M``).
    xcorr_bound : float
        ``z_{1−a/2} / sqrt(nobs)`` with ``a = 1 − (1 − alpha)^{1/(2M+1)}``, the band of
        ``ccf``.
    independence_stat, independence_pvalue : ndarray (m,)
        Per input, ``sqrt(nobs) max_τ |ccf(τ)|`` and its Šidák p-value over the
        ``2M + 1`` lags (valid, conservative, when the lags are correlated).
    independent : ndarray of bool (m,)
        ``n_outside_xcorr == 0``, i.e. ``independence_pvalue > alpha``.
    n_outside_xcorr : ndarray of int (m,)
        Lags of ``ccf`` outside ``± xcorr_bound``, per input.
    alpha, max_lag : float, int
    u_names : tuple of str or None
        Names of the inputs in :meth:`plot` (None: numbered);
        :meth:`Model.residuals <robustid.identification.results.Model.residuals>` sets the model's.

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
    >>> res.white == (res.n_outside == 0)
    True
    """

    u_names = None

    def __init__(self, **fields):
        for key, value in fields.items():
            setattr(self, key, value)

    def __repr__(self) -> str:
        return (
            f"ResidualAnalysis(nobs={self.nobs}, white={self.white} "
            f"(p={self.white_pvalue:.3g}), independent={self.independent.tolist()})"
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
        Residual analysis: 200 residuals, 99 % simultaneous bands
        """
        conf = 100 * (1 - self.alpha)
        lines = [
            f"Residual analysis: {self.nobs} residuals, {conf:g} % simultaneous bands",
            f"  whiteness (lags 1-{self.max_lag}): max |acf| = "
            f"{self.white_stat / math.sqrt(self.nobs):.3g}, band ±{self.bound:.3g}, "
            f"p = {self.white_pvalue:.3g} -> {'white' if self.white else 'NOT white'} "
            f"({self.n_outside} lags outside)",
        ]
        for j in range(self.ccf.shape[0]):
            lines.append(
                f"  independence of input {j + 1} (prewhitened, AR({self.prewhiten_order[j]}), "
                f"lags ±{self.max_lag}): max |ccf| = "
                f"{self.independence_stat[j] / math.sqrt(self.nobs):.3g}, "
                f"band ±{self.xcorr_bound:.3g}, p = {self.independence_pvalue[j]:.3g} -> "
                f"{'independent' if self.independent[j] else 'NOT independent'} "
                f"({self.n_outside_xcorr[j]} lags outside)"
            )
        return "\n".join(lines)

    def _input(self, j: int) -> str:
        return f"input {j + 1}" if self.u_names is None else repr(self.u_names[j])

    def plot(self, fig=None):
        """MATLAB ``resid``-style figure: autocorrelation, then the cross-correlation with
        each prewhitened input, as stems with the band of each test shaded.

        A test fails exactly when a stem leaves its band; the titles give the verdict and
        its p-value.

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Default: a new pyplot figure.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import numpy as np
        >>> from robustid import esr, validation
        >>> u = np.random.default_rng(0).normal(size=300)
        >>> y = validation.simulate(esr.Structure(1), [-0.5, 1.0], u)
        >>> res = residuals(esr.Structure(1), [-0.5, 1.0], u, y + 0.1 * u[::-1])
        >>> fig = res.plot()
        >>> len(fig.axes)
        2
        """
        import matplotlib.pyplot as plt

        m = self.ccf.shape[0]
        if fig is None:
            fig = plt.figure(figsize=(8, 2.4 * (1 + m)), layout="constrained")
        axes = fig.subplots(1 + m, 1, squeeze=False)[:, 0]
        conf = 100 * (1 - self.alpha)

        def stems(ax, lags, values, bound, passed, p, title):
            ax.axhspan(-bound, bound, color="C0", alpha=0.15, lw=0)
            outside = np.abs(np.nan_to_num(values)) > bound
            for mask, color in ((~outside, "C0"), (outside, "C3")):
                ax.vlines(lags[mask], 0, values[mask], color=color, lw=1.2)
                ax.plot(lags[mask], values[mask], "o", color=color, ms=3)
            ax.axhline(0, color="0.3", lw=0.6)
            verdict = "passed" if passed else "FAILED"
            ax.set_title(f"{title}: {verdict}, p = {p:.3g} ({conf:g} % band)", fontsize="medium")

        stems(
            axes[0],
            self.lags[1:],
            self.acf[1:],
            self.bound,
            self.white,
            self.white_pvalue,
            "autocorrelation of the residuals (whiteness)",
        )
        for j in range(m):
            stems(
                axes[1 + j],
                self.xcorr_lags,
                self.ccf[j],
                self.xcorr_bound,
                self.independent[j],
                self.independence_pvalue[j],
                f"cross-correlation with {self._input(j)}, prewhitened (independence)",
            )
        axes[-1].set_xlabel("lag (samples)")
        return fig


def _sidak(values: np.ndarray, n_obs: int, alpha: float) -> tuple[float, float, float]:
    """(statistic, p-value, band) of the max test ``sqrt(n) max |values|`` over their lags.

    Each value is about ``N(0, 1/n)`` under the null; Šidák's inequality makes the
    simultaneous band ``z_{1−a/2} / sqrt(n)``, ``a = 1 − (1 − alpha)^{1/L}``, a level-alpha
    test for any correlation between the lags (exact for independent ones).
    """
    L = values.size
    stat = float(math.sqrt(n_obs) * np.max(np.abs(np.nan_to_num(values))))
    p_one = 2.0 * stats.norm.sf(stat)  # one lag beyond stat
    p = float(-np.expm1(L * np.log1p(-p_one)) if p_one < 1 else 1.0)
    a = -np.expm1(np.log1p(-alpha) / L)
    band = float(stats.norm.isf(a / 2) / math.sqrt(n_obs))
    return stat, p, band


def _prewhiten(u: np.ndarray, max_order: int) -> tuple[np.ndarray, int]:
    """``u`` (mean removed) filtered by its least-squares AR model.

    The order ``p ≤ max_order`` minimises AIC on the samples every candidate can use;
    the chosen model is then refitted on all samples ``t ≥ p``. Returns the filtered input
    (NaN for the first ``p`` samples, which have no full past) and ``p`` (0: ``u`` is
    already white).
    """
    N = u.size
    P = min(max_order, max(0, (N - 1) // 4))
    lagged = np.column_stack([u[P - i : N - i] for i in range(1, P + 1)]) if P else None
    target = u[P:]
    aic = [(N - P) * math.log(max(target @ target / (N - P), 1e-300))]
    for p in range(1, P + 1):
        coef = np.linalg.lstsq(lagged[:, :p], target, rcond=None)[0]
        sse = float(np.sum((target - lagged[:, :p] @ coef) ** 2))
        aic.append((N - P) * math.log(max(sse / (N - P), 1e-300)) + 2 * p)
    p = int(np.argmin(aic))
    v = u.astype(float).copy()
    if p:
        past = np.column_stack([u[p - i : N - i] for i in range(1, p + 1)])
        v[p:] -= past @ np.linalg.lstsq(past, u[p:], rcond=None)[0]
        v[:p] = np.nan
    return v, p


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
        Significance level of each test; its band is simultaneous over the lags (default
        1 %: a white, input-independent residual leaves each band with probability 1 %).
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
    white_stat, white_p, bound = _sidak(acf[1:], N, alpha)

    m = model.u.shape[1]
    ccf = np.empty((m, 2 * M + 1))
    orders = np.zeros(m, dtype=int)
    ind_stat, ind_p = np.zeros(m), np.ones(m)
    n_outside = int(np.sum(np.abs(np.nan_to_num(acf[1:])) > bound))
    xbound = _sidak(np.zeros(2 * M + 1), N, alpha)[2]
    for j in range(m):
        uj = model.u[:, j] - model.u[:, j].mean()
        if np.ptp(model.u[:, j]) == 0:  # a constant input carries no information on independence
            ccf[j] = 0.0
            continue
        v, orders[j] = _prewhiten(uj, M)
        rv = _autocorr(v[orders[j] :], 0)[0]
        ccf[j] = _crosscorr(e, v, M) / math.sqrt(r[0] * rv)
        ind_stat[j], ind_p[j], _ = _sidak(ccf[j], N, alpha)
    n_outside_xcorr = np.sum(np.abs(np.nan_to_num(ccf)) > xbound, axis=1)
    return ResidualAnalysis(
        resid=e,
        nobs=N,
        lags=np.arange(M + 1),
        acf=acf,
        xcorr_lags=np.arange(-M, M + 1),
        ccf=ccf,
        bound=bound,
        white_stat=white_stat,
        white_pvalue=white_p,
        white=n_outside == 0,
        n_outside=n_outside,
        prewhiten_order=orders,
        xcorr_bound=xbound,
        independence_stat=ind_stat,
        independence_pvalue=ind_p,
        independent=n_outside_xcorr == 0,
        n_outside_xcorr=n_outside_xcorr,
        alpha=float(alpha),
        max_lag=M,
    )
