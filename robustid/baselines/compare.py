r"""Several online identifiers on the same data, side by side (:ref:`theory-baselines`,
:ref:`theory-study`).

:func:`compare` runs each estimator sample by sample (``update(z[k])`` then
``predict(u[k])``, compiled where the estimator has a compiled run), records its
parameters after every update and returns a :class:`ComparisonResult`: a table of the
final log10 normalised parameter error (:eq:`log-error`, the thesis' headline figure),
the cost per sample and the number of flagged samples, and the histories; its ``plot()``
draws the thesis' standard figure, the log10 error over time of each estimator.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping

import control
import numpy as np
import pandas as pd

from .._checks import check_order, check_positive
from ..metrics import parameter_error
from ..model import esr
from ..online import OnlineIdentifier, check_sequences
from ..online.kalman import KalmanParameterEstimator
from ..online.plid import PLID, RobustPLID
from ..online.rls import RLS
from ..robust.offline import LTS, arx_regressors, screen_outliers
from ..robust.psi import as_kernel_spec

__all__ = ["compare_estimators", "compare", "ComparisonResult", "default_estimators"]

FLAG_WEIGHT = 0.5  # a sample whose weight falls below this counts as flagged
_SCALE_WINDOW = 500  # samples of the start used for the robust noise-scale estimate


class ComparisonResult:
    """The result of :func:`compare`: the table, the per-sample histories, the truth.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per estimator (index ``estimator``), columns ``log10_error`` (final
        :func:`robustid.metrics.parameter_error` against ``truth``, NaN without it),
        ``us_per_sample`` (wall time of the estimator's whole-record run — the compiled
        ``run`` / ``batch_filter`` where it has one — in µs per sample), ``n_flagged``
        (measured samples whose weight fell below 0.5; 0 for the non-robust estimators)
        and ``tf`` (the final estimate, a ``control.TransferFunction``).
    histories : dict
        ``name -> {"theta": ndarray (N, 2n), "weight": ndarray (N,)}``: the parameters
        and the weight after each update.
    truth : control.TransferFunction or None
        The true plant given to :func:`compare`.
    dt : float
        The sample time of the time axis of :meth:`plot`.

    Examples
    --------
    >>> from robustid.data.simulation import intro_plant, simulate
    >>> data = simulate(intro_plant(), 300, noise_variance=0.0, random_state=0)
    >>> result = compare_estimators(data.u, data.z, 1, truth=intro_plant())
    >>> result.histories["RLS"]["theta"].shape, result.table.index.name
    ((300, 2), 'estimator')
    >>> len(result.plot().axes[0].get_lines())
    5
    """

    def __init__(self, table, histories: dict, truth, dt: float):
        self.table = table
        self.histories = histories
        self.truth = truth
        self.dt = dt

    def __repr__(self) -> str:
        return f"ComparisonResult(estimators={list(self.histories)})"

    def errors(self) -> dict[str, np.ndarray]:
        """``name -> log10 parameter error (N,)`` over time (needs ``truth``)."""
        if self.truth is None:
            raise ValueError("truth is needed for the parameter error: pass truth= to compare")
        out = {}
        for name, hist in self.histories.items():
            theta = hist["theta"]
            true = np.concatenate(esr.ab_from_tf(self.truth, theta.shape[1] // 2))
            out[name] = parameter_error(theta, true)
        return out

    def plot(self, fig=None):
        """The thesis' standard figure: log10 parameter error over time of each estimator.

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Drawn into (an axes is added when it has none); by default a new figure
            managed by pyplot.

        Returns
        -------
        matplotlib.figure.Figure
        """
        errors = self.errors()
        if fig is None:
            import matplotlib.pyplot as plt

            fig = plt.figure()
        ax = fig.axes[0] if fig.axes else fig.add_subplot()
        for name, error in errors.items():
            ax.plot(np.arange(error.size) * self.dt, error, label=name)
        ax.set_xlabel("time" if self.dt != 1.0 else "sample k")
        ax.set_ylabel(r"$\log_{10}(\|\hat\theta-\theta\| / \|\theta\|)$")
        ax.legend()
        return fig


def noise_scale(u, y, order: int) -> float:
    """Robust scale of the ARX equation error on the first samples (:ref:`theory-start`).

    LTS (:class:`robustid.LTS`) on the ARX rows of the first 500 samples, built from the
    samples left by :func:`robustid.screen_outliers`; its ``inlier_scale``.
    """
    u, y = u[:_SCALE_WINDOW], y[:_SCALE_WINDOW]
    phi, target, _ = arx_regressors(u, y, order, mask=screen_outliers(y))
    fit = LTS(target, phi).fit(random_state=0)
    return max(fit.inlier_scale, 1e-12 * max(1.0, float(np.nanmax(np.abs(y)))))


def default_estimators(order: int, scale: float, dt: float = 1.0) -> dict[str, OnlineIdentifier]:
    """The default line-up of :func:`compare` for an equation-error scale ``σ = scale``.

    RLS; robust RLS (Hampel ψ, ``scale = σ``); the Kalman parameter estimator
    (``R = σ²``); the PLID and the robust PLID (Hampel ψ), both with ``R = Q = σ² / 2``
    (the equation error split evenly between measurement and state noise). All start at
    zero with ``P0 = 1e3`` (on the extended state for the PLIDs, T 31).

    Examples
    --------
    >>> sorted(default_estimators(1, 0.1))
    ['KPE', 'PLID', 'RLS', 'robust PLID (Hampel)', 'robust RLS (Hampel)']
    """
    n = check_order(order)
    var = check_positive(scale, "scale") ** 2
    return {
        "RLS": RLS(n, dt=dt),
        "robust RLS (Hampel)": RLS(n, psi="hampel_tanh", scale=scale, dt=dt),
        "KPE": KalmanParameterEstimator(n, R=var, dt=dt),
        "PLID": PLID(n, R=var / 2, Q=var / 2, dt=dt),
        "robust PLID (Hampel)": RobustPLID(n, psi="hampel_tanh", R=var / 2, Q=var / 2, dt=dt),
    }


def _resolve(name, spec, order: int) -> OnlineIdentifier:
    est = spec() if callable(spec) and not isinstance(spec, OnlineIdentifier) else spec
    if not isinstance(est, OnlineIdentifier):
        raise TypeError(
            f"estimators[{name!r}] must be an OnlineIdentifier or a factory returning one, "
            f"got {type(est).__name__}"
        )
    if est.order != order:
        raise ValueError(f"estimators[{name!r}] has order {est.order}, expected order {order}")
    return est


def _loop(est: OnlineIdentifier, zs: np.ndarray, us: np.ndarray):
    """``(theta (N, 2n), weights (N,))`` of the per-sample loop (``update``, ``predict``)."""
    N = zs.size
    theta = np.empty((N, est.theta.size))
    weight = np.ones(N)
    for k in range(N):
        est._update_at(zs[k], us[k])  # update(z, u) with a direct feedthrough
        theta[k] = est.theta
        weight[k] = getattr(est, "weight", 1.0)
        est.predict(us[k])
    return theta, weight


def _run(est: OnlineIdentifier, zs: np.ndarray, us: np.ndarray):
    """``(theta history (N, 2n), weights (N,), seconds)`` of one estimator's whole run.

    The compiled path where the estimator has one (:meth:`RobustPLID.run`, the RLS
    kernel), else the per-sample loop; the seconds are those of that run.
    """
    start = time.perf_counter()
    if isinstance(est, RobustPLID):
        history = est.run(zs, us)
        seconds = time.perf_counter() - start
        return history.theta, history.weight, seconds
    if isinstance(est, RLS) and as_kernel_spec(est.norm) is not None:
        means, *_, weight = est._compiled(zs, us)
        seconds = time.perf_counter() - start
        theta = means[:, :, 0].copy()
        theta[:, : est.order] *= -1.0  # x = [-a, b]: theta = [a, b]
        return theta, weight, seconds
    theta, weight = _loop(est, zs, us)
    return theta, weight, time.perf_counter() - start


def compare_estimators(
    u,
    y,
    order: int,
    *,
    estimators: Mapping | None = None,
    truth: control.TransferFunction | None = None,
    dt: float = 1.0,
):
    r"""Run several online identifiers on the same record and tabulate them
    (:ref:`theory-baselines`).

    Parameters
    ----------
    u : array_like (N,)
        Input (finite).
    y : array_like (N,)
        Measured output; NaN marks a missing sample.
    order : int
        Model order ``n``; every estimator must have it.
    estimators : mapping name → OnlineIdentifier or factory, optional
        The estimators (instances are run in place, from their current state; a factory
        is called without arguments). Default :func:`default_estimators` with the noise
        scale estimated robustly from the first 500 samples (LTS on screened ARX rows,
        :ref:`theory-start`).
    truth : control.TransferFunction, optional
        The true plant, for the error columns and :meth:`ComparisonResult.plot`.
    dt : float
        Sample time of the default estimators.

    Returns
    -------
    ComparisonResult
        ``table`` (a pandas.DataFrame, one row per estimator: final log10 error, µs per
        sample of its compiled run, flagged samples, final transfer function),
        ``histories`` (per-sample parameters and weights), ``truth``; ``plot()`` draws
        the errors over time.

    Examples
    --------
    >>> from robustid.data.simulation import intro_plant, simulate
    >>> data = simulate(intro_plant(), 300, noise_variance=0.0, random_state=0)
    >>> result = compare_estimators(data.u, data.z, 1, truth=intro_plant())
    >>> bool((result.table["log10_error"] < -1).all())
    True
    """
    n = check_order(order)
    zs, us = check_sequences(y, u)
    if truth is not None and not isinstance(truth, control.TransferFunction):
        raise TypeError(f"truth must be a control.TransferFunction, got {type(truth).__name__}")
    true_theta = None if truth is None else np.concatenate(esr.ab_from_tf(truth, n))
    if estimators is None:
        estimators = default_estimators(n, noise_scale(us, zs, n), dt=check_positive(dt, "dt"))
    elif not isinstance(estimators, Mapping) or not estimators:
        raise TypeError("estimators must be a non-empty mapping name -> OnlineIdentifier")
    measured = np.isfinite(zs)
    rows, histories = [], {}
    for name, spec in estimators.items():
        est = _resolve(name, spec, n)
        theta, weight, seconds = _run(est, zs, us)
        histories[name] = {"theta": theta, "weight": weight}
        error = math.nan if true_theta is None else parameter_error(est.theta, true_theta)
        rows.append(
            {
                "estimator": name,
                "log10_error": error,
                "us_per_sample": 1e6 * seconds / max(zs.size, 1),
                "n_flagged": int(np.sum(measured & (weight < FLAG_WEIGHT))),
                "tf": est.tf,
            }
        )
    table = pd.DataFrame(rows).set_index("estimator")
    return ComparisonResult(table, histories, truth, dt)


def compare(*args, **kwargs):
    """Deprecated name of :func:`compare_estimators` (removed after 0.1).

    ``robustid.compare`` ran the baselines side by side, while
    :meth:`Model.compare <robustid.Model.compare>` is MATLAB's ``compare`` of a
    model with data: one name meant two jobs. This alias warns (``FutureWarning``) and calls
    :func:`compare_estimators` with the same arguments.

    Examples
    --------
    >>> import warnings
    >>> from robustid.data.simulation import intro_plant, simulate
    >>> data = simulate(intro_plant(), 300, noise_variance=0.0, random_state=0)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     result = compare(data.u, data.z, 1)
    >>> caught[0].category.__name__
    'FutureWarning'
    """
    warnings.warn(
        "robustid.compare is renamed robustid.compare_estimators (Model.compare is the "
        "comparison of a model with data); the old name goes after 0.1",
        FutureWarning,
        stacklevel=2,
    )
    return compare_estimators(*args, **kwargs)
