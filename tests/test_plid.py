"""RobustPLID / PLID: algebraic identities, convergence and the thesis' findings (spec §2–4)."""

import warnings

import control
import numpy as np
import pytest
from filterpy.common import Saver
from statsmodels.robust.norms import LeastSquares

from robustid import PLID, RobustPLID, esr
from robustid.data.simulation import simulate, thesis_plant
from robustid.metrics import parameter_error

OPTS = dict(R=0.02, Q=0.02, P0=1e3)


def _predictor_form(zs, us, n, R, Q, P0):
    """Independent one-line-per-equation predictor form of the stochastic PLID (spec §3)."""
    H = esr.measurement_matrix(n)
    s, P = np.zeros(3 * n), P0 * np.eye(3 * n)
    for z, u in zip(zs, us, strict=True):
        S = (H @ P @ H.T).item() + R
        nu = z - (H @ s).item()
        P_upd = P - np.outer(P @ H[0], H[0] @ P) / S  # updated covariance: θ blocks for Q_s
        theta_upd = (s + P @ H[0] * nu / S)[n:]
        ta = theta_upd[:n]
        C = np.concatenate([-ta * R, np.zeros(2 * n)])
        Qs = np.zeros((3 * n, 3 * n))
        Qs[:n, :n] = Q * np.eye(n) + (np.outer(ta, ta) + P_upd[n : 2 * n, n : 2 * n]) * R
        F = esr.transition_matrix(z, u, n)
        K = (F @ P @ H[0] + C) / S
        s = F @ s + K * nu
        P = F @ P @ F.T + Qs - np.outer(K, K) * S
    return s, P


