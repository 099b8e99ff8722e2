"""The experiments of the thesis' chapter 5 (:ref:`theory-study`), and our additions.

Every function takes ``seeds`` (Monte Carlo runs per condition and estimator),
``n_samples``, ``executor`` (None: a process pool over all cores for many runs, else
serial; ``"serial"``; or any ``concurrent.futures.Executor``) and
``progress`` (a tqdm bar), and returns
a :class:`~robustid.study.StudyResult` (tidy table, error curves, figure). The thesis'
robust PLID is run exactly as published: ``s(0) = 0``, ``P(0) = 10³``, ``R = Q = 0.02``,
the covariance propagated without the open-loop correction; "robustid" rows add what
this package contributes (the robust start of :func:`robustid.identify` and the
open-loop correction of :ref:`theory-open-loop`).
"""

from __future__ import annotations

import numpy as np

from ..data.simulation import intro_plant, thesis_plant
from ._engine import Condition, Estimator, StudyResult, run_experiment

__all__ = [
    "rls_intro",
    "contamination",
    "initial_conditions",
    "burst",
    "magnitude",
    "breakdown",
    "open_loop",
    "EXPERIMENTS",
]

THESIS = {"R": 0.02, "Q": 0.02, "P0": 1e3, "open_loop_correction": False}
PSI_NAMES = {
    None: "non-robust", "huber": "Huber", "hampel_tanh": "Hampel", "reject": "hard rejection"
}


def _thesis_plid(psi, **changes) -> Estimator:
    return Estimator(f"{PSI_NAMES[psi]} PLID", options={**THESIS, "psi": psi, **changes})


ROBUSTID = Estimator(
    "robustid identify", kind="identify", options={"R": 0.02, "Q": 0.02, "offset": False}
)


def _pct(eps: float) -> str:
    return f"{100 * eps:g} %"


def rls_intro(*, seeds=10, n_samples=1000, executor=None, progress=False) -> StudyResult:
    """RLS on y[k+1] = 0.8 y[k] + 0.6 u[k] + v[k]: Gaussian noise vs 20 % outliers of 1000.

    Examples
    --------
    >>> r = rls_intro(seeds=2, n_samples=400)
    >>> bool(r.summary().loc["20 % outliers of 1000", "RLS"] > -0.5)
    True
    """
    base = {"noise_variance": 0.0, "state_noise": 0.02}
    conditions = [
        Condition("Gaussian noise", base),
        Condition("20 % outliers of 1000", {**base, "epsilon": 0.2, "magnitude": 1000.0}),
    ]
    estimators = [
        Estimator("RLS", kind="rls"),
        Estimator("robust RLS (Hampel)", kind="rls", options={"psi": "hampel_tanh"}),
    ]
    return run_experiment(
        "rls_intro", conditions, estimators, intro_plant(), seeds=seeds, n_samples=n_samples,
        executor=executor, progress=progress,
    )


def contamination(
    *,
    seeds=10,
    n_samples=2000,
    executor=None,
    progress=False,
    epsilons=(0.0, 0.01, 0.05, 0.10, 0.15, 0.40),
    noises=("symmetric", "one-sided"),
) -> StudyResult:
    """5.1: non-robust, Huber (b = 1.4), Hampel and hard rejection PLID over ε, both noises.

    Examples
    --------
    >>> r = contamination(seeds=2, n_samples=500, epsilons=(0.05,), noises=("one-sided",))
    >>> list(r.summary().columns)
    ['non-robust PLID', 'Huber PLID', 'Hampel PLID', 'hard rejection PLID']
    """
    conditions = [
        Condition(f"{noise} {_pct(eps)}", {"noise": noise, "epsilon": eps, "magnitude": 1000.0})
        for noise in noises
        for eps in epsilons
    ]
    estimators = [_thesis_plid(psi) for psi in (None, "huber", "hampel_tanh", "reject")]
    return run_experiment(
        "contamination",
        conditions,
        estimators,
        thesis_plant(),
        seeds=seeds,
        n_samples=n_samples,
        executor=executor,
        progress=progress,
    )


def initial_conditions(*, seeds=10, n_samples=2000, executor=None, progress=False) -> StudyResult:
    """5.3: the thesis' three starts for each robust ψ at 15 %, and robustid's robust start.

    As in the thesis the state noise is removed from the plant; every filter is told so
    (``Q = 0``): a stochastic PLID with a mis-specified ``Q`` is biased.

    Examples
    --------
    >>> r = initial_conditions(seeds=1, n_samples=300)
    >>> r.table.estimator.nunique()
    10
    """
    starts = [
        ("s(0)=10, P(0)=1e3", "ten", 1e3),
        ("s(0) off by 0.1, P(0)=1e3", "near", 1e3),
        ("s(0) off by 0.1, P(0)=10", "near", 10.0),
    ]
    estimators = [
        Estimator(
            f"{PSI_NAMES[psi]}, {label}",
            start=start,
            group=label,
            options={**THESIS, "psi": psi, "P0": p0, "Q": 0.0},
        )
        for label, start, p0 in starts
        for psi in ("huber", "hampel_tanh", "reject")
    ]
    estimators.append(
        Estimator(
            ROBUSTID.name,
            kind="identify",
            group="robust start",
            options={"R": 0.02, "Q": 0.0, "offset": False},
        )
    )
    conditions = [
        Condition(
            "one-sided 15 %, no state noise",
            {"epsilon": 0.15, "magnitude": 1000.0, "state_noise": 0.0},
        )
    ]
    return run_experiment(
        "initial_conditions",
        conditions,
        estimators,
        thesis_plant(),
        seeds=seeds,
        n_samples=n_samples,
        executor=executor,
        progress=progress,
    )


