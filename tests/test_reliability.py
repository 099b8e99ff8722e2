"""Reliability: absurd data, PSD covariances, the divergence guard, exact invariances."""

import warnings

import numpy as np
import pytest
from _helpers import python_loop
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from statsmodels.robust import norms as sm_norms

from robustid import PLID, RLS, KalmanParameterEstimator, RobustKalmanFilter, RobustPLID, esr
from robustid.data.simulation import simulate, thesis_plant
from robustid.robust._kernels import psi_weight_kernel
from robustid.robust.psi import as_kernel_spec, psi_weight

FAST = settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return fn(*args, **kwargs)


def _garbage(n, seed):
    """Ordinary data interleaved with absurd finite values and long garbage runs."""
    d = simulate(thesis_plant(), n, random_state=seed)
    z = d.z.copy()
    z[10:14] = [1e300, -1e300, 1e-300, -1e300]
    z[40:140] = np.where(np.arange(100) % 2, 1e300, -1e300)  # alternating, a long run
    z[200:210] = np.inf
    z[250:260] = np.random.default_rng(seed).standard_normal(10) * 1e150
    return z, d.u


def _psd(P, tol=1e-9):
    scale = max(1.0, np.abs(P).max())
    return np.linalg.eigvalsh(0.5 * (P + P.T)).min() >= -tol * scale


ARX = [
    lambda: RLS(3),
    lambda: RLS(3, psi="hampel_tanh", scale=0.2),
    lambda: KalmanParameterEstimator(3),
]


@pytest.mark.parametrize("make", ARX, ids=["rls", "robust_rls", "kpe"])
def test_arx_baselines_survive_absurd_values(make):
    z, u = _garbage(300, 0)
    f = make()
    f.batch_filter(z, us=u)
    assert np.isfinite(f.x).all() and np.isfinite(f.P).all()
    assert np.abs(f.theta).max() < 1e100 and _psd(f.P)
    if getattr(f, "norm", None) is None:  # least squares: the rows that would overflow are skipped
        assert f.n_skipped > 0
    else:  # robust: nothing is skipped, the absurd values get no weight and leave θ sane
        assert f.n_skipped == 0 and np.abs(f.theta).max() < 10.0


@pytest.mark.parametrize("psi", [None, "huber", "hampel_tanh", "reject", sm_norms.TukeyBiweight()])
def test_plid_survives_absurd_values_in_both_paths(psi):
    z, u = _garbage(300, 1)
    f, g = (RobustPLID(3, psi=psi, R=0.02, Q=0.02) for _ in range(2))
    _quiet(f.run, z, u)
    _quiet(python_loop, g, z, u)
    for h in (f, g):
        assert np.isfinite(h.x).all() and np.isfinite(h.P).all() and _psd(h.P)
        assert not np.isnan(h.log_likelihood) and np.isfinite(h.S).all() and h.S[0, 0] > 0
        assert h.n_missing >= 10  # the infs, and the innovations that overflow
    assert f.divergence_events == g.divergence_events


def test_robust_kalman_filter_survives_absurd_values():
    for psi in (None, "huber", "imq", sm_norms.TukeyBiweight()):
        kf = RobustKalmanFilter(dim_x=2, dim_z=1, psi=psi)
        kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
        kf.H = np.array([[1.0, 0.0]])
        kf.x = np.array([[1e300], [0.0]])
        for z in [-1e300, 1e300, np.nan, 1e-300, 1.0, -np.inf]:
            kf.predict()
            kf.update(z)
            assert np.isfinite(kf.x).all() and np.isfinite(kf.P).all()
        assert kf.n_missing >= 2