def test_split_form_equals_predictor_form():
    d = simulate(thesis_plant(), 300, random_state=0)
    s_ref, P_ref = _predictor_form(d.z, d.u, 3, 0.02, 0.02, 1e3)
    f = PLID(3, **OPTS)
    f.batch_filter(d.z, us=d.u)
    np.testing.assert_allclose(f.x[:, 0], s_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f.P, P_ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("olc", [True, False])
@pytest.mark.parametrize("psi", [None, LeastSquares()])
def test_identity_psi_reproduces_non_robust_filter(psi, olc):
    d = simulate(thesis_plant(), 400, epsilon=0.02, random_state=1)
    ref = PLID(3, open_loop_correction=False, **OPTS)
    f = RobustPLID(3, psi=psi, open_loop_correction=olc, **OPTS)
    out_ref = ref.batch_filter(d.z, us=d.u)
    out = f.batch_filter(d.z, us=d.u)
    for a, b in zip(out, out_ref, strict=True):
        np.testing.assert_array_equal(a, b)


def test_open_loop_correction_changes_nothing_until_a_sample_is_downweighted():
    d = simulate(thesis_plant(), 400, epsilon=0.05, random_state=2)
    on = RobustPLID(3, psi="hampel_tanh", open_loop_correction=True, **OPTS)
    off = RobustPLID(3, psi="hampel_tanh", open_loop_correction=False, **OPTS)
    for z, u in zip(d.z, d.u, strict=True):
        on.update(z)
        off.update(z)
        on.predict(u)
        off.predict(u)
        if on.weight < 1.0:
            break
        np.testing.assert_array_equal(on.P, off.P)
        np.testing.assert_array_equal(on.x, off.x)
    assert on.weight < 1.0
    assert not np.array_equal(on.P, off.P)


def test_deterministic_plid_is_deadbeat_on_noise_free_data():
    d = simulate(thesis_plant(), 45, state_noise=0.0, noise_variance=0.0, random_state=3)
    f = RobustPLID(3, R=1e-8, stochastic=False, P0=1e3)
    means, *_ = f.batch_filter(d.z, us=d.u)
    errors = [parameter_error(np.concatenate(esr.ab_from_theta(m[3:, 0])), d.theta) for m in means]
    assert errors[0] > -1.0
    assert max(errors[5 * 3 :]) < -8.0


def test_stochastic_plid_has_smaller_bias_than_deterministic():
    bias = {True: [], False: []}
    for seed in range(4):
        d = simulate(thesis_plant(), 1500, noise_variance=0.2, random_state=seed)
        for stochastic in (True, False):
            f = RobustPLID(3, R=0.2, Q=0.02, stochastic=stochastic)
            f.batch_filter(d.z, us=d.u)
            bias[stochastic].append(f.theta - d.theta)
    b_sto = np.linalg.norm(np.mean(bias[True], axis=0))
    b_det = np.linalg.norm(np.mean(bias[False], axis=0))
    assert b_sto < 0.2 * b_det


def _final_errors(epsilon, psi, seeds=(0, 1, 2)):
    errors = []
    for seed in seeds:
        d = simulate(thesis_plant(), 2000, epsilon=epsilon, magnitude=1000.0, random_state=seed)
        f = RobustPLID(3, psi=psi, **OPTS)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            f.batch_filter(d.z, us=d.u)
        errors.append(parameter_error(f.theta, d.theta))
    return np.median(errors)


def test_thesis_reproduction_non_robust_breaks_hampel_does_not():
    assert _final_errors(0.05, None) >= 0.0
    assert _final_errors(0.05, "hampel_tanh") <= -1.3
    assert _final_errors(0.15, "hampel_tanh") <= -1.3


def test_missing_samples_are_skipped_and_counted():
    d = simulate(thesis_plant(), 200, random_state=5)
    z = d.z.copy()
    z[[10, 50, 51]] = [np.nan, np.inf, -np.inf]
    f = RobustPLID(3, psi="huber", **OPTS)
    means, covs, means_p, covs_p = f.batch_filter(z, us=d.u)
    assert f.n_missing == 3
    np.testing.assert_array_equal(means[10], means_p[9])  # posterior = prior
    np.testing.assert_array_equal(covs[50], covs_p[49])
    assert np.all(np.isfinite(means)) and np.all(np.isfinite(covs))
    f.update(None)
    assert f.n_missing == 4


def test_filterpy_saver_and_attributes():
    d = simulate(thesis_plant(), 50, random_state=6)
    f = RobustPLID(3, psi="hampel_tanh", dt=0.1, **OPTS)
    saver = Saver(f)
    f.batch_filter(d.z, us=d.u, saver=saver)
    saver.to_array()
    assert saver.x.shape == (50, 9, 1)
    assert saver.P.shape == (50, 9, 9)
    assert f.K.shape == (9, 1) and f.y.shape == (1, 1) and f.S.shape == (1, 1)
    assert f.tf.dt == 0.1
    np.testing.assert_array_equal(f.theta, np.concatenate([f.a, f.b]))
    assert 0.0 <= f.weight <= 1.0 and f.scale == pytest.approx(np.sqrt(f.S[0, 0]))
    assert f.likelihood == pytest.approx(np.exp(f.log_likelihood))


def test_fading_memory_tracks_a_parameter_jump():
    d1 = simulate(esr.tf_from_ab([-0.5], [1.0]), 800, random_state=7)
    d2 = simulate(esr.tf_from_ab([0.3], [1.0]), 800, random_state=8)
    z, u = np.concatenate([d1.z, d2.z]), np.concatenate([d1.u, d2.u])
    errs = {}
    for lam in (1.0, 0.98):
        f = PLID(1, R=0.02, Q=0.02, fading=lam)
        f.batch_filter(z, us=u)
        errs[lam] = parameter_error(f.theta, [0.3, 1.0])
    assert errs[0.98] < errs[1.0] - 0.5


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"order": 0}, ValueError, "order"),
        ({"order": 2.0}, TypeError, "order"),
        ({"R": 0.0}, ValueError, "R"),
        ({"R": np.inf}, ValueError, "R"),
        ({"Q": -1.0}, ValueError, "Q"),
        ({"Q": np.ones((3, 3))}, ValueError, "Q"),
        ({"Q": -np.eye(2)}, ValueError, "Q"),
        ({"Q_theta": np.eye(3)}, ValueError, "Q_theta"),
        ({"P0": 0.0}, ValueError, "P0"),
        ({"P0": np.zeros((6, 6))}, ValueError, "P0"),
        ({"x0": np.zeros(5)}, ValueError, "x0"),
        ({"psi": "tukey"}, ValueError, "psi"),
        ({"psi": 3}, TypeError, "psi"),
        ({"fading": 1.5}, ValueError, "fading"),
        ({"stochastic": "yes"}, TypeError, "stochastic"),
    ],
)
def test_constructor_validation(kwargs, exc, match):
    args = {"order": 2, **kwargs}
    with pytest.raises(exc, match=match):
        RobustPLID(**args)