def burst(*, seeds=10, n_samples=1000, executor=None, progress=False) -> StudyResult:
    """5.4: 100 clean samples, 100 outliers only, then clean; recovery after the burst.

    The table adds ``burst_end_error`` (the log10 error at the burst's last sample) and
    ``recovery_steps`` (samples after the burst until the error is back within 0.1 of
    its level just before the burst; ``n_samples - 200`` if never).

    Examples
    --------
    >>> r = burst(seeds=2, n_samples=400)
    >>> int(r.table.set_index("estimator").loc["non-robust PLID", "recovery_steps"].min())
    200
    """
    start, stop = 100, 200
    if isinstance(n_samples, (int, np.integer)) and n_samples <= stop:
        raise ValueError(
            f"n_samples must exceed {stop} (the burst covers samples {start} to {stop - 1} and "
            f"the recovery is measured after it), got {n_samples}"
        )
    conditions = [Condition("burst of 100 outliers at k = 100", {"burst": (start, stop)})]
    estimators = [
        _thesis_plid(None),
        _thesis_plid("huber"),
        _thesis_plid("hampel_tanh"),
        Estimator(
            "Hampel PLID + open-loop correction",
            options={**THESIS, "psi": "hampel_tanh", "open_loop_correction": True},
        ),
        ROBUSTID,
    ]
    result = run_experiment(
        "burst", conditions, estimators, thesis_plant(), seeds=seeds, n_samples=n_samples,
        executor=executor, progress=progress,
    )
    curves = [result.curves[(conditions[0].label, e.name)] for e in estimators]
    result.table["burst_end_error"] = np.concatenate([c[:, stop - 1] for c in curves])
    result.table["recovery_steps"] = np.concatenate([_recovery(c, start, stop) for c in curves])
    return result


def _recovery(errors: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Samples after the burst until the error is back within 0.1 of its pre-burst level."""
    before = errors[:, start - 1]
    after = errors[:, stop:] <= (before + 0.1)[:, None]
    return np.where(after.any(axis=1), after.argmax(axis=1), errors.shape[1] - stop)


def magnitude(*, seeds=10, n_samples=2000, executor=None, progress=False) -> StudyResult:
    """5.5: outliers (10 %) of magnitude 1000 vs 10 from step 100; bias vs outlier size.

    Examples
    --------
    >>> r = magnitude(seeds=2, n_samples=500)
    >>> bias = r.summary()["non-robust PLID"]
    >>> bool(bias["outliers of 1000"] > bias["outliers of 10"])
    True
    """
    conditions = [
        Condition(f"outliers of {m:g}", {"epsilon": 0.10, "magnitude": m, "outlier_start": 100})
        for m in (1000.0, 10.0)
    ]
    estimators = [_thesis_plid(psi) for psi in (None, "huber", "hampel_tanh")]
    return run_experiment(
        "magnitude", conditions, estimators, thesis_plant(), seeds=seeds, n_samples=n_samples,
        executor=executor, progress=progress,
    )


def breakdown(
    *,
    seeds=10,
    n_samples=2000,
    executor=None,
    progress=False,
    epsilons=(0.0, 0.1, 0.2, 0.3, 0.4, 0.45, 0.5, 0.55, 0.6),
) -> StudyResult:
    """5.6: 45 % and 55 % outliers and a sweep of ε from 0 to 60 % (final error vs ε).

    Examples
    --------
    >>> r = breakdown(seeds=1, n_samples=600, epsilons=(0.0, 0.4))
    >>> sorted(r.table.epsilon.unique().tolist())
    [0.0, 0.4]
    """
    conditions = [
        Condition(f"one-sided {_pct(eps)}", {"epsilon": eps, "magnitude": 1000.0})
        for eps in epsilons
    ]
    estimators = [_thesis_plid("huber"), _thesis_plid("hampel_tanh"), ROBUSTID]
    return run_experiment(
        "breakdown",
        conditions,
        estimators,
        thesis_plant(),
        seeds=seeds,
        n_samples=n_samples,
        executor=executor,
        progress=progress,
        sweep="epsilon",
    )


def open_loop(*, seeds=10, n_samples=2000, executor=None, progress=False) -> StudyResult:
    """Spec §4: the thesis' covariance propagation vs the open-loop correction (Hampel ψ).

    Examples
    --------
    >>> r = open_loop(seeds=1, n_samples=300)
    >>> r.table.estimator.nunique(), len(r.table)
    (4, 8)
    """
    conditions = [
        Condition(f"one-sided {_pct(eps)}", {"epsilon": eps, "magnitude": 1000.0})
        for eps in (0.15, 0.40)
    ]
    estimators = [
        Estimator(
            f"{'open-loop correction' if olc else 'thesis'}, {label}",
            start=start,
            group=label,
            options={**THESIS, "psi": "hampel_tanh", "P0": p0, "open_loop_correction": olc},
        )
        for label, start, p0 in (
            ("s(0)=0, P(0)=1e3", "zero", 1e3),
            ("s(0) off by 0.1, P(0)=10", "near", 10.0),
        )
        for olc in (False, True)
    ]
    return run_experiment(
        "open_loop", conditions, estimators, thesis_plant(), seeds=seeds, n_samples=n_samples,
        executor=executor, progress=progress,
    )


EXPERIMENTS = {
    f.__name__: f
    for f in (rls_intro, contamination, initial_conditions, burst, magnitude, breakdown, open_loop)
}