def test_deterministic_plid_with_tiny_R_keeps_P_psd_on_noise_free_data():
    """The known case: P collapses by 14 orders of magnitude and used to turn indefinite."""
    d = simulate(thesis_plant(), 600, state_noise=0.0, noise_variance=0.0, random_state=3)
    f, g = (RobustPLID(3, R=1e-12, stochastic=False) for _ in range(2))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no re-initialisation at all
        f.run(d.z, d.u, history=False)
        for z, u in zip(d.z, d.u, strict=True):
            g.update(z)
            g.predict(u)
            assert np.diag(g.P).min() >= 0.0
    for h in (f, g):
        assert h.n_resets == 0 and _psd(h.P, 1e-12)
        np.testing.assert_allclose(h.theta, d.theta, atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_compiled_path_floors_the_posterior_and_the_prior(seed):
    """Records whose posterior (seeds 0, 1) or prior (seed 3) needs the PSD floor."""
    d = simulate(thesis_plant(), 600, state_noise=0.0, noise_variance=0.0, random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no re-initialisation at all
        _, covs, _, covs_p = RobustPLID(3, R=1e-12, stochastic=False).batch_filter(d.z, us=d.u)
    assert np.diagonal(covs, axis1=1, axis2=2).min() >= 0.0
    assert np.diagonal(covs_p, axis1=1, axis2=2).min() >= 0.0


@FAST
@given(
    order=st.integers(1, 3),
    psi=st.sampled_from([None, "huber", "hampel_tanh", "reject"]),
    stochastic=st.booleans(),
    seed=st.integers(0, 10**6),
)
def test_P_stays_psd_on_random_data(order, psi, stochastic, seed):
    rng = np.random.default_rng(seed)
    z = rng.standard_normal(150) * rng.choice([1.0, 100.0], 150, p=[0.8, 0.2])
    u = rng.standard_normal(150)
    f = RobustPLID(order, psi=psi, R=0.1, Q=0.01, stochastic=stochastic)
    rls = RLS(order, psi=psi, forgetting=0.98)
    for k in range(150):
        _quiet(f.update, z[k])
        _quiet(f.predict, u[k])
        rls.update(z[k])
        rls.predict(u[k])
        assert _psd(f.P) and _psd(rls.P)


@FAST
@given(order=st.integers(1, 3), seed=st.integers(0, 10**6), olc=st.booleans())
def test_identity_psi_equals_the_non_robust_filter(order, seed, olc):
    rng = np.random.default_rng(seed)
    z, u = rng.standard_normal(80), rng.standard_normal(80)
    ref = PLID(order, R=0.5, open_loop_correction=False)
    f = RobustPLID(order, psi=sm_norms.LeastSquares(), R=0.5, open_loop_correction=olc)
    out, out_ref = _quiet(f.batch_filter, z, us=u), _quiet(ref.batch_filter, z, us=u)
    for a, b in zip(out, out_ref, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("kernel", [True, False])
@pytest.mark.parametrize("stochastic", [True, False])
@pytest.mark.parametrize("c", [2.0**-7, 8.0])
def test_scaling_u_by_c_scales_b_by_one_over_c_exactly(c, stochastic, kernel):
    """u → c u with θb → θb / c is an exact symmetry once the b-blocks of x0, P0 and
    Q_θ scale by 1/c, 1/c², 1/c² and R_u by c²; c a power of two keeps it exact in floats."""
    n = 2
    d = simulate(esr.tf_from_ab([-1.2, 0.5], [1.0, 0.4]), 200, epsilon=0.1, random_state=4)
    T = np.diag(np.r_[np.ones(2 * n), np.full(n, 1.0 / c)])
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3 * n, 3 * n))
    P0 = A @ A.T + np.eye(3 * n)
    Qt = np.diag(np.r_[np.full(n, 1e-4), np.full(n, 2e-4)])
    opts = dict(psi="hampel_tanh", R=0.05, Q=0.01, stochastic=stochastic, fading=0.99)
    x0 = rng.standard_normal(3 * n)
    f = RobustPLID(n, x0=x0, P0=P0, Q_theta=Qt, R_u=0.01, **opts)
    g = RobustPLID(n, x0=T @ x0, P0=T @ P0 @ T, Q_theta=T[n:, n:] @ Qt @ T[n:, n:],
                   R_u=0.01 * c**2, **opts)  # fmt: skip
    for h, us in ((f, d.u), (g, c * d.u)):
        _quiet(h.run, d.z, us) if kernel else _quiet(python_loop, h, d.z, us)
    np.testing.assert_array_equal(g.x[:, 0], T @ f.x[:, 0])
    np.testing.assert_array_equal(g.P, T @ f.P @ T)
    np.testing.assert_array_equal(g.b, f.b / c)
    np.testing.assert_array_equal(g.a, f.a)


def _stuck_data(seed):
    """Ordinary data, then a level shift of 1000 that a hard-rejecting filter never accepts."""
    rng = np.random.default_rng(seed)
    d = simulate(esr.tf_from_ab([-0.5], [1.0]), 200, random_state=seed)
    z = d.z.copy()
    z[100:] += 1000.0
    z[120] = np.nan  # a missing sample neither extends nor breaks the run
    return z, d.u, rng


@pytest.mark.parametrize("max_rejections", [None, 10, 30])
def test_persistent_rejection_reinitialises_in_both_paths(max_rejections):
    z, u, _ = _stuck_data(0)
    f, g = (RobustPLID(1, psi="reject", R=0.1, Q=0.01, max_rejections=max_rejections)
            for _ in range(2))  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        f.run(z, u)
        python_loop(g, z, u)
    assert f.divergence_events == g.divergence_events
    np.testing.assert_allclose(f.x, g.x, rtol=1e-9, atol=1e-9)
    if max_rejections is None:
        assert f.n_resets == 0 and not caught
        return
    k, reason = f.divergence_events[0]
    # the run starts at 100; the missing sample 120 neither extends nor breaks it
    assert reason == "rejecting" and k == 100 + max_rejections - 1 + (max_rejections > 20)
    assert f.n_resets == len(f.divergence_events) and len(caught) == 1 + f.n_resets
    assert abs(f.x[0, 0] - 1000.0) < 50.0  # the filter follows the new level again


def test_reinitialisation_keeps_sane_parameters_and_replaces_absurd_ones():
    d = simulate(esr.tf_from_ab([-0.5], [1.0]), 300, random_state=2)
    f = PLID(1, R=0.05, Q=0.01)
    _quiet(f.run, d.z[:200], d.u[:200])
    theta = f.theta.copy()
    with pytest.warns(RuntimeWarning, match="exploding|non-finite"):
        f.update(1e300)  # least squares takes it: θ and the state blow up
        f.predict(1.0)
    assert f.divergence_events[-1][0] == 200
    np.testing.assert_array_equal(f.x[:, 0], f._x0[:, 0])  # absurd θ: back to x0
    np.testing.assert_array_equal(f.P, f._P0)
    g = RobustPLID(1, psi="hampel_tanh", R=0.05, Q=0.01, max_rejections=3)
    _quiet(g.run, d.z[:200], d.u[:200])
    theta = g.theta.copy()
    _quiet(g.run, np.full(3, 1e6), d.u[:3])  # three rejections: sane θ kept
    assert g.divergence_events == [(202, "rejecting")]
    np.testing.assert_array_equal(g.theta, theta)


@given(
    norm=st.sampled_from(
        [sm_norms.HuberT(), sm_norms.Hampel(), sm_norms.TukeyBiweight(), sm_norms.TrimmedMean()]
    ),
    x=st.floats(-1e300, 1e300, allow_nan=False),
)
def test_statsmodels_psi_weights_in_unit_interval_and_kernel_agrees(norm, x):
    psi, w = psi_weight(norm, x)
    assert 0.0 <= w <= 1.0 and np.isfinite(psi)
    spec = as_kernel_spec(norm)
    if spec is not None:
        assert psi_weight_kernel(spec[0], spec[1], x) == pytest.approx((psi, w), abs=1e-12)


@pytest.mark.parametrize("olc", [True, False])
def test_identity_psi_equals_the_non_robust_filter_for_miso_delays_and_offset(olc):
    rng = np.random.default_rng(5)
    z, u = rng.standard_normal(80), rng.standard_normal((80, 2))
    opts = dict(dim_u=2, delay=(1, 3), offset=True, R=0.5, R_u=0.01)
    ref = PLID(2, open_loop_correction=False, **opts)
    f = RobustPLID(2, psi=sm_norms.LeastSquares(), open_loop_correction=olc, **opts)
    out, out_ref = _quiet(f.batch_filter, z, us=u), _quiet(ref.batch_filter, z, us=u)
    for a, b in zip(out, out_ref, strict=True):
        np.testing.assert_array_equal(a, b)
    g, h = (RobustPLID(2, psi=psi, open_loop_correction=olc, **opts)
            for psi in (sm_norms.LeastSquares(), None))  # fmt: skip
    for k in range(80):  # the Python path too
        for filt in (g, h):
            _quiet(filt.update, z[k])
            _quiet(filt.predict, u[k])
    np.testing.assert_array_equal(g.x, h.x)
    np.testing.assert_array_equal(g.P, h.P)


def test_blas_thread_limit_is_restored_and_never_leaks():
    """identify / refine / select_structure run with one BLAS thread (robustid._blas):
    nested calls keep it until the outermost returns, calls from other threads leave
    the setting alone, and afterwards the caller's setting is back."""
    import threading
    import time

    from threadpoolctl import threadpool_info

    from robustid._blas import one_blas_thread

    def threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    before = threads()
    seen = {}

    @one_blas_thread
    def inner():
        seen["inner"] = threads()

    @one_blas_thread
    def outer(pause=0.0):
        inner()
        time.sleep(pause)
        seen.setdefault("outer", threads())

    outer()
    assert set(seen["inner"]) == {1} and set(seen["outer"]) == {1}
    assert threads() == before
    workers = [threading.Thread(target=outer, args=(p,)) for p in (0.1, 0.3)]
    for w in workers:
        w.start()
        time.sleep(0.02)
    for w in workers:
        w.join()
    assert threads() == before