def test_update_predict_and_batch_validation():
    f = RobustPLID(2)
    with pytest.raises(TypeError, match="z"):
        f.update("1.0")
    with pytest.raises(ValueError, match="z"):
        f.update(np.ones(2))
    with pytest.raises(ValueError, match="u"):
        f.predict(np.nan)
    with pytest.raises(ValueError, match="same length"):
        f.batch_filter(np.zeros(5), us=np.zeros(4))
    with pytest.raises(TypeError, match="psi"):
        PLID(2, psi="huber")


def test_run_equals_batch_filter_and_can_keep_nothing():
    d = simulate(thesis_plant(), 300, epsilon=0.1, random_state=9)
    d.z[[5, 77]] = np.nan
    f1, f2, f3 = (RobustPLID(3, psi="hampel_tanh", **OPTS) for _ in range(3))
    means, *_ = f1.batch_filter(d.z, us=d.u)
    hist = f2.run(d.z, d.u)
    assert f3.run(d.z, d.u, history=False) is None
    expected = np.array([np.concatenate(esr.ab_from_theta(m[3:, 0])) for m in means])
    np.testing.assert_array_equal(hist.theta, expected)
    np.testing.assert_array_equal(f2.x, f1.x)
    np.testing.assert_array_equal(f3.P, f1.P)
    assert hist.weight[5] == 0.0 and hist.weight[77] == 0.0
    assert np.all((hist.weight >= 0) & (hist.weight <= 1))
    assert np.all(hist.weight[d.outliers] < 0.1)


# --- the general model of spec §8: several inputs, delays, an offset

A2, B2, C2, DELAY = np.poly([0.8, 0.5])[1:], np.array([[1.0, 0.5], [-0.4, 0.9]]), 0.6, (1, 3)
MISO = dict(dim_u=2, delay=DELAY)


def _forced(u, c=0.0):
    """Noise-free output from python-control, independently of the ESR: the sum of the
    forced responses of the channels of ``Structure.tf`` (delay poles included) and, for
    an offset, of ``1 / A(z)`` driven by the constant ``c`` (it enters the first state)."""
    G = esr.Structure(2, **MISO).tf(A2, B2)
    y = sum(control.forced_response(G[0, j], U=u[:, j]).y[0] for j in range(2))
    if c:
        offset = control.tf([1.0], np.r_[1.0, A2], 1.0)
        y = y + control.forced_response(offset, U=np.full(len(u), c)).y[0]
    return y


def _inputs(n_samples, seed):
    u = np.random.default_rng(seed).standard_normal((n_samples, 2))
    u[:3] = 0.0  # at rest before the record: holding the first input agrees with zeros
    return u


def _log_error(estimate, truth):
    return np.log10(np.linalg.norm(estimate - truth) / np.linalg.norm(truth))


