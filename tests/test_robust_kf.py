"""RobustKalmanFilter: bit-identical to filterpy without ψ, robust to outliers with one."""

import functools
import importlib.util
import json
import os
import pathlib
import pickle
import warnings

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise, Saver
from filterpy.kalman import KalmanFilter
from statsmodels.robust.norms import RobustNorm, TukeyBiweight

from robustid import DivergenceWarning, RobustKalmanFilter
from robustid.filters.robust_kf import WOLF_C
from robustid.robust.psi import IMQ, HampelTanh, Huber

DT = 0.5


def _setup(kf, dim=1):
    """Constant-velocity model in ``dim`` dimensions, position measured (state [p, v]*dim)."""
    F1 = np.array([[1.0, DT], [0.0, 1.0]])
    kf.F = np.kron(np.eye(dim), F1)
    kf.H = np.kron(np.eye(dim), [[1.0, 0.0]])
    kf.Q = np.kron(np.eye(dim), Q_discrete_white_noise(2, dt=DT, var=0.05))
    kf.R = 0.5 * np.eye(dim) + 0.1 * np.ones((dim, dim))  # correlated components
    kf.P *= 10.0
    return kf


def _track(n, dim, rng, outliers=0.0):
    """True positions (n, dim), measurements (n, dim, 1) with a fraction of gross outliers."""
    vel = rng.normal(0.0, 1.0, dim)
    pos = np.cumsum(np.tile(vel * DT, (n, 1)) + rng.normal(0, 0.05, (n, dim)), axis=0)
    zs = pos + rng.normal(0.0, 0.7, (n, dim))
    bad = rng.random(n) < outliers
    zs[bad] += rng.choice([-1.0, 1.0], (bad.sum(), dim)) * rng.uniform(50, 100, (bad.sum(), dim))
    return pos, zs[:, :, None], bad  # measurements as columns, as filterpy's batch_filter wants


@pytest.mark.parametrize("dim", [1, 3])
def test_no_psi_is_bit_identical_to_filterpy(dim):
    rng = np.random.default_rng(dim)
    _, zs, _ = _track(200, dim, rng)
    ours = _setup(RobustKalmanFilter(2 * dim, dim, psi=None), dim)
    ref = _setup(KalmanFilter(2 * dim, dim), dim)
    for z in zs:
        for kf in (ours, ref):
            kf.predict()
            kf.update(z)
        assert np.array_equal(ours.x, ref.x) and np.array_equal(ours.P, ref.P)
        assert np.array_equal(ours.K, ref.K) and np.array_equal(ours.y, ref.y)
        assert ours.log_likelihood == ref.log_likelihood
        assert ours.mahalanobis == ref.mahalanobis and ours.likelihood == ref.likelihood
    assert np.array_equal(ours.get_update(zs[0])[1], ref.get_update(zs[0])[1])
    assert np.array_equal(ours.residual_of(zs[1]), ref.residual_of(zs[1]))
    assert np.array_equal(ours.weights, np.ones(dim)) and ours.n_missing == 0


