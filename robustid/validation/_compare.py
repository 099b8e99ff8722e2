"""Fit, simulation, k-step prediction and :func:`compare` (MATLAB's ``sim``, ``predict``,
``compare``) of :mod:`robustid.validation`.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_real_array
from .._statistics import deprecated_alias
from ..model import esr
from ._model import (
    _check_horizon,
    _check_K,
    _check_offset,
    _check_x0,
    _check_y,
    _fit_x0,
    _Model,
)

# --------------------------------------------------------------------------------------
# fit, simulation, prediction


def fit_percent(y, y_hat):
    r"""MATLAB's NRMSE fit ``100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖)`` in percent.

    100 is a perfect fit, 0 no better than the mean of ``y``, negative worse. Samples
    where either ``y`` or ``ŷ`` is NaN are left out (``ȳ`` is their mean); a diverging
    ``ŷ`` (inf) gives ``-inf``.

    Parameters
    ----------
    y, y_hat : array_like, shape (N,) or (N, p)
        Measured and model output; 2-D arrays are scored column by column.

    Returns
    -------
    float or ndarray (p,)
        NaN where fewer than two samples are left or ``y`` is constant on them.

    Examples
    --------
    >>> round(fit_percent([1.0, 2.0, 3.0, 4.0], [1.1, 1.9, 3.2, 3.9]), 4)
    88.1678
    >>> fit_percent([1.0, 2.0, 3.0], [1.0, float("nan"), 3.0])
    100.0
    """
    a = as_real_array(y, "y", "a numeric array of shape (N,) or (N, p)")
    b = as_real_array(y_hat, "y_hat", "a numeric array of shape (N,) or (N, p)")
    if a.ndim not in (1, 2):
        raise ValueError(f"y must have shape (N,) or (N, p), got {a.shape}")
    if b.shape != a.shape:
        raise ValueError(f"y_hat must have the shape of y {a.shape}, got {b.shape}")
    if a.ndim == 1:
        return _fit_column(a, b)
    return np.array([_fit_column(a[:, j], b[:, j]) for j in range(a.shape[1])])


def _fit_column(y: np.ndarray, y_hat: np.ndarray) -> float:
    ok = ~(np.isnan(y) | np.isnan(y_hat))
    y, y_hat = y[ok], y_hat[ok]
    if y.size < 2:
        return math.nan
    den = np.linalg.norm(y - y.mean())
    if not np.isfinite(den) or den == 0.0:
        return math.nan
    with np.errstate(over="ignore", invalid="ignore"):
        num = np.linalg.norm(y - y_hat)
    if np.isnan(num):
        return -math.inf
    return float(100.0 * (1.0 - num / den))


def simulate(structure, theta, u, *, x0=None) -> np.ndarray:
    r"""Free-run output of the model: ``ŷ[k] = x_n[k]`` from the inputs alone.

    The offset ``c`` is included, so the output settles at the operating point
    ``(Σ B_j(1) u_j + c) / A(1)``. Inputs before the record are the first sample held
    (module docstring).

    Parameters
    ----------
    structure : robustid.model.esr.Structure
    theta : array_like (n_theta,)
        Public order ``[a1 … an, b_1 … b_m, (c)]``.
    u : array_like, shape (N,) or (N, m)
        Inputs (finite).
    x0 : array_like (n,), optional
        Initial state ``x[0]`` of the canonical realisation (``ŷ[0] = x0[-1]``); zeros
        by default. :func:`estimate_initial_state` fits it to data.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> s = esr.Structure(2, delay=3)
    >>> simulate(s, [-1.5, 0.7, 1.0, 0.5], np.r_[0.0, np.ones(6)])  # step at k = 1
    array([0. , 0. , 0. , 0. , 1. , 3. , 5.3])
    """
    model = _Model(structure, theta, u)
    x0 = _check_x0(x0, model.n)
    if isinstance(x0, str):
        raise ValueError("x0='estimate' needs the output: use compare() or estimate_initial_state")
    return model.outputs(None, None, x0, None)[:, 0].copy()


def predict(
    structure, theta, u, y, *, horizon=1, K=None, x0=None, offset="model"
) -> np.ndarray:
    r"""``horizon``-step-ahead prediction ``ŷ[k | k − horizon]`` (MATLAB's ``predict``).

    The one-step predictor (``K=None``: the ARX predictor ``x[k+1] = J x + θa y + …``;
    else the innovations form with gain ``K``, module docstring) is run over the
    measured ``y`` up to ``k − horizon``, then the model runs open loop for the
    remaining ``horizon − 1`` steps. Missing samples (NaN in ``y``) are run through
    open loop. Where ``k < horizon`` the prediction is the free run from ``x0``.

    Parameters
    ----------
    structure : robustid.model.esr.Structure
    theta : array_like (n_theta,)
        Public order ``[a1 … an, b_1 … b_m, (c)]``.
    u : array_like, shape (N,) or (N, m)
    y : array_like, shape (N,)
        Measured output; NaN marks a missing sample.
    horizon : int >= 1, None or inf
        Prediction horizon; None or ``inf`` give the free run (:func:`simulate`).
    K : array_like (n,), optional
        Innovations gain (None: the ARX predictor).
    x0 : None, "estimate" or array_like (n,)
        Initial state of the predictor (zeros by default; ``"estimate"``: least
        squares, :func:`estimate_initial_state`).
    offset : {"model", "estimate", "none"}
        The operating point (:func:`compare`).

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> s = esr.Structure(1)
    >>> y = np.array([1.0, 2.0, 3.0, np.nan, 5.0])
    >>> predict(s, [-0.5, 1.0], np.zeros(5), y)      # 0.5 y[k-1]; NaN: open loop
    array([0.  , 0.5 , 1.  , 1.5 , 0.75])
    >>> predict(s, [-0.5, 1.0], np.zeros(5), y, horizon=2)
    array([0.  , 0.  , 0.25, 0.5 , 0.75])
    """
    model = _Model(structure, theta, u)
    y = _check_y(y, model.N)
    h = _check_horizon(horizon)
    K = _check_K(K, model.n)
    x0, drive, _ = _initial(model, y, K, h, x0, offset)
    return model.outputs(y, K, x0, h, drive)[:, 0].copy()


def _initial(model, y, K, h, x0, offset):
    """``(x0, drive, c)``: the given or fitted initial state, the drive with the constant
    ``c`` that ``offset`` asks for (the model's, none, or fitted with ``x0``)."""
    x0 = _check_x0(x0, model.n)
    offset = _check_offset(offset)
    return _fit_x0(model, y, K, h, x0=None if isinstance(x0, str) else x0, offset=offset)


def estimate_initial_state(
    structure, theta, u, y, *, K=None, horizon=None, offset="model"
) -> np.ndarray:
    r"""Least-squares initial state ``x0`` (MATLAB's ``'InitialCondition', 'e'``).

    The model output is affine in ``x0``: ``ŷ(x0) = ŷ(0) + Φ x0`` with ``Φ``'s columns
    the responses to the ``n`` unit initial states. ``x0`` minimises ``‖y − ŷ(x0)‖``
    over the samples where ``y`` is present (the minimum-norm solution when ``Φ`` is
    rank deficient). With an input delay ``nk > 1`` the ``nk − 1`` inputs from before
    the record that the first outputs still feel are fitted with it (as MATLAB fits the
    delay states of its realisation); :func:`compare` and :func:`predict` use both,
    :func:`simulate` with a given ``x0`` takes them equal to the first input.

    Parameters
    ----------
    structure, theta, u, y
        As in :func:`predict`.
    K : array_like (n,), optional
        Gain of the predictor whose output is fitted (used with a finite ``horizon``).
    horizon : int >= 1, None or inf
        Which output is fitted: None (default) the free-run simulation, what
        :func:`compare` uses; an int the ``horizon``-step prediction of :func:`predict`.
    offset : {"model", "estimate", "none"}
        The operating point (:func:`compare`); ``"estimate"`` fits the record's constant
        with ``x0``.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> s = esr.Structure(2, offset=True)
    >>> theta = [-1.5, 0.7, 1.0, 0.5, 0.3]
    >>> u = np.random.default_rng(0).normal(size=50)
    >>> y = simulate(s, theta, u, x0=[2.0, -1.0])
    >>> np.round(estimate_initial_state(s, theta, u, y), 6)
    array([ 2., -1.])
    """
    model = _Model(structure, theta, u)
    y = _check_y(y, model.N)
    K, h = _check_K(K, model.n), _check_horizon(horizon)
    return _fit_x0(model, y, K, h, offset=_check_offset(offset))[0]


# --------------------------------------------------------------------------------------
# compare


class CompareResult:
    """Result of :func:`compare`.

    Attributes
    ----------
    fit : float
        NRMSE fit in percent (:func:`fit_percent`) on the given data.
    y_hat : ndarray (N,)
        Model output (free run or ``horizon``-step prediction).
    y : ndarray (N,)
        The measured output it is scored against.
    x0 : ndarray (n,)
        The initial state used (least squares by default).
    c : float
        The constant ``c`` of ``A(q) y = Σ B_j(q) u_j + c`` the output was computed with:
        the model's (``offset="model"``), 0 (``"none"``) or the one fitted to the record
        (``"estimate"``). ``offset`` is its deprecated 0.1 spelling.
    horizon : int or None
        None for the free run.
    structure : robustid.model.esr.Structure
    theta : ndarray (n_theta,)
    dt : float
    time : ndarray (N,), pandas.DatetimeIndex or None
        Time of each sample, the x axis of :meth:`plot` (None: ``k dt``);
        :meth:`Model.compare <robustid.identification.results.Model.compare>` sets the record's.
    time_label, y_name : str
        The axis labels of :meth:`plot`.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> s = esr.Structure(1)
    >>> u = np.sin(np.arange(40) / 3)
    >>> y = simulate(s, [-0.8, 0.5], u, x0=[1.0])
    >>> res = compare(s, [-0.8, 0.5], u, y)
    >>> round(res.fit, 6), np.round(res.x0, 6)
    (100.0, array([1.]))
    """

    time = None
    time_label = "time"
    y_name = "y"

    offset = deprecated_alias("c", "offset", "CompareResult")

    def __init__(self, fit, y_hat, y, x0, horizon, structure, theta, dt, c=0.0):
        self.fit = fit
        self.y_hat = y_hat
        self.y = y
        self.x0 = x0
        self.c = c
        self.horizon = horizon
        self.structure = structure
        self.theta = theta
        self.dt = dt

    def __repr__(self) -> str:
        what = "simulation" if self.horizon is None else f"{self.horizon}-step prediction"
        return f"CompareResult(fit={self.fit:.2f} %, {what}, N={self.y.size})"

    def plot(self, ax=None):
        """Measured and model output against time, the fit in the legend.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Default: a new pyplot figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
        else:
            fig = ax.figure
        t = np.arange(self.y.size) * self.dt if self.time is None else self.time
        what = "simulated" if self.horizon is None else f"{self.horizon}-step predicted"
        ax.plot(t, self.y, color="0.4", lw=1.0, label="measured")
        ax.plot(t, self.y_hat, color="C0", lw=1.2, label=f"{what}: fit {self.fit:.1f} %")
        ax.set_xlabel(self.time_label)
        ax.set_ylabel(self.y_name)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
        return fig


def fewest_scored(structure: esr.Structure) -> int:
    """A fit needs more measured samples than this, ``2 (n + max nk)``: the least-squares
    initial state alone fits ``n`` plus the delayed inputs."""
    return 2 * (structure.order + max(structure.delay))


def check_scorable(structure, y: np.ndarray) -> None:
    """A fit needs more than :func:`fewest_scored` measured samples and a ``y`` that
    varies on them (else ``‖y − ȳ‖ = 0``); a ValueError says which is missing."""
    s = structure
    shortest = fewest_scored(s)
    measured = y[np.isfinite(y)]
    if measured.size <= shortest:
        raise ValueError(
            f"y has {measured.size} measured samples: scoring a model of order {s.order} "
            f"and delay {max(s.delay)} needs more than {shortest}"
        )
    if np.ptp(measured) == 0.0:
        raise ValueError("y is constant on its measured samples: its fit is undefined")


def compare(
    structure, theta, u, y, *, horizon=None, K=None, x0="estimate", offset="model", ax=None,
    plot=False, dt=1.0,
) -> CompareResult:
    r"""MATLAB's ``compare``: the model's output on the data and its NRMSE fit.

    The fit (:func:`fit_percent`) is computed on the given data as they are (no mean
    removal), by default for the free-run simulation with the initial state fitted by
    least squares (MATLAB's ``compare(..., 'InitialCondition', 'e')``; with an input
    delay, the inputs from before the record are fitted with it, see
    :func:`estimate_initial_state`).

    Parameters
    ----------
    structure, theta, u, y
        As in :func:`predict`.
    horizon : int >= 1, None or inf
        None (default): free run; an int: ``horizon``-step prediction.
    K : array_like (n,), optional
        Innovations gain of the predictor (finite ``horizon`` only).
    x0 : "estimate", None or array_like (n,)
        Initial state: least squares (default), zeros, or the given one.
    offset : {"model", "estimate", "none"}
        The operating point of the data. ``"model"`` (default here): the model as given,
        its constant ``c`` included (the level it was estimated at; right when the data
        come from the same experiment, e.g. a hold-out part of the estimation record).
        ``"estimate"``: the data's own operating point, the constant ``c`` of
        ``A(q) y = Σ B_j(q) u_j + c`` fitted by least squares together with ``x0``, in
        place of the model's — what detrending each experiment does in MATLAB, for raw
        data of another experiment (another level of the output, or of the inputs: their
        level reaches the output through the DC gain, and the fitted ``c`` absorbs both),
        also for a model without offset. ``"none"``: no operating point at all (``c``
        dropped), for data already in deviations (detrended, :func:`robustid.detrend`).
        :meth:`robustid.Model.compare` defaults to ``"estimate"``.
    ax : matplotlib.axes.Axes, optional
        Draw the comparison into ``ax`` (implies ``plot``).
    plot : bool
        Draw it into a new pyplot figure.
    dt : float
        Sample time (for the plot's time axis).

    Returns
    -------
    CompareResult

    References
    ----------
    .. [1] L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> s = esr.Structure(2, delay=2, offset=True)
    >>> theta = [-1.5, 0.7, 1.0, 0.5, 0.3]
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=300)
    >>> y = simulate(s, theta, u, x0=[1.0, 5.0]) + 0.1 * rng.normal(size=300)
    >>> res = compare(s, theta, u, y)
    >>> round(res.fit, 1), np.round(res.x0, 1)
    (97.9, array([0.8, 5.1]))
    """
    model = _Model(structure, theta, u)
    y = _check_y(y, model.N)
    check_scorable(model.structure, y)
    res = _compare(model, y, horizon, K, x0, dt, offset)
    if plot or ax is not None:
        res.plot(ax)
    return res


def _compare(model, y, horizon, K, x0, dt, offset="model") -> CompareResult:
    """:func:`compare` of a checked model and output, whatever their number of samples
    (a stretch of a record split at its input gaps)."""
    h = _check_horizon(horizon)
    K = _check_K(K, model.n)
    x0, drive, c = _initial(model, y, K, h, x0, offset)
    y_hat = model.outputs(y, K, x0, h, drive)[:, 0].copy()
    return CompareResult(
        fit_percent(y, y_hat), y_hat, y, x0, h, model.structure, model.theta, float(dt), c
    )

