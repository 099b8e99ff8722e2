"""identify as explicit stages (robustid.identification.pipeline): the stages, the pluggable
refinement, the events that replace warnings as control flow, and one structure choice shared by
select_structure and identify(order="auto", delay="auto")."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from _daisy import daisy

import robustid
from robustid import esr, identify, select_structure
from robustid.data.simulation import simulate, thesis_plant
from robustid.identification.pipeline import (
    MaximumLikelihood,
    Options,
    Problem,
    Refined,
    run,
)
from robustid.robust.offline.start import Fallback

#: Samples of each record in the agreement test (short: the test ranks 80 candidates twice).
SHORT = 300


def _spikes(y, share, seed, size=10.0):
    """``y`` with ``share`` of its samples replaced by spikes at mean ± size sd."""
    rng = np.random.default_rng(seed)
    z = y.copy()
    bad = rng.random(y.size) < share
    z[bad] = np.mean(y) + rng.choice([-1.0, 1.0], bad.sum()) * size * np.std(y)
    return z


def _plant(seed, theta, delay, m=1):
    """A record of the structure ``(2, m, delay)`` with white inputs, 10 % spikes."""
    rng = np.random.default_rng(seed)
    n = 2
    st = esr.Structure(n, m, delay, offset=True)
    u = rng.normal(size=(SHORT, m))
    y = robustid.validation.simulate(st, theta, u) + 0.05 * rng.normal(size=SHORT)
    return (u[:, 0] if m == 1 else u), _spikes(y, 0.1, seed)


def _record(name):
    if name.startswith("thesis"):
        seed = int(name[-1])
        data = simulate(thesis_plant(), SHORT, epsilon=0.1, magnitude=1000.0,
                        random_state=seed)
        return data.u, data.z
    if name == "plant delay 3":
        return _plant(3, [-1.2, 0.5, 1.0, 0.4, 2.0], 3)
    if name == "plant two inputs":
        return _plant(4, [-1.2, 0.5, 1.0, 0.4, 0.5, -0.3, 1.0], [1, 2], m=2)
    base, _, channel = name.partition(":")
    rec = daisy(base)
    u, y = rec.u[:SHORT], rec.y[:SHORT]
    if y.ndim == 2:  # the CD-player arm: one output at a time, both inputs
        y = y[:, int(channel)]
    return u, y


#: The records, with the true structure of the simulated ones that have one (order, delay).
RECORDS = {"dryer": None, "heating_system": None, "ballbeam": None, "CD_player_arm:0": None,
           "CD_player_arm:1": None, "thermic_res_wall": None, "thesis 0": (3, (1,)),
           "thesis 1": (3, (1,)), "thesis 2": (3, (1,)), "plant delay 3": (2, (3,)),
           "plant two inputs": (2, (1, 2))}


@pytest.mark.parametrize("name", RECORDS)
def test_select_structure_and_auto_identify_choose_the_same_structure(name):
    """Every shared DaISy record (its first 300 samples) and simulated ones with 10 %
    outliers: ``select_structure(u, y)`` and ``identify(u, y, "auto", delay="auto")``
    choose one structure (they chose (3, 2) and (3, 3) on the dryer's estimation part),
    the true one on the simulated records."""
    u, y = _record(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # excitation / outlier shares of short records
        sel = select_structure(u, y, random_state=0)
        fit = identify(u, y, "auto", delay="auto", random_state=0)
    delay = sel.delay if isinstance(sel.delay, tuple) else (sel.delay,)
    assert (fit.order, fit.delay) == (sel.order, delay)
    if RECORDS[name] is not None:
        assert (sel.order, delay) == RECORDS[name]


def test_the_dryer_delay_is_its_dead_time():
    """On the dryer's estimation part order 3 with delay 2 has the best BIC of the grid (a
    free leading coefficient soaks up the dead time), 4.6 below delay 3; the delay of the
    chosen order is the one whose free run fits the record best: 3, the record's 3 samples
    of dead time (identify's delay-first search found 3, select_structure 2: they now
    agree)."""
    rec = daisy("dryer")
    n_est = 2 * rec.y.size // 3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sel = select_structure(rec.u[:n_est], rec.y[:n_est], random_state=0)
    best = sel.table.iloc[0]
    assert (int(best["order"]), int(best["delay"])) == (3, 2)
    table = sel.table.set_index(["order", "delay"])
    assert 2.0 < table["bic"][(3, 3)] - table["bic"][(3, 2)] < 6.0
    assert table.loc[3, "estimation_fit"].idxmax() == 3
    assert (sel.order, sel.delay) == (3, 3)


def test_each_order_is_ranked_at_its_best_free_run_delay():
    """Ballbeam (open-loop unstable: its output's past predicts it, the one-step
    likelihood is nearly flat in the delay) with 15 % spikes: BIC ranks order 3 with
    delay 8 first (8.6 below delay 0), although its free run on the record is the worst of
    order 3's (66 % against 68–70 % for delays 0–3); each order is represented by its
    best free run (delays 1–3 here, as many parameters), and BIC ranks those."""
    rec = daisy("ballbeam")
    n_est = 2 * rec.y.size // 3
    y = rec.y[:n_est].copy()  # benchmarks/real_data.py's spikes (15 %, seed 0)
    rng = np.random.default_rng([0, 15])
    bad = rng.choice(n_est, round(0.15 * n_est), replace=False)
    y[bad] = y.mean() + rng.choice([-1.0, 1.0], bad.size) * 10.0 * y.std()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sel = select_structure(rec.u[:n_est], y, orders=[2, 3], delays=[0, 1, 2, 3, 8],
                               random_state=0)
    table = sel.table
    assert (int(table["order"][0]), int(table["delay"][0])) == (3, 8)
    fits = table.set_index(["order", "delay"])["estimation_fit"]
    assert fits[3].idxmin() == 8
    best = {n: fits[n].drop(0).idxmax() for n in (2, 3)}  # delays 1-3 and 8
    bic = table.set_index(["order", "delay"])["bic"]
    assert sel.order == min(best, key=lambda n: bic[(n, best[n])])
    assert sel.delay == best[sel.order]


def _record_with_spikes(n=600):
    data = simulate(thesis_plant(), n, epsilon=0.1, magnitude=1000.0, random_state=0)
    return data


def test_the_stages_are_identify():
    """identify is the sequence of stages on one options record: run() on the same
    problem gives its parameters, flags and start."""
    data = _record_with_spikes()
    st = esr.Structure(3, offset=False)
    out = run(Problem.of(st, data.u, data.z), Options(random_state=0))
    result = identify(data.u, data.z, 3, offset=False, random_state=0)
    np.testing.assert_array_equal(out.refined.theta, result.params)
    np.testing.assert_array_equal(out.refined.outliers, result.outliers)
    assert out.start.guess.method == result.start.method
    assert out.start.method == "lts" and out.start.fallbacks == ()
    assert np.all(result.outliers[data.outliers])


def test_the_start_reports_its_fallbacks_as_data():
    """A fallback of the offline start is data of the start (method, iv, the reasons, an
    event), and one warning at the surface, at the caller's line: with 30 % spikes an
    order-6 start finds too few ARX rows free of gross outliers."""
    from robustid.identification.pipeline import GrossScreen, OfflineStart

    data = simulate(thesis_plant(), 300, epsilon=0.3, magnitude=1000.0, random_state=0)
    problem = Problem.of(esr.Structure(6, offset=False), data.u, data.z)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a stage never warns
        start = OfflineStart()(problem, Options(random_state=0), GrossScreen()(problem))
    assert (start.method, start.iv) == ("lts", True)
    assert start.fallbacks == (Fallback("screen", "screen at 4.0 sd", "screen at 4.0 sd, "
                                        "flagged samples interpolated in the regressors",
                                        "too few clean rows"),)
    # the 0.1 label, derived from the records
    assert start.guess.method == ("lts+iv (too few clean rows: screen at 4.0 sd, flagged "
                                  "samples interpolated in the regressors)")
    assert [e.message[:33] for e in start.events] == ["initial_guess: too few usable ARX"]
    with pytest.warns(UserWarning, match="initial_guess: too few usable") as caught:
        warnings.simplefilter("ignore", robustid.OutlierWarning)  # 30 % are outliers
        result = identify(data.u, data.z, 6, offset=False, random_state=0)
    mine = [w for w in caught if "initial_guess" in str(w.message)]
    assert len(mine) == 1 and mine[0].filename == __file__
    # the model JSON keeps the label and the records (a 0.1 file has the label only)
    saved = json.loads(json.dumps(result.to_dict()))["initial"]
    assert saved["method"] == start.guess.method
    assert [Fallback(**f) for f in saved["fallbacks"]] == list(start.fallbacks)


def test_identify_emits_each_warning_once_at_the_callers_line(monkeypatch):
    """With every maximum-likelihood fit stopped after one evaluation (and no start taken
    as settled: ``SETTLED = 0``, else a later fit from an earlier one's step may stop
    there, converged), identify fits several that do not converge (the noise forms, the
    starts, the refit after the re-screen): the stages return that as data (``converged``
    False, an event), and identify warns one ConvergenceWarning per distinct message, at
    the caller's line."""
    import robustid.likelihood as likelihood
    import robustid.likelihood._problem as problem

    quiet = likelihood._estimate
    calls = []

    def stopped(*args, **kwargs):
        calls.append(kwargs.get("noise"))
        return quiet(*args, **{**kwargs, "maxiter": 1})

    monkeypatch.setattr(likelihood, "_estimate", stopped)
    monkeypatch.setattr(problem, "SETTLED", 0.0)
    data = _record_with_spikes()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = identify(data.u, data.z, 3, offset=False, random_state=0)
    assert len(calls) > 2 and not result.converged
    keys = [(w.category, str(w.message)) for w in caught]
    assert len(keys) == len(set(keys))
    mine = [w for w in caught if w.category is robustid.ConvergenceWarning]
    assert len(mine) == 1 and mine[0].filename == __file__
    assert str(mine[0].message) == likelihood.nonconvergence(result.ml)


class _CountingML(MaximumLikelihood):
    """A refinement plugged in: the maximum likelihood, counting its calls."""

    name = "counted ml"

    def __init__(self):
        self.calls = 0

    def __call__(self, problem, options, start, robust, flags) -> Refined:
        self.calls += 1
        return super().__call__(problem, options, start, robust, flags)


def test_refine_takes_any_refinement():
    data = _record_with_spikes()
    plug = _CountingML()
    result = identify(data.u, data.z, 3, offset=False, refine=plug, random_state=0)
    reference = identify(data.u, data.z, 3, offset=False, random_state=0)
    assert plug.calls == 1 and result.refine == "counted ml"
    np.testing.assert_array_equal(result.params, reference.params)
    with pytest.raises(ValueError, match="refine must be"):
        identify(data.u, data.z, 3, refine="pem")
