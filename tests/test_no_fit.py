"""The no-fit warning (issue 23): a record no linear structure fits is never returned
silently."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import robustid
from robustid import NoFitWarning, RobustIDWarning, select_structure
from robustid.identification._fitcheck import estimation_fit
from robustid.model import esr

from ._daisy import daisy


def _unrelated(n=600, seed=0):
    """y independent white noise beside the input."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=n), rng.normal(size=n)


def _squared(n=600, seed=1):
    """A strongly nonlinear plant: y[k] = u[k-1]² (no linear part for a symmetric u)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n)
    return u, np.r_[0.0, u[:-1] ** 2] + 0.01 * rng.normal(size=n)


def _no_fit_warnings(call):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = call()
    return result, [w for w in caught if issubclass(w.category, NoFitWarning)]


def test_the_class():
    assert issubclass(NoFitWarning, RobustIDWarning)
    assert issubclass(NoFitWarning, UserWarning)


@pytest.mark.parametrize("record", [_unrelated, _squared])
def test_identify_warns_with_the_figure(record):
    u, y = record()
    model, found = _no_fit_warnings(lambda: robustid.identify(u, y, 2, random_state=0))
    assert len(found) == 1
    # the figure quoted is the model's own free-run fit on the record (flags left out)
    fit = estimation_fit(model.structure, model.theta, u, y, model.outliers)
    assert fit < 0
    assert f"{fit:.1f} %" in str(found[0].message)
    assert found[0].filename == __file__  # the caller's line


@pytest.mark.parametrize("record", [_unrelated, _squared])
def test_select_structure_warns_when_every_candidate_fails(record):
    u, y = record()
    sel, found = _no_fit_warnings(lambda: select_structure(u, y, orders=[1, 2, 3],
                                                           delays=[1, 2], random_state=0))
    assert (sel.table["estimation_fit"] < 0).all()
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
    assert estimation_fit(model.structure, model.theta, est.u, est.y, model.outliers) > 80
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
    assert estimation_fit(s, theta, u, noisy, flags) == pytest.approx(expected, abs=1.0)