@pytest.mark.parametrize("dim", [1, 3])
def test_no_psi_batch_filter_and_smoother_bit_identical(dim):
    rng = np.random.default_rng(10 + dim)
    _, zs, _ = _track(150, dim, rng)
    ours = _setup(RobustKalmanFilter(2 * dim, dim, psi=None), dim)
    ref = _setup(KalmanFilter(2 * dim, dim), dim)
    saver = Saver(ours)
    out_ours = ours.batch_filter(zs, saver=saver)
    out_ref = ref.batch_filter(zs)
    for a, b in zip(out_ours, out_ref, strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(
        ours.rts_smoother(out_ours[0], out_ours[1]),
        ref.rts_smoother(out_ref[0], out_ref[1]),
        strict=True,
    ):
        assert np.array_equal(a, b)
    saver.to_array()
    assert saver.x.shape == (150, 2 * dim, 1)
    ours.test_matrix_dimensions()
    assert np.array_equal(ours.get_prediction()[0], ref.get_prediction()[0])


def _rmse(kf, zs, pos):
    est = kf.batch_filter(zs)[0][:, ::2, 0]
    return float(np.sqrt(np.mean((est - pos) ** 2)))


@pytest.mark.parametrize("dim", [1, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_huber_halves_the_rmse_through_gross_outliers(dim, seed):
    rng = np.random.default_rng(100 * dim + seed)
    pos, zs, bad = _track(400, dim, rng, outliers=0.10)
    assert 0.05 < bad.mean() < 0.15
    robust = _rmse(_setup(RobustKalmanFilter(2 * dim, dim, psi="huber"), dim), zs, pos)
    plain = _rmse(_setup(KalmanFilter(2 * dim, dim), dim), zs, pos)
    assert robust < 0.5 * plain


def test_huber_with_huge_corner_equals_the_kalman_update():
    """With every weight 1, the Masreliez–Martin update reduces to the Kalman update."""
    rng = np.random.default_rng(5)
    _, zs, _ = _track(100, 3, rng)
    ours = _setup(RobustKalmanFilter(6, 3, psi=Huber(b=1e12)), 3)
    ref = _setup(KalmanFilter(6, 3), 3)
    for z in zs:
        for kf in (ours, ref):
            kf.predict()
            kf.update(z)
        assert np.array_equal(ours.weights, np.ones(3))
    np.testing.assert_allclose(ours.x, ref.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ours.P, ref.P, rtol=1e-9, atol=1e-12)


def test_robust_covariance_stays_symmetric_psd_and_outliers_get_low_weights():
    rng = np.random.default_rng(7)
    _, zs, bad = _track(300, 3, rng, outliers=0.2)
    kf = _setup(RobustKalmanFilter(6, 3, psi="hampel_tanh"), 3)
    low = []
    for z in zs:
        kf.predict()
        kf.update(z)
        assert np.array_equal(kf.P, kf.P.T)
        assert np.linalg.eigvalsh(kf.P).min() > -1e-12
        low.append(kf.weights.min() < 0.5)
    low = np.array(low)
    assert low[bad][5:].mean() > 0.9 and low[~bad].mean() < 0.1


def test_get_update_is_the_robust_update_without_side_effects():
    rng = np.random.default_rng(8)
    _, zs, _ = _track(20, 1, rng)
    kf = _setup(RobustKalmanFilter(2, 1, psi="huber"))
    kf.batch_filter(zs)
    kf.predict()
    x0, P0 = kf.x.copy(), kf.P.copy()
    x, P = kf.get_update(zs[-1] + 100.0)
    assert np.array_equal(kf.x, x0) and np.array_equal(kf.P, P0)
    kf.update(zs[-1] + 100.0)
    assert np.array_equal(kf.x, x) and np.array_equal(kf.P, P)


@pytest.mark.parametrize("psi", [None, "huber"])
def test_missing_measurements_skip_the_update_like_filterpy_none(psi):
    ours = _setup(RobustKalmanFilter(6, 3, psi=psi), 3)
    ref = _setup(KalmanFilter(6, 3), 3)
    for z in ([1.0, np.nan, 2.0], None, [np.inf, 0.0, 0.0]):
        ours.predict()
        ref.predict()
        ours.update(z)
        ref.update(None)
        assert np.array_equal(ours.x, ref.x) and np.array_equal(ours.P, ref.P)
        assert np.array_equal(ours.x_post, ours.x_prior)
        assert np.array_equal(ours.weights, np.zeros(3))
    assert ours.n_missing == 3
    assert np.array_equal(ours.get_update([np.nan, 0.0, 0.0])[0], ours.x)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="psi"):
        RobustKalmanFilter(2, 1, psi="nope")
    with pytest.raises(ValueError, match="dim_x"):
        RobustKalmanFilter(0, 1)
    kf = RobustKalmanFilter(2, 1, psi="huber")
    with pytest.raises(TypeError, match="z must be"):
        kf.update("abc")


def test_rejected_measurement_leaves_the_prior_and_scalar_update_matches_spec_4():
    rng = np.random.default_rng(9)
    _, zs, _ = _track(30, 1, rng)
    kf = _setup(RobustKalmanFilter(2, 1, psi="reject"))
    kf.batch_filter(zs)
    kf.predict()
    kf.update(zs[-1] + 1e3)  # far beyond the rejection point: w = 0
    assert np.array_equal(kf.weights, [0.0])
    np.testing.assert_array_equal(kf.x, kf.x_prior)
    np.testing.assert_allclose(kf.P, kf.P_prior, rtol=1e-15, atol=0.0)
    # scalar z, Huber: spec §4's P⁺ = P − w P Hᵀ H P / S and x⁺ = x + P Hᵀ √S ψ(r) / S
    kf = _setup(RobustKalmanFilter(2, 1, psi="huber"))
    kf.batch_filter(zs)
    kf.predict()
    x, P, H = kf.x.copy(), kf.P.copy(), kf.H
    S = (H @ P @ H.T + kf.R).item()
    r = (zs[-1, 0, 0] + 20.0 - H @ x).item() / np.sqrt(S)
    w = 1.4 / abs(r)
    kf.update(zs[-1] + 20.0)
    assert w < 1.0 and kf.weights[0] == pytest.approx(w, rel=1e-12)
    PHt = P @ H.T
    np.testing.assert_allclose(kf.P, P - w * PHt @ PHt.T / S, rtol=1e-12)
    np.testing.assert_allclose(kf.x, x + PHt * np.sqrt(S) * 1.4 * np.sign(r) / S, rtol=1e-12)


# --- filterpy's own tests, with KalmanFilter replaced by RobustKalmanFilter(psi=None) ---
# (psi=None passed explicitly: the default is a robust ψ, filterpy's tests check
# filterpy's arithmetic)


def _filterpy_test_kf():
    """filterpy's ``kalman/tests/test_kf.py``: installed with filterpy, or the file or
    source checkout named by ``FILTERPY_TESTS``; None when neither exists (a wheel of
    filterpy 1.4.5 / 2.0 ships without its tests)."""
    candidates = []
    if os.environ.get("FILTERPY_TESTS"):
        given = pathlib.Path(os.environ["FILTERPY_TESTS"])
        candidates += [given, given / "filterpy" / "kalman" / "tests" / "test_kf.py"]
    spec = importlib.util.find_spec("filterpy")
    if spec is not None and spec.origin:
        candidates.append(pathlib.Path(spec.origin).parent / "kalman" / "tests" / "test_kf.py")
    return next((c for c in candidates if c.is_file()), None)


FILTERPY_TEST_KF = _filterpy_test_kf()


def _passes(test) -> bool:
    np.random.seed(0)  # noqa: NPY002 (filterpy's tests draw from the global generator)
    try:
        test()
    except Exception:  # noqa: BLE001 - any failure of filterpy's own test with filterpy
        return False
    return True


@pytest.mark.skipif(FILTERPY_TEST_KF is None, reason="filterpy's test_kf.py is not available")
def test_filterpy_own_test_kf_passes_with_robust_kalman_filter(monkeypatch):
    """Every test of filterpy's test_kf.py that passes with filterpy's KalmanFilter passes
    with ``RobustKalmanFilter(..., psi=None)`` substituted (with scipy >= 1.15,
    ``test_noisy_1d`` fails with filterpy itself: it hands a 2-D innovation to
    ``scipy.spatial.distance.mahalanobis``)."""
    spec = importlib.util.spec_from_file_location("filterpy_test_kf", FILTERPY_TEST_KF)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.KalmanFilter is KalmanFilter
    names = sorted(name for name in dir(module) if name.startswith("test_"))
    assert len(names) >= 10
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        upstream = [name for name in names if _passes(getattr(module, name))]
    assert len(upstream) >= len(names) - 2
    monkeypatch.setattr(module, "KalmanFilter", functools.partial(RobustKalmanFilter, psi=None))
    for name in upstream:
        np.random.seed(0)  # noqa: NPY002
        getattr(module, name)()
    made = module.const_vel_filter(1.0)
    assert isinstance(made, RobustKalmanFilter) and made.norm is None


# --- the rejection guard: bad start and manoeuvre on the tracker of benchmarks/tracking.py ---

TDT, TQ, TR = 0.1, 0.1, 10.0
TF = np.kron(np.eye(2), [[1.0, TDT], [0.0, 1.0]])
TH = np.kron(np.eye(2), [[1.0, 0.0]])
TQM = np.kron(np.eye(2), Q_discrete_white_noise(2, dt=TDT, var=TQ))
X_START = np.array([0.0, 3.0, 0.0, -2.0])
MANOEUVRE_AT, DV = 200, np.array([0.0, 8.0, 0.0, -6.0])  # a 10 m/s step in velocity


def _tracking(seed, steps, manoeuvre):
    """True states (steps, 4) and measurements (steps, 2, 1), 5 % outliers of 50-100 σ."""
    rng = np.random.default_rng(seed)
    G = np.kron(np.eye(2), [[0.5 * TDT**2], [TDT]])
    x, truth = X_START.copy(), np.empty((steps, 4))
    for k in range(steps):
        if manoeuvre and k == MANOEUVRE_AT:
            x = x + DV
        x = TF @ x + G @ rng.normal(0.0, np.sqrt(TQ), 2)
        truth[k] = x
    zs = truth @ TH.T + rng.normal(0.0, np.sqrt(TR), (steps, 2))
    bad = rng.random(steps) < 0.05
    size = rng.uniform(50.0, 100.0, (bad.sum(), 2)) * rng.choice([-1.0, 1.0], (bad.sum(), 2))
    zs[bad] = truth[bad] @ TH.T + size * np.sqrt(TR)
    return truth, zs[:, :, None]


def _position_errors(kf, truth, zs):
    est = np.empty((len(zs), 2))
    for k, z in enumerate(zs):
        kf.predict()
        kf.update(z)
        est[k] = kf.x[0, 0], kf.x[2, 0]
    return np.hypot(*(est - truth[:, [0, 2]]).T)


def _tracker(psi, bad_start, **kwargs):
    kf = RobustKalmanFilter(4, 2, psi=psi, **kwargs)
    kf.F, kf.H, kf.Q, kf.R = TF, TH, TQM, TR * np.eye(2)
    kf.x = X_START.reshape(4, 1).copy()
    if bad_start:  # 50 m off, P = 10
        kf.x[[0, 2], 0] += [30.0, 40.0]
        kf.P = 10.0 * np.eye(4)
    else:
        kf.P = np.diag([TR, 1.0, TR, 1.0])
    return kf


@pytest.mark.parametrize("psi", ["huber", "hampel_tanh", "reject", "imq"])
@pytest.mark.parametrize("event", ["bad start", "manoeuvre"])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_guard_recovers_within_50_steps(psi, event, seed):
    """RMS position error over the 50 steps from 50 after the event below 3x the
    steady-state RMSE of the same filter (the same measurements without the event, from
    step 20 on), and below 1 m for most combinations."""
    at, steps = (0, 100) if event == "bad start" else (MANOEUVRE_AT, MANOEUVRE_AT + 100)
    truth, zs = _tracking(seed, steps, manoeuvre=event == "manoeuvre")
    quiet_truth, quiet_zs = _tracking(seed, steps, manoeuvre=False)
    window = slice(at + 50, at + 100)  # from 50 steps after the event on
    kf = _tracker(psi, event == "bad start")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DivergenceWarning)
        errors = _position_errors(kf, truth, zs)
    assert len(caught) == kf.n_resets == len(kf.divergence_events)
    if psi in ("hampel_tanh", "reject"):  # Huber and IMQ may pull themselves back in time
        assert kf.n_resets >= 1 and "lost the track" in str(caught[0].message)
    with warnings.catch_warnings():
        # no false alarm in steady state; hard rejection at b = 1.4 rejects 16 % of the
        # good components and raises one every 1000 steps or so
        warnings.simplefilter("ignore" if psi == "reject" else "error", DivergenceWarning)
        steady = _position_errors(_tracker(psi, False), quiet_truth, quiet_zs)
    rms = lambda e: float(np.sqrt(np.mean(e[window] ** 2)))  # noqa: E731
    steady_rmse = float(np.sqrt(np.mean(steady[20:] ** 2)))
    assert steady_rmse < 2.0
    assert rms(errors) < max(1.0, 3.0 * steady_rmse)


@pytest.mark.parametrize("psi", ["hampel_tanh", "reject"])
def test_without_the_guard_a_redescending_psi_loses_the_track_for_good(psi):
    truth, zs = _tracking(0, MANOEUVRE_AT + 100, manoeuvre=True)
    kf = _tracker(psi, False, max_rejections=None)
    errors = _position_errors(kf, truth, zs)
    assert errors[-50:].min() > 20.0 and kf.n_resets == 0 and kf.divergence_events == []


def test_guard_events_are_recorded_and_missing_samples_do_not_count():
    kf = _setup(RobustKalmanFilter(2, 1, psi="hampel_tanh", max_rejections=3))
    kf.x = np.array([[100.0], [0.0]])
    kf.P = np.eye(2)
    with pytest.warns(DivergenceWarning) as caught:
        for z in [0.0, np.nan, 0.0, None, 0.0, 0.0, 0.0, 0.0]:
            kf.predict()
            kf.update(z)
    # samples 0, 2, 4 rejected (1 and 3 missing, not counted): re-acquired at sample 4
    assert kf.divergence_events == [(4, "rejecting")] and kf.n_resets == 1
    assert len(caught) == 1 and "sample 4" in str(caught[0].message)
    assert kf.n_missing == 2 and kf.n_samples == 8
    assert abs(kf.x[0, 0]) < 2.0 and kf.weights.min() > 0.5
    assert isinstance(caught[0].message, RuntimeWarning)  # DivergenceWarning subclasses it


def test_max_rejections_defaults_and_validation():
    assert RobustKalmanFilter(2, 1, psi=None).max_rejections is None
    assert RobustKalmanFilter(2, 1).max_rejections == 6
    for psi in ("huber", "hampel_tanh", "reject", "imq"):
        assert RobustKalmanFilter(2, 1, psi=psi).max_rejections == 6
    assert RobustKalmanFilter(2, 1, psi="huber", max_rejections=None).max_rejections is None
    assert RobustKalmanFilter(2, 1, psi="huber", max_rejections=np.int64(3)).max_rejections == 3
    for bad in (0, -1, 2.5, 10.0, "ten", True):
        with pytest.raises(ValueError, match="max_rejections"):
            RobustKalmanFilter(2, 1, psi="hampel_tanh", max_rejections=bad)


@pytest.mark.parametrize("psi", ["huber", "hampel_tanh", "imq"])
def test_guard_state_survives_a_checkpoint(psi):
    kf = _setup(RobustKalmanFilter(2, 1, psi=psi, max_rejections=4))
    kf.x = np.array([[200.0], [0.0]])
    zs = [0.0, 0.1, 0.2, 0.1, 0.3, 0.2, 0.1, 0.0, 0.2, 0.1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        for z in zs[:3]:  # inside the run of rejections
            kf.predict()
            kf.update(z)
        g = RobustKalmanFilter.from_dict(json.loads(json.dumps(kf.to_dict())))
        h = pickle.loads(pickle.dumps(kf))
        assert g.max_rejections == 4 and g._n_rejected == kf._n_rejected == 3
        for f in (kf, g, h):
            for z in zs[3:]:
                f.predict()
                f.update(z)
    events = [] if psi == "imq" else [(3, "rejecting")]  # WoLF: the replay rejects too
    for f in (g, h):
        assert f.divergence_events == kf.divergence_events == events
        assert f.n_resets == len(events) and f.n_samples == 10
        assert np.array_equal(f.x, kf.x) and np.array_equal(f.P, kf.P)


@pytest.mark.filterwarnings("ignore::robustid.DivergenceWarning")  # hard rejection, b = 1.4
@pytest.mark.parametrize("psi", ["huber", "hampel_tanh", "reject", "imq"])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compiled_update_equals_the_numpy_update(psi, dim):
    """The compiled step (built-in ψ) against the numpy reference :meth:`_robust_step`."""
    rng = np.random.default_rng(20 + dim)
    _, zs, _ = _track(150, dim, rng, outliers=0.1)
    fast = _setup(RobustKalmanFilter(2 * dim, dim, psi=psi), dim)
    slow = _setup(RobustKalmanFilter(2 * dim, dim, psi=psi), dim)
    slow._spec = None  # the numpy path
    for z in zs:
        for kf in (fast, slow):
            kf.predict()
            kf.update(z)
        for name in ("x", "P", "y", "S", "SI", "K", "weights", "z"):
            a, b = getattr(fast, name), getattr(slow, name)
            assert a.shape == b.shape, name
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)
        assert np.array_equal(fast.P, fast.P.T)
    assert fast.divergence_events == slow.divergence_events


def test_statsmodels_norm_uses_the_numpy_path_and_the_guard():
    kf = _setup(RobustKalmanFilter(2, 1, psi=TukeyBiweight(), max_rejections=3))
    assert kf._spec is None
    kf.x = np.array([[100.0], [0.0]])
    with pytest.warns(DivergenceWarning):
        for z in [0.0, 0.0, 0.0, 0.0]:
            kf.predict()
            kf.update(z)
    assert kf.n_resets == 1 and abs(kf.x[0, 0]) < 5.0


def test_the_replay_uses_the_recorded_inputs_and_copies_a_reused_measurement_buffer():
    kf = RobustKalmanFilter(2, 1, dim_u=1, psi="reject", max_rejections=3)
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.B = np.array([[0.5], [1.0]])
    kf.Q *= 1e-4
    kf.x = np.array([[100.0], [0.0]])
    z = np.zeros((1, 1))
    with pytest.warns(DivergenceWarning, match="sample 2"):
        for k in range(6):
            kf.predict(u=0.2)  # a scalar input, as filterpy allows
            z[0, 0] = 0.1 * (k + 1) ** 2  # the truth accelerates at 0.2; the buffer is reused
            kf.update(z)
    assert kf.n_resets == 1 and abs(kf.x[0, 0] - 3.6) < 0.5 and kf.weights[0] == 1.0


def test_an_indefinite_innovation_covariance_is_a_clear_error():
    """An R that is not a covariance (or a P filled by a scalar, as filterpy allows):
    numpy's "LinAlgError: Matrix is not positive definite" surfaced from the update."""
    kf = RobustKalmanFilter(4, 2, psi="huber")
    kf.F = np.eye(4)
    kf.F[0, 2] = kf.F[1, 3] = 1.0
    kf.H = np.eye(2, 4)
    kf.x = np.array([0.0, 0.0, 1.0, 1.0])
    kf.R, kf.Q, kf.P = 0.5, 1e-3, 100.0
    with pytest.raises(ValueError, match="S = H P Hᵀ \\+ R is not positive definite"):
        for k in range(20):
            kf.predict()
            kf.update([k + 0.1, k - 0.1])


# --- robust by default: the tracker of benchmarks/tracking.py, and filterpy's Saver ---


def _tracking_benchmark():
    """benchmarks/tracking.py as a module (its scenario, WoLF-IMQ and filter factory)."""
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "tracking.py"
    spec = importlib.util.spec_from_file_location("tracking_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _benchmark_rmse(bench, epsilon=0.05):
    """``rmse(kind, c=None)`` on 6 seeds x 300 steps of the benchmark, and its best WoLF-IMQ
    (the ``c`` of the benchmark's grid that is best on these very seeds)."""
    data = [bench.simulate(seed, 300, epsilon) for seed in range(6)]

    def rmse(kind, c=None):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DivergenceWarning)
            return float(np.sqrt(bench.squared_errors(kind, data, c)[0].mean()))

    return rmse, min(rmse("wolf", c) for c in bench.GRID)


@pytest.mark.parametrize("kind", ["default", "imq"])
def test_the_default_and_imq_are_within_5_percent_of_the_best_tuned_wolf(kind):
    """``RobustKalmanFilter(4, 2)`` with no ψ argument, and with ``psi="imq"`` at its
    default ``c``, on the benchmark's scenario (5 % outliers of 50-100 σ): RMSE at most
    1.05 x that of the best WoLF-IMQ (filterpy's is about 15 x)."""
    bench = _tracking_benchmark()
    rmse, best_wolf = _benchmark_rmse(bench)
    assert isinstance(RobustKalmanFilter(4, 2).norm, HampelTanh)
    assert rmse(kind) <= 1.05 * best_wolf
    assert rmse("filterpy") > 5.0 * rmse(kind)


def test_no_huber_b_comes_within_5_percent_of_the_best_tuned_wolf():
    """A monotone ψ gives each gross error its bounded pull ``b sqrt(S)``: on the benchmark's
    scenario no ``b`` of ``HUBER_GRID`` (0.7 to 2.5, the 95 %-efficient 1.345 and the
    default 1.4 included) reaches 1.05 x the best WoLF-IMQ; Hampel's ψ is about 7 % better."""
    bench = _tracking_benchmark()
    rmse, best_wolf = _benchmark_rmse(bench)
    huber = {b: rmse(Huber(b)) for b in bench.HUBER_GRID}
    assert min(huber.values()) > 1.05 * best_wolf
    assert huber[1.4] == rmse("huber")
    assert 1.04 < huber[1.4] / rmse("default") < 1.12


def _wolf_imq_paper(x, P, zs, F, Q, H, R, c):
    """WoLF-IMQ written from the paper (Duran-Martin et al. 2024, Algorithm 1 for a linear
    Gaussian model with the IMQ weight): predict, then the weighted-likelihood update
    ``R_t / w_t²`` with ``w_t = (1 + ||z_t - H m_t|t-1||² / c²)^(-1/2)``, ``c`` in metres."""
    out = []
    for z in zs:
        x, P = F @ x, F @ P @ F.T + Q
        e = z - H @ x
        w = (1.0 + (e.T @ e).item() / c**2) ** -0.5
        S = H @ P @ H.T + R / w**2
        K = P @ H.T @ np.linalg.inv(S)
        x, P = x + K @ e, P - K @ S @ K.T
        out.append((x, P))
    return out


def test_imq_is_the_wolf_imq_update_of_the_paper():
    """``psi="imq"`` with ``R = σ² I`` reproduces the paper's WoLF-IMQ with ``c σ`` (m),
    step by step through outliers of 50-100 σ; its weights are WoLF's ``w²``."""
    rng = np.random.default_rng(5)
    sigma2 = 0.49
    _, zs, bad = _track(60, 2, rng, outliers=0.15)
    kf = _setup(RobustKalmanFilter(4, 2, psi="imq"), 2)
    kf.R = sigma2 * np.eye(2)
    assert kf.norm.c == 3.0
    ref = _wolf_imq_paper(kf.x.copy(), kf.P.copy(), zs, kf.F, kf.Q, kf.H, kf.R, 3.0 * 0.7)
    weights = []
    for z, (x_ref, P_ref) in zip(zs, ref, strict=True):
        kf.predict()
        x_prior = kf.x.copy()
        kf.update(z)
        np.testing.assert_allclose(kf.x, x_ref, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(kf.P, P_ref, rtol=1e-10, atol=1e-12)
        e = z - kf.H @ x_prior
        assert kf.weights == pytest.approx([9.0 / (9.0 + (e.T @ e).item() / sigma2)] * 2)
        weights.append(kf.weights[0])
    assert bad.sum() >= 5 and max(np.array(weights)[bad]) < 0.01 < min(np.array(weights)[~bad])
    assert kf.n_resets == 0


@pytest.mark.parametrize("R", [np.zeros((2, 2)), np.diag([1.0, -1.0])])
def test_imq_needs_a_positive_definite_R(R):
    kf = _setup(RobustKalmanFilter(4, 2, psi="imq"), 2)
    kf.R = R
    kf.predict()
    with pytest.raises(ValueError, match="R must be positive definite"):
        kf.update([[3.0], [1.0]])


def test_imq_is_invariant_to_the_measurement_unit():
    """WoLF's ``c`` is in units of the measurement noise: metres or millimetres, same track."""
    rng = np.random.default_rng(6)
    _, zs, _ = _track(80, 2, rng, outliers=0.1)
    m, mm = (_setup(RobustKalmanFilter(4, 2, psi=IMQ(2.0)), 2) for _ in range(2))
    for A in (mm.H, mm.R):
        A *= 1000.0 if A is mm.H else 1e6
    for z in zs:
        for kf, scale in ((m, 1.0), (mm, 1000.0)):
            kf.predict()
            kf.update(z * scale)
        np.testing.assert_allclose(mm.x, m.x, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(mm.weights, m.weights, rtol=1e-8)


@pytest.mark.parametrize("psi", ["default", None, "huber", "hampel_tanh", "reject", "imq", "tukey"])
def test_filterpy_saver_to_array_works_with_every_psi(psi):
    """Saver records every ``__dict__`` entry and property; through a missing sample, a
    run of rejections and a re-acquisition, ``to_array`` stacks them all."""
    if psi == "default":
        kf = RobustKalmanFilter(2, 1)
    else:
        kf = RobustKalmanFilter(2, 1, psi=TukeyBiweight() if psi == "tukey" else psi)
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q *= 1e-3
    kf.x = np.array([[100.0], [0.0]])  # far off: the robust ψ reject, then re-acquire
    saver = Saver(kf)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        for z in [0.0, 0.1, np.nan, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 1e3, 0.8, 0.9]:
            kf.predict()
            kf.update(z)
            saver.save()
    saver.to_array()
    assert saver.x.shape == (12, 2, 1) and saver.weights.shape == (12, 1)
    assert np.array_equal(saver.n_resets[-1:], [kf.n_resets])
    # WoLF's weight is of yᵀ R⁻¹ y, blind to P: the replay with a larger P rejects as well
    assert kf.n_resets == (0 if psi in (None, "imq") else 1)


def test_independent_outliers_in_a_row_are_no_lost_track():
    """20 % outliers of 50-100 σ: six in a row happen (seed 3, samples 295-300). The
    replay of such a run still rejects half of it or more, so the guard keeps the track
    (before, it re-acquired on the outliers, 350 m off, and re-acquired four more times)."""
    bench = _tracking_benchmark()
    truth, zs, _ = bench.simulate(3, 500, epsilon=0.2)
    guarded, unguarded = bench.make("default"), bench.make("default")
    unguarded.max_rejections = None
    with warnings.catch_warnings():
        warnings.simplefilter("error", DivergenceWarning)
        errors = [bench.run(kf, zs) - truth[:, [0, 2]] for kf in (guarded, unguarded)]
    assert guarded.n_resets == 0 and guarded.divergence_events == []
    np.testing.assert_array_equal(errors[0], errors[1])
    assert np.sqrt((errors[0] ** 2).sum(axis=1).mean()) < 2.0


def test_the_figures_behind_the_choice_of_the_default_psi():
    """The class docstring's argument: with gross errors at a rate ε, Huber's ψ at its
    best b has V = 1.256 (5 %) against 1 / (1 − ε) for rejection, i.e. 7 % more RMSE on
    the tracker, whose position RMSE scales as V^(3/8); Hampel's ψ: 96.9 % efficiency."""
    from scipy import integrate
    from scipy.linalg import solve_discrete_are
    from scipy.optimize import minimize_scalar
    from scipy.stats import chi, norm

    def huber_variance(b, eps):
        e_dpsi = 2.0 * norm.cdf(b) - 1.0
        e_psi2 = e_dpsi - 2.0 * b * norm.pdf(b) + 2.0 * b * b * norm.sf(b)
        return ((1.0 - eps) * e_psi2 + eps * b * b) / ((1.0 - eps) * e_dpsi) ** 2

    def position_rmse(r):  # steady state of one axis of the tracker
        F, H = TF[:2, :2], TH[:1, :2]
        P = solve_discrete_are(F.T, H.T, TQM[:2, :2], np.array([[r]]))
        return float(np.sqrt(P[0, 0] - P[0, 0] ** 2 / (P[0, 0] + r)))

    for eps, best_b, best_v, rmse_ratio in [(0.05, 1.40, 1.256, 1.07), (0.2, 0.86, 2.05, 1.20)]:
        best = minimize_scalar(huber_variance, bounds=(0.1, 3.0), args=(eps,), method="bounded")
        assert best.x == pytest.approx(best_b, abs=0.01)
        assert best.fun == pytest.approx(best_v, abs=0.005)
        ratio = position_rmse(TR * best.fun) / position_rmse(TR / (1.0 - eps))
        assert ratio == pytest.approx(rmse_ratio, abs=0.005)
        assert ratio == pytest.approx((best.fun * (1.0 - eps)) ** 0.375, rel=0.01)
    assert round(HampelTanh(4.0, 5.0).efficiency, 3) == 0.969
    assert round(2.0 * norm.sf(4.0), 5) == 6e-5

    def expect(f):  # E_Φ f
        return integrate.quad(lambda x: f(x) * norm.pdf(x), -np.inf, np.inf)[0]

    def imq_variance(c, eps):  # the monotone IMQ ψ: every gross error pulls with ψ(∞) = c
        imq = IMQ(c)
        e_psi2, e_dpsi = expect(lambda x: imq.psi(x) ** 2), expect(imq.psi_deriv)
        return ((1.0 - eps) * e_psi2 + eps * c * c) / ((1.0 - eps) * e_dpsi) ** 2

    best = minimize_scalar(imq_variance, bounds=(0.1, 3.0), args=(0.05,), method="bounded")
    assert best.x == pytest.approx(0.96, abs=0.01)
    assert best.fun == pytest.approx(1.309, abs=0.0005)
    assert imq_variance(1.4, 0.05) == pytest.approx(1.337, abs=0.0005)
    ratio = position_rmse(TR * imq_variance(1.4, 0.05)) / position_rmse(TR / 0.95)
    assert round(ratio, 2) == 1.09
    cauchy = _Cauchy(3.0)  # WoLF's effective ψ: efficiency at the Gaussian
    efficiency = expect(cauchy.psi_deriv) ** 2 / expect(lambda x: cauchy.psi(x) ** 2)
    assert round(efficiency, 3) == 0.972
    assert WOLF_C == 3.0 and round(float(cauchy.psi(3.0)), 2) == 1.5  # the peak, c / 2
    assert round(float(cauchy.psi(70.0)), 2) == 0.13

    def wolf_efficiency(c, m):
        """Of the location M-estimator with WoLF's weight u(d) = c² / (c² + d²) of
        ``d = |r|``, ``r ~ N(0, I_m)``: ``(E[u + d u'/m])² / (E[u² d²] / m)``."""
        pdf = chi(m).pdf
        u = lambda d: c * c / (c * c + d * d)  # noqa: E731
        du = lambda d: -2.0 * c * c * d / (c * c + d * d) ** 2  # noqa: E731
        slope = integrate.quad(lambda d: (u(d) + d * du(d) / m) * pdf(d), 0, np.inf)[0]
        spread = integrate.quad(lambda d: (u(d) * d) ** 2 / m * pdf(d), 0, np.inf)[0]
        return slope**2 / spread

    assert wolf_efficiency(3.0, 1) == pytest.approx(efficiency, rel=1e-9)
    assert round(wolf_efficiency(3.0, 2), 3) == 0.966
    assert round(wolf_efficiency(2.385, 1), 3) == 0.950


class _Cauchy(RobustNorm):
    """``ψ(x) = c² x / (c² + x²)``: the M-estimator weight ``c² / (c² + x²)`` is WoLF's
    likelihood weight, the IMQ weight squared (statsmodels >= 0.15: ``StudentT(c, df=1)``)."""

    def __init__(self, c):
        self.c = c

    def rho(self, z):
        return 0.5 * self.c**2 * np.log1p((np.asarray(z) / self.c) ** 2)

    def psi(self, z):
        return np.asarray(z) / (1.0 + (np.asarray(z) / self.c) ** 2)

    def weights(self, z):
        return 1.0 / (1.0 + (np.asarray(z) / self.c) ** 2)

    def psi_deriv(self, z):
        u = (np.asarray(z) / self.c) ** 2
        return (1.0 - u) / (1.0 + u) ** 2


@pytest.mark.parametrize("epsilon", [0.05, 0.2])
def test_wolf_imq_is_cauchys_psi_through_the_robust_update(epsilon):
    """Why ``psi="imq"`` is WoLF's update and not the M-estimator IMQ ψ: through the same
    Masreliez–Martin update Cauchy's ψ (the IMQ weight squared, as WoLF weights the
    likelihood) at ``c = 3`` is within 3 % of the best WoLF-IMQ of the benchmark's grid
    (6 seeds x 300 steps), the monotone IMQ ψ at ``c = 1.4`` more than 10 % behind."""
    bench = _tracking_benchmark()
    rmse, best_wolf = _benchmark_rmse(bench, epsilon)
    assert rmse(_Cauchy(3.0)) <= 1.03 * best_wolf
    assert rmse(_MEstimatorIMQ(1.4)) > 1.1 * best_wolf
    assert rmse("imq") <= 1.05 * best_wolf


class _MEstimatorIMQ(IMQ):
    """The IMQ ψ ``c x / sqrt(c² + x²)`` through the Masreliez–Martin update (a subclass:
    not the exact IMQ type, so not WoLF's update, and the Python ψ path)."""
