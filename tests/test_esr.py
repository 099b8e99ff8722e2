"""ESR algebra against python-control (spec §1–2, §5)."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustid import esr
from robustid.data.simulation import simulate, thesis_plant

coef = st.floats(-2.0, 2.0, allow_nan=False)


def test_thesis_plant_dc_gain_is_ten():
    assert float(thesis_plant().dcgain()) == pytest.approx(10.0, rel=1e-12)


def test_canonical_realisation_matches_ss2tf_of_thesis_plant():
    a, b = [-1.8, 1.3, -0.4], [1.0, 0.0, 0.0]
    G = control.ss2tf(esr.canonical_ss(a, b))
    num = np.trim_zeros(np.round(G.num[0][0], 12), "f")
    np.testing.assert_allclose(num, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(G.den[0][0], [1.0, -1.8, 1.3, -0.4], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 5).flatmap(
        lambda n: st.tuples(
            st.lists(coef, min_size=n, max_size=n), st.lists(coef, min_size=n, max_size=n)
        )
    )
)
def test_round_trip_tf_theta_and_ss2tf(ab):
    a, b = (np.array(v) for v in ab)
    b[0] = 1.0 + abs(b[0])  # a zero numerator is stored by python-control as 0 / 1
    tf = esr.tf_from_ab(a, b, dt=0.5)
    assert tf.dt == 0.5
    a2, b2 = esr.ab_from_tf(tf, order=a.size)
    np.testing.assert_allclose(a2, a, atol=1e-12)
    np.testing.assert_allclose(b2, b, atol=1e-12)
    a3, b3 = esr.ab_from_theta(esr.theta_from_ab(a, b))
    np.testing.assert_array_equal(a3, a)
    np.testing.assert_array_equal(b3, b)
    # the observable canonical realisation has the same frequency response
    ss = esr.canonical_ss(a, b, dt=0.5)
    for zval in (0.3 + 0.4j, -1.7 + 0.2j, 2.5j):
        assert complex(ss(zval)) == pytest.approx(complex(tf(zval)), rel=1e-8, abs=1e-8)


def test_ab_from_tf_pads_and_normalises():
    a, b = esr.ab_from_tf(control.tf([4.0], [2.0, -1.0, 0.5], 1.0))
    np.testing.assert_allclose(a, [-0.5, 0.25])
    np.testing.assert_allclose(b, [0.0, 2.0])


def test_ab_from_tf_rejects_improper_and_non_tf():
    with pytest.raises(ValueError, match="strictly proper"):
        esr.ab_from_tf(control.tf([1.0, 0.0], [1.0, 0.5], 1.0))
    with pytest.raises(TypeError, match="tf"):
        esr.ab_from_tf([1.0, 2.0])


def test_transition_matrix_structure():
    F = esr.transition_matrix(2.0, -3.0, 2)
    s = np.arange(1.0, 7.0)  # x = [1, 2], θa = [3, 4], θb = [5, 6]
    # x1' = 0 + 2*3 - 3*5, x2' = x1 + 2*4 - 3*6; parameters unchanged
    np.testing.assert_allclose(F @ s, [6 - 15, 1 + 8 - 18, 3, 4, 5, 6])
    np.testing.assert_array_equal(esr.measurement_matrix(2) @ s, [2.0])


def test_reconstructed_state_equals_simulated_state_noise_free():
    data = simulate(thesis_plant(), 50, state_noise=0.0, noise_variance=0.0, random_state=4)
    theta = esr.theta_from_ab(data.a, data.b)
    for k in (3, 10, 48):
        x = esr.reconstruct_state(theta, data.u[k - 2 : k + 1], data.y[k - 2 : k + 1])
        np.testing.assert_allclose(x, data.x[k + 1], atol=1e-10)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "3", True])
def test_order_validation(bad):
    with pytest.raises((TypeError, ValueError), match="order"):
        esr.measurement_matrix(bad)


# --- the general model of spec §8: several inputs, delays, offset ------------------------


def _simulate_general(a, b, delay, c, u):
    """Difference equation y[k] = -Σ a_i y[k-i] + Σ_j Σ_i b_ji u_j[k-nk_j-i+1] + c."""
    n, N = len(a), u.shape[0]
    ureg = esr.delay_inputs(u, delay)
    y = np.zeros(N)
    for k in range(1, N):
        acc = c
        for i in range(1, n + 1):
            if k - i >= 0:
                acc += -a[i - 1] * y[k - i] + ureg[k - i] @ np.asarray(b)[:, i - 1]
        y[k] = acc
    return y, ureg


def test_structure_transition_reproduces_difference_equation():
    s = esr.Structure(2, dim_u=2, delay=[1, 3], offset=True)
    a, b, c = [-1.2, 0.5], [[1.0, 0.4], [0.3, -0.2]], 0.7
    rng = np.random.default_rng(0)
    u = rng.normal(size=(60, 2))
    y, ureg = _simulate_general(a, b, [1, 3], c, u)
    theta = s.theta_esr(a, b, c)
    k0 = 5
    x = s.reconstruct_state(theta, ureg[k0 - 1 : k0 + 1], y[k0 - 1 : k0 + 1])
    state = np.concatenate([x, theta])
    H = s.measurement_matrix()
    for k in range(k0 + 1, 60):
        assert (H @ state)[0] == pytest.approx(y[k], abs=1e-9)
        state = s.transition_matrix(y[k], ureg[k]) @ state


def test_structure_tf_has_delay_poles_and_dc_offset():
    s = esr.Structure(1, dim_u=2, delay=[2, 1], offset=True)
    G = s.tf([-0.5], [[2.0], [1.0]], dt=0.5)
    assert (G.ninputs, G.noutputs, G.dt) == (2, 1, 0.5)
    np.testing.assert_allclose(G.den[0][0], [1.0, -0.5, 0.0])
    np.testing.assert_allclose(G.dcgain(), [[4.0, 2.0]])
    assert s.dc_offset([-0.5], 1.0) == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [-1, 1.5, [1, 2, 3], [0, -2], True])
def test_check_delay_rejects(bad):
    with pytest.raises(ValueError, match="delay"):
        esr.check_delay(bad, 2)


def test_delay_0_is_a_direct_feedthrough():
    """nk = 0: the regressors of nk = 1, the ESR with b0 at the end of θb, H_k with u[k]."""
    assert esr.check_delay(0, 2) == (0, 0)
    s = esr.Structure(2, dim_u=2, delay=(0, 3))
    assert (s.feedthrough, s.lags, s.n_theta, s.dim_x) == ((0,), (0, 2), 7, 9)
    np.testing.assert_array_equal(s.regressors(np.arange(8.0).reshape(4, 2))[:, 0], [0, 2, 4, 6])
    H = s.measurement_matrix([2.0, 5.0])
    np.testing.assert_array_equal(np.flatnonzero(H[0]), [1, 8])
    assert H[0, 8] == 2.0
    with pytest.raises(ValueError, match="u"):
        s.measurement_matrix()
    with pytest.raises(ValueError, match="b0"):
        s.theta_esr([0.1, 0.2], np.ones((2, 2)), b0=[0.0, 1.0])  # input 2 has nk = 3


def test_structure_inputs_shape_error_names_both():
    s = esr.Structure(2, dim_u=2)
    with pytest.raises(ValueError, match=r"\(N, 2\).*\(10, 3\)"):
        s.inputs(np.zeros((10, 3)))