def test_deterministic_plid_identifies_a_miso_plant_with_delays_and_offset():
    u = _inputs(300, 0)
    z = _forced(u, C2)
    f = PLID(2, **MISO, offset=True, R=1e-8, stochastic=False, P0=1e3)
    f.run(z, u, history=False)
    truth = np.r_[A2, B2.ravel(), C2]
    assert f.theta.shape == (7,) and _log_error(f.theta, truth) < -6
    assert f.a.shape == (2,) and f.b.shape == (2, 2) and f.delay == DELAY
    np.testing.assert_allclose(f.b, B2, atol=1e-6)
    assert abs(f.c - C2) < 1e-6 and abs(f.y0 - C2 / (1.0 + A2.sum())) < 1e-5
    # the 1×2 transfer function: shared A, delay poles at the origin, dcgain B_j(1) / A(1)
    G = f.tf
    assert (G.ninputs, G.noutputs, G.dt) == (2, 1, 1.0)
    np.testing.assert_allclose(G.den[0][1], np.r_[1.0, A2, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(
        np.ravel(G.dcgain()), B2.sum(axis=1) / (1.0 + A2.sum()), rtol=1e-5
    )
    cov = f.theta_cov
    assert cov.shape == (7, 7) and np.allclose(cov, cov.T) and np.all(np.diag(cov) >= 0)


def test_offset_gives_the_same_a_and_b_as_the_deviation_form():
    u = _inputs(300, 1)
    y = _forced(u)
    opts = dict(**MISO, R=1e-8, stochastic=False, P0=1e3)
    level, deviation = PLID(2, offset=True, **opts), PLID(2, **opts)
    level.run(y + 10.0, u, history=False)
    deviation.run(y, u, history=False)
    np.testing.assert_allclose(level.a, deviation.a, atol=1e-6)
    np.testing.assert_allclose(level.b, deviation.b, atol=1e-6)
    assert abs(level.y0 - 10.0) < 1e-4 and deviation.c == 0.0 and deviation.y0 == 0.0


def test_input_delay_of_a_siso_plant_shows_in_tf_and_is_identified():
    plant = esr.tf_from_ab([-0.7], [1.5], delay=3)  # y[k+1] = 0.7 y[k] + 1.5 u[k-2]
    u = np.r_[0.0, 0.0, np.random.default_rng(2).standard_normal(198)]
    z = control.forced_response(plant, U=u).y[0]
    f = PLID(1, delay=3, R=1e-8, stochastic=False)
    f.run(z, u, history=False)
    np.testing.assert_allclose(f.theta, [-0.7, 1.5], atol=1e-6)
    assert f.b.shape == (1,) and f.tf.den[0][0].size == 4 and f.delay == (3,)
    wrong = PLID(1, R=1e-8, stochastic=False)  # the thesis' structure misses the delay
    wrong.run(z, u, history=False)
    assert not np.allclose(wrong.theta, [-0.7, 1.5], atol=1e-2)


def test_theta_cov_is_P_theta_in_public_order():
    f = RobustPLID(2, P0=np.diag(np.arange(1.0, 7.0)))  # [x1, x2, θa1, θa2, θb1, θb2]
    np.testing.assert_array_equal(np.diag(f.theta_cov), [4.0, 3.0, 6.0, 5.0])
    g = RobustPLID(1, dim_u=2, offset=True, P0=np.diag(np.arange(1.0, 6.0)))
    np.testing.assert_array_equal(np.diag(g.theta_cov), [2.0, 3.0, 4.0, 5.0])


def test_general_model_validation_and_repr():
    with pytest.raises(TypeError):
        RobustPLID(2, "huber")  # keyword-only after order
    for bad in (-1, 1.5, [1, 2]):
        with pytest.raises(ValueError, match="delay"):
            RobustPLID(2, delay=bad)
    with pytest.raises(ValueError, match="Q_theta"):
        RobustPLID(2, offset=True, Q_theta=np.eye(4))  # n_theta = 5
    f = RobustPLID(2, dim_u=2)
    with pytest.raises(ValueError, match=r"\(2,\)"):
        f.predict(1.0)
    with pytest.raises(ValueError, match=r"\(2,\)"):
        f.predict([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="finite"):
        f.predict([1.0, np.nan])
    f.predict(None)  # zeros, as filterpy
    with pytest.raises(ValueError, match=r"zs has shape \(5,\), us \(5, 3\)"):
        f.batch_filter(np.zeros(5), us=np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"same length.*\(5,\), us \(4, 2\)"):
        f.run(np.zeros(5), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"\(5, 2\)"):
        f.run(np.zeros(5), np.zeros(5))
    assert repr(RobustPLID(2, dim_u=2, delay=[1, 3], offset=True)).startswith(
        "RobustPLID(order=2, dim_u=2, delay=[1, 3], offset=True, psi=None"
    )
    assert repr(PLID(1, delay=2)).startswith("PLID(order=1, delay=2, psi=None")
