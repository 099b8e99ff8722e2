"""The no-fit warning (issue 23): a record no linear structure fits is never returned
silently."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _daisy import daisy

import robustid
from robustid import NoFitWarning, RobustIDWarning, select_structure
from robustid.identification._fitcheck import estimation_fit
from robustid.model import esr


def _unrelated(n=600, seed=0):
    """y independent white noise beside the input."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=n), rng.normal(size=n)


def _even(n=600, seed=1):
    """A strongly nonlinear plant: y[k] = cos(2 u[k-1]) (even: no linear part for a
    symmetric u)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n)
    return u, np.r_[0.0, np.cos(2.0 * u[:-1])] + 0.01 * rng.normal(size=n)


def _no_fit_warnings(call):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = call()
    return result, [w for w in caught if issubclass(w.category, NoFitWarning)]


def test_the_class():
    assert issubclass(NoFitWarning, RobustIDWarning)
    assert issubclass(NoFitWarning, UserWarning)


@pytest.mark.parametrize("record", [_unrelated, _even])
def test_identify_warns_with_the_figure(record):
    u, y = record()
    model, found = _no_fit_warnings(lambda: robustid.identify(u, y, 2, random_state=0))
    assert len(found) == 1
    # the figure quoted is the model's own free-run fit on the record (flags left out)
    fit, chance = estimation_fit(model.structure, model.params, u, y, model.outliers)
    assert fit <= chance < 3  # not above what 7 parameters reach on 600 samples of noise
    assert f"{fit:.1f} %" in str(found[0].message)
    assert found[0].filename == __file__  # the caller's line


@pytest.mark.parametrize("record", [_unrelated, _even])
def test_select_structure_warns_when_every_candidate_fails(record):
    u, y = record()
    sel, found = _no_fit_warnings(lambda: select_structure(u, y, orders=[1, 2, 3],
                                                           delays=[1, 2], random_state=0))
    assert (sel.table["estimation_fit"] <= sel.table["chance_fit"]).all()
    assert len(found) == 1 and "every candidate (6" in str(found[0].message)


def test_order_auto_warns_once():
    u, y = _unrelated()
    _, found = _no_fit_warnings(lambda: robustid.identify(u, y, "auto", delay=1,
                                                          random_state=0))
    assert len(found) == 1


def test_silent_on_a_record_that_fits():
    rec = daisy("dryer")
    est, _ = rec.split(2 / 3)
    model, found = _no_fit_warnings(lambda: robustid.identify(est.u, est.y, 3, delay=3,
                                                              random_state=0))
    assert not found
    assert estimation_fit(model.structure, model.params, est.u, est.y, model.outliers)[0] > 80
    sel, found = _no_fit_warnings(lambda: select_structure(est.u, est.y, orders=[2, 3],
                                                           delays=[3], random_state=0))
    assert not found and (sel.table["estimation_fit"] > 80).all()


def test_estimation_fit_is_matlabs_nrmse():
    rng = np.random.default_rng(2)
    u = rng.normal(size=300)
    y = np.zeros(300)
    for k in range(1, 300):
        y[k] = 0.8 * y[k - 1] + u[k - 1]
    noisy = y + 0.5 * rng.normal(size=300)
    flags = np.zeros(300, bool)
    flags[::7] = True
    noisy[flags] = 1e6  # flagged: left out
    theta = np.array([-0.8, 1.0])
    s = esr.Structure(1, offset=False)
    keep = ~flags
    # the true model from zero initial state: the simulation is y itself
    expected = 100 * (1 - np.linalg.norm(noisy[keep] - y[keep])
                      / np.linalg.norm(noisy[keep] - noisy[keep].mean()))
    fit, chance = estimation_fit(s, theta, u, noisy, flags)
    assert fit == pytest.approx(expected, abs=1.0)
    # the chance bound: the 99 % quantile of least squares' R² on k = 3 regressors
    # (Beta(k/2, (N-k)/2)), here from a simulation of regressions on pure noise
    rng = np.random.default_rng(3)
    scored = int(keep.sum())
    r2 = []
    for _ in range(4000):
        x, e = rng.normal(size=(scored, 3)), rng.normal(size=scored)
        e = e - e.mean()
        r = e - x @ np.linalg.lstsq(x, e, rcond=None)[0]
        r2.append(1 - r @ r / (e @ e))
    assert chance == pytest.approx(100 * (1 - np.sqrt(1 - np.quantile(r2, 0.99))), rel=0.1)


def test_the_state_space_family_warns_too():
    u, y = _even()
    _, found = _no_fit_warnings(lambda: robustid.identify_ss(u, y, 2))
    assert len(found) == 1 and "state-space model (order 2)" in str(found[0].message)
    assert found[0].filename == __file__
    rng = np.random.default_rng(4)  # two outputs, the second unrelated to the inputs
    u2 = rng.normal(size=(800, 2))
    y2 = np.column_stack([np.r_[0.0, u2[:-1, 0] + 0.5 * u2[:-1, 1]], rng.normal(size=800)])
    _, found = _no_fit_warnings(lambda: robustid.identify(u2, y2, 1, delay=1, model="ss"))
    assert len(found) == 1 and "output y2 " in str(found[0].message)
    assert found[0].filename == __file__  # identify's caller, as identify_ss's


def test_the_state_space_family_is_silent_on_a_record_that_fits():
    est, _ = daisy("dryer").split(2 / 3)
    _, found = _no_fit_warnings(lambda: robustid.identify(est.u, est.y, 3, delay=3,
                                                          model="ss"))
    assert not found


def test_the_refinements_free_run_fit_is_the_one_the_check_would_compute():
    """The fit the refinement's focus check computed for the model it returns, reused by
    the no-fit check, is compare()'s fit of that model on the unflagged samples."""
    from robustid.data.simulation import simulate, thesis_plant
    from robustid.identification.pipeline import Options, Problem, run
    from robustid.validation import compare

    data = simulate(thesis_plant(), 800, epsilon=0.1, magnitude=1000.0, random_state=3)
    problem = Problem.of(esr.Structure(3, offset=True), data.u, data.z)
    refined = run(problem, Options(random_state=0)).refined
    assert refined.free_run_fit is not None
    scored = np.where(refined.outliers, np.nan, problem.z)
    assert refined.free_run_fit == compare(problem.structure, refined.theta, problem.held,
                                           scored).fit
    assert estimation_fit(problem.structure, refined.theta, problem.held, problem.z,
                          refined.outliers, known=refined.free_run_fit) == estimation_fit(
        problem.structure, refined.theta, problem.held, problem.z, refined.outliers)
