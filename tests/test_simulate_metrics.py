"""Simulator noise models and the study's metrics (spec §7)."""

import importlib
import sys

import numpy as np
import pytest

import robustid
from robustid import metrics
from robustid.data.simulation import contaminate, simulate, thesis_plant


def test_robustid_simulate_is_the_function():
    assert robustid.simulate is simulate
    from robustid import simulate as imported

    d = imported(thesis_plant(), 40, random_state=3)
    np.testing.assert_array_equal(d.z, robustid.simulate(thesis_plant(), 40, random_state=3).z)


def test_old_simulate_module_warns_and_stays_callable(monkeypatch):
    # importing the shim rebinds robustid.simulate: undone at teardown
    monkeypatch.setattr(robustid, "simulate", robustid.simulate)
    monkeypatch.setitem(sys.modules, "robustid.simulate", None)  # removed at teardown
    monkeypatch.delitem(sys.modules, "robustid.simulate")
    with pytest.warns(DeprecationWarning, match="robustid.data.simulation"):
        old = importlib.import_module("robustid.simulate")
    with pytest.warns(DeprecationWarning):
        from robustid.simulate import simulate as old_simulate
        from robustid.simulate import thesis_plant as old_plant
    assert old_simulate is simulate and old_plant is thesis_plant
    assert robustid.simulate is old  # the import system's rebinding ...
    d = robustid.simulate(thesis_plant(), 40, random_state=3)  # ... keeps the call working
    np.testing.assert_array_equal(d.z, simulate(thesis_plant(), 40, random_state=3).z)


def test_simulation_is_seeded_and_follows_the_difference_equation():
    d1 = simulate(thesis_plant(), 300, random_state=7)
    d2 = simulate(thesis_plant(), 300, random_state=np.random.default_rng(7))
    np.testing.assert_array_equal(d1.z, d2.z)
    d = simulate(thesis_plant(), 300, state_noise=0.0, noise_variance=0.0, random_state=1)
    y, u = d.y, d.u
    # y[k+1] = 1.8 y[k] - 1.3 y[k-1] + 0.4 y[k-2] + u[k]
    np.testing.assert_allclose(
        y[3:], 1.8 * y[2:-1] - 1.3 * y[1:-2] + 0.4 * y[:-3] + u[2:-1], atol=1e-9
    )
    np.testing.assert_array_equal(d.theta, [-1.8, 1.3, -0.4, 1.0, 0.0, 0.0])


def test_input_variance_and_contamination_share():
    d = simulate(thesis_plant(), 20000, epsilon=0.1, random_state=2)
    assert np.var(d.u) == pytest.approx(2.0, rel=0.05)
    assert d.outliers.mean() == pytest.approx(0.1, abs=0.01)
    np.testing.assert_array_equal(d.v[d.outliers], 1000.0)
    clean = d.v[~d.outliers]
    assert np.var(clean) == pytest.approx(0.02, rel=0.05)


def test_symmetric_burst_and_start():
    v, bad = contaminate(5000, noise="symmetric", epsilon=0.2, random_state=3)
    assert np.std(v[bad]) == pytest.approx(np.sqrt(0.02e6), rel=0.1)
    assert abs(np.mean(v[bad])) < 10.0
    v, bad = contaminate(400, burst=(100, 200), random_state=3)
    assert bad[100:200].all() and not bad[:100].any() and not bad[200:].any()
    v, bad = contaminate(400, epsilon=0.5, outlier_start=100, random_state=3)
    assert not bad[:100].any() and bad[100:].mean() > 0.35


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"noise": "both"}, "noise"),
        ({"epsilon": 1.5}, "epsilon"),
        ({"burst": (5, 2)}, "burst"),
        ({"noise_variance": -1.0}, "noise_variance"),
    ],
)
def test_contaminate_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        contaminate(10, **kwargs)


def test_simulate_validation():
    with pytest.raises(TypeError, match="plant"):
        simulate([1.0], 10)
    with pytest.raises(ValueError, match="n_samples"):
        simulate(thesis_plant(), 0)
    with pytest.raises(ValueError, match="u must have"):
        simulate(thesis_plant(), 10, u=np.zeros(5))


def test_metrics_known_values():
    assert metrics.parameter_error([1.1, 0.0], [1.0, 0.0]) == pytest.approx(-1.0)
    hist = metrics.parameter_error(np.array([[1.0, 0.0], [1.0, 0.1]]), [1.0, 0.0])
    assert hist.shape == (2,)
    assert metrics.parameter_error(thesis_plant(), thesis_plant()) == -np.inf
    with pytest.raises(ValueError, match="same order"):
        metrics.parameter_error([1.0], [1.0, 2.0])
    tx, tt = metrics.covariance_traces(np.stack([np.eye(6), 10 * np.eye(6)]), 2)
    np.testing.assert_allclose(tx, [np.log10(2), np.log10(20)])
    np.testing.assert_allclose(tt, [np.log10(4), np.log10(40)])
    kx, kt = metrics.gain_norms(np.array([[3.0], [4.0], [0.0], [0.0], [0.0], [12.0]]), 2)
    assert (kx, kt) == (5.0, 12.0)
    assert metrics.state_error([[1.0, 1.0]], [[1.0, 1.0]])[0] == 0.0
