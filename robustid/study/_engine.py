"""Monte Carlo machinery of the study: one trial, the tidy table, the thesis-style figure.

A *trial* is one (condition, estimator, seed): simulate the record of the condition with
that seed (the same record for every estimator), run the estimator over it and compute
the figures of merit of :ref:`theory-study` at every sample. Trials are plain data, so they run
serially or on any executor with identical results.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import matplotlib.figure
import numpy as np
import pandas as pd

from .. import metrics
from .._parallel import map_ordered
from ..baselines import RLS
from ..data.simulation import simulate
from ..identification import OutlierWarning, identify
from ..model import esr
from ..online.divergence import DivergenceWarning
from ..online.plid import RobustPLID

__all__ = ["Estimator", "Condition", "StudyResult", "run_experiment"]


@dataclass(frozen=True)
class Estimator:
    """An estimator of the study, as plain (picklable) data.

    ``kind`` is ``"plid"`` (a :class:`~robustid.RobustPLID` with ``options``),
    ``"identify"`` (:func:`robustid.identify` with ``options``) or ``"rls"``
    (:class:`~robustid.RLS` with ``options``). For ``"plid"``, ``start`` chooses
    ``x0``: ``"zero"`` (the thesis' ``s(0) = 0``), ``"ten"`` (``s(0) = 10``) or
    ``"near"`` (the true initial state and parameters, each off by 0.1). Estimators
    with different ``group`` labels are drawn in separate panels.

    Examples
    --------
    >>> Estimator("Hampel, close start", start="near", options={"psi": "hampel_tanh"}).kind
    'plid'
    """

    name: str
    kind: str = "plid"
    start: str = "zero"
    options: dict = field(default_factory=dict)
    group: str = ""


@dataclass(frozen=True)
class Condition:
    """A simulation condition: a label and the keyword arguments of ``simulate``.

    Examples
    --------
    >>> Condition("one-sided 5 %", {"epsilon": 0.05, "magnitude": 1000.0}).simulation["epsilon"]
    0.05
    """

    label: str
    simulation: dict = field(default_factory=dict)


@dataclass
class StudyResult:
    """Result of one experiment.

    Attributes
    ----------
    name : str
        The experiment.
    table : pandas.DataFrame
        One row per seed × estimator × condition with the figures of merit at the end
        of the record (``final_error`` is the log10 normalised parameter error).
    curves : dict
        ``(condition, estimator) -> ndarray (seeds, N)`` of the log10 error over time.
    figure : matplotlib.figure.Figure
        Medians over seeds with the interquartile spread, one panel per condition.

    Examples
    --------
    >>> from robustid import study
    >>> r = study.magnitude(seeds=2, n_samples=300)
    >>> r.summary().shape, r.curves[("outliers of 10", "Hampel PLID")].shape
    ((2, 3), (2, 300))
    >>> r.figure.savefig("magnitude.png")  # doctest: +SKIP
    """

    name: str
    table: pd.DataFrame
    curves: dict
    figure: matplotlib.figure.Figure

    def summary(self) -> pd.DataFrame:
        """Median final log10 error by condition (rows) and estimator (columns)."""
        return self.table.pivot_table(
            index="condition",
            columns="estimator",
            values="final_error",
            aggfunc="median",
            sort=False,
        )


def _start(estimator: Estimator, data) -> np.ndarray | None:
    if estimator.start == "zero":
        return None
    if estimator.start == "ten":
        return np.full(3 * data.x.shape[1], 10.0)
    if estimator.start == "near":
        return data.esr_state[0] + 0.1
    raise ValueError(f"unknown start {estimator.start!r}")


def _run_plid(estimator: Estimator, data, order: int) -> dict:
    f = RobustPLID(order, x0=_start(estimator, data), **estimator.options)
    means, _, means_p, covs_p = f.batch_filter(data.z, us=data.u)
    theta = np.concatenate(esr.ab_from_theta(means[:, order:, 0]), axis=-1)
    priors = np.concatenate([f._P0[None], covs_p[:-1]])
    K = priors[:, :, order - 1] / (priors[:, order - 1, order - 1] + f.R)[:, None]
    tx, tt = metrics.covariance_traces(covs_p, order)
    kx, kt = metrics.gain_norms(K, order)
    return {
        "theta": theta,
        "state_error": metrics.state_error(means[:, :order, 0], data.x),
        "log_trace_x": tx,
        "log_trace_theta": tt,
        "gain_x": kx,
        "gain_theta": kt,
        "resets": f.n_resets,
    }


def _run_identify(estimator: Estimator, data, order: int) -> dict:
    result = identify(data.u, data.z, order, **estimator.options)
    # the robust pass's history, ending in identify's final (refined) estimate
    theta = np.vstack([result.theta_history[:-1], result.params])
    return {"theta": theta, "resets": result.filter.n_resets}


def _run_rls(estimator: Estimator, data, order: int) -> dict:
    means = RLS(order, **estimator.options).batch_filter(data.z, us=data.u)[0][:, :, 0]
    theta = np.concatenate([-means[:, :order], means[:, order:]], axis=1)  # θ_arx = [-a, b]
    return {"theta": theta, "resets": 0}


_RUNNERS = {"plid": _run_plid, "identify": _run_identify, "rls": _run_rls}


def _trial(item: tuple) -> tuple[dict, np.ndarray]:
    """Run one (experiment, condition, estimator, seed, plant, samples) item."""
    experiment, ci, condition, estimator, seed, plant, n_samples = item
    data = simulate(
        plant, n_samples, random_state=np.random.default_rng([seed, ci]), **condition.simulation
    )
    order = data.x.shape[1]
    start = time.perf_counter()
    with warnings.catch_warnings():
        # a burst of outliers is the experiment: the guard's resets and the flagged share
        warnings.simplefilter("ignore", DivergenceWarning)
        warnings.simplefilter("ignore", OutlierWarning)
        out = _RUNNERS[estimator.kind](estimator, data, order)
    elapsed = time.perf_counter() - start
    error = metrics.parameter_error(out.pop("theta"), data.theta)
    row = {
        "experiment": experiment,
        "condition": condition.label,
        "estimator": estimator.name,
        "seed": seed,
        "final_error": float(error[-1]),
        "tail_error": float(np.median(error[-max(1, n_samples // 10) :])),
        "resets": out.pop("resets"),
        "us_per_sample": 1e6 * elapsed / n_samples,
    }
    row.update({f"final_{key}": float(value[-1]) for key, value in out.items()})
    row.update({k: v for k, v in condition.simulation.items() if np.isscalar(v)})
    return row, error.astype(np.float32)


def _new_figure(panels: int, name: str):
    cols = min(3, panels)
    rows = -(-panels // cols)
    fig = matplotlib.figure.Figure(figsize=(4.2 * cols, 3.0 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, sharey=True, squeeze=False).ravel()
    for ax in axes[panels:]:
        ax.set_visible(False)
    fig.suptitle(f"{name}: median and interquartile range over seeds", fontsize=10)
    return fig, axes


def _band(ax, x, values, label):
    q1, med, q3 = np.nanpercentile(np.where(np.isfinite(values), values, np.nan), [25, 50, 75], 0)
    (line,) = ax.plot(x, med, lw=1.2, label=label)
    ax.fill_between(x, q1, q3, color=line.get_color(), alpha=0.2, lw=0)


def _time_figure(name, curves, conditions, estimators) -> matplotlib.figure.Figure:
    """One panel per condition and estimator group: log10 error against time."""
    groups = list(dict.fromkeys(e.group for e in estimators))
    panels = [(c, g) for c in conditions for g in groups]
    fig, axes = _new_figure(len(panels), name)
    for ax, (condition, group) in zip(axes, panels, strict=False):
        for estimator in (e for e in estimators if e.group == group):
            err = curves[(condition.label, estimator.name)]
            _band(ax, np.arange(1, err.shape[1] + 1), err, estimator.name)
        ax.set_title(", ".join(t for t in (condition.label, group) if t), fontsize=9)
        ax.set_xlabel("sample k")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    axes[0].set_ylabel(r"$\log_{10}\,\|\hat\theta-\theta\|/\|\theta\|$")
    return fig


def _sweep_figure(name, table, variable, estimators) -> matplotlib.figure.Figure:
    """Final log10 error against a swept simulation variable (one line per estimator)."""
    fig, (ax,) = _new_figure(1, name)
    for estimator in estimators:
        rows = table[table.estimator == estimator.name]
        grid = rows.pivot_table(index="seed", columns=variable, values="final_error")
        _band(ax, grid.columns.to_numpy(), grid.to_numpy(), estimator.name)
    ax.set_xlabel(variable)
    ax.set_ylabel(r"final $\log_{10}$ normalised parameter error")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def run_experiment(
    name: str,
    conditions: list[Condition],
    estimators: list[Estimator],
    plant,
    *,
    seeds: int,
    n_samples: int,
    executor=None,
    progress: bool = False,
    sweep: str | None = None,
) -> StudyResult:
    """Run every condition × estimator × seed and collect the table, curves and figure.

    The figure shows the error against time, or with ``sweep`` (a simulation keyword
    such as ``"epsilon"``) the final error against that variable.

    Examples
    --------
    A small experiment of one's own: Hampel with and without the open-loop correction.

    >>> from robustid.data.simulation import thesis_plant
    >>> hampel = {"psi": "hampel_tanh", "R": 0.02, "Q": 0.02}
    >>> r = run_experiment(
    ...     "mine",
    ...     [Condition("one-sided 20 %", {"epsilon": 0.2})],
    ...     [Estimator("thesis", options={**hampel, "open_loop_correction": False}),
    ...      Estimator("corrected", options=hampel)],
    ...     thesis_plant(), seeds=2, n_samples=400,
    ... )
    >>> len(r.table)
    4
    """
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 20:
        raise ValueError(f"n_samples must be an integer >= 20, got {n_samples!r}")
    items = [
        (name, ci, condition, estimator, seed, plant, n_samples)
        for ci, condition in enumerate(conditions)
        for estimator in estimators
        for seed in range(seeds)
    ]
    results = map_ordered(_trial, items, executor=executor, progress=progress, desc=name)
    table = pd.DataFrame([row for row, _ in results])
    curves: dict = {}
    for (_, _, condition, estimator, *_), (_, err) in zip(items, results, strict=True):
        curves.setdefault((condition.label, estimator.name), []).append(err)
    curves = {key: np.stack(value) for key, value in curves.items()}
    if sweep is None:
        figure = _time_figure(name, curves, conditions, estimators)
    else:
        figure = _sweep_figure(name, table, sweep, estimators)
    return StudyResult(name, table, curves, figure)
