"""Direct feedthrough (``delay=0``, spec §10 first bullet) through every layer.

Independent facts: python-control's simulation of the proper transfer function,
statsmodels' OLS of the ARX row with the ``u[k]`` column, and a simulated plant with a
known ``b0``.
"""

import re

import control
import numpy as np
import pytest
import statsmodels.api as sm

from robustid import arx_regressors, esr, initial_guess
from robustid.likelihood import refine
from robustid.validation import simulate

#: A 2-input plant of order 2: input 1 acts in the same sample (nk = 0), input 2 after
#: two samples (nk = 2), with an offset.
A = np.poly([0.8, -0.5])[1:]
B = np.array([[1.0, 0.5], [0.3, -0.8]])
B0 = np.array([0.7, 0.0])
C = 0.4
STRUCT = esr.Structure(2, dim_u=2, delay=(0, 2), offset=True)
THETA = STRUCT.public(STRUCT.theta_esr(A, B, C, B0))
TRUTH = STRUCT.tf(A, B, b0=B0)


def feed_record(seed, n_samples=1500, noise=0.05, spikes=0.0):
    """``(u, y, z)``: white inputs, the noise-free output ``y`` and ``z`` with white noise
    and ``spikes`` of the samples shifted by ±10 standard deviations of ``y``."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    y = simulate(STRUCT, THETA, u)
    z = y + noise * rng.standard_normal(n_samples)
    hit = rng.random(n_samples) < spikes
    z[hit] += 10.0 * np.std(y) * rng.choice([-1.0, 1.0], hit.sum())
    return u, y, z


def test_structure_and_tf_match_python_control():
    G = STRUCT.tf(A, B, b0=B0)
    assert G.num[0][0].size == 3 and G.den[0][0].size == 3  # proper, num of degree n
    assert G.den[0][1].size == 4  # nk = 2: one pole at the origin
    u = np.random.default_rng(0).standard_normal((300, 2))
    u[:4] = 0.0  # at rest at 0, as python-control starts
    ref = sum(control.forced_response(G[0, j], U=u[:, j]).y[0] for j in range(2))
    no_offset = esr.Structure(2, dim_u=2, delay=(0, 2))
    free = simulate(no_offset, no_offset.public(no_offset.theta_esr(A, B, 0.0, B0)), u)
    np.testing.assert_allclose(free, ref, atol=1e-10)
    assert STRUCT.names() == ["a1", "a2", "b1_1", "b1_2", "b2_1", "b2_2", "b1_0", "c"]
    np.testing.assert_array_equal(STRUCT.from_public(THETA), STRUCT.theta_esr(A, B, C, B0))


@pytest.mark.parametrize(
    ("delay", "dim_u", "shape"),
    [(-1, 1, "(1,)"), ((0, 2, 1), 2, "(3,)"), ((1, -2), 2, "(2,)")],
)
def test_bad_delay_names_the_argument_and_the_shapes(delay, dim_u, shape):
    with pytest.raises(ValueError, match=r"delay.*" + re.escape(shape)):
        esr.Structure(2, dim_u=dim_u, delay=delay)


def test_arx_row_with_the_current_input_column_is_statsmodels_ols():
    u, _, z = feed_record(1, 400)
    phi, target, k = arx_regressors(u, z, 2, delay=(0, 2), intercept=True)
    assert phi.shape[1] == STRUCT.n_theta
    np.testing.assert_array_equal(phi[:, 6], u[k + 1, 0])  # the u_1[k+1] column
    ols = sm.OLS(target, phi).fit()
    np.testing.assert_allclose(ols.params, np.r_[-A, B.ravel(), B0[0], C], atol=0.05)


def test_initial_guess_recovers_b0_through_spikes():
    u, _, z = feed_record(2, 1500, spikes=0.1)
    g = initial_guess(u, z, 2, delay=(0, 2), offset=True, random_state=0)
    np.testing.assert_allclose(g.b0, B0, atol=0.03)
    np.testing.assert_allclose(g.a, A, atol=0.03)
    np.testing.assert_allclose(g.theta, THETA, atol=0.05)
    assert g.tf.num[0][0].size == 3


def test_refine_recovers_b0_with_the_true_flags():
    u, _, z = feed_record(3, 1500, spikes=0.1)
    flags = np.abs(z - simulate(STRUCT, THETA, u)) > 1.0
    start = THETA + 0.05 * np.random.default_rng(0).standard_normal(THETA.size)
    res = refine(u, z, STRUCT, start, outliers=flags)
    assert res.converged
    np.testing.assert_allclose(res.params, THETA, atol=4 * res.bse.max())
    assert res.bse.max() < 0.02 and abs(res.b0[0] - B0[0]) < 4 * res.bse[6]
    assert res.tf.num[0][0].size == 3


def _relative_fr_error(model, j):
    """Relative 2-norm of the frequency-response error of input ``j`` over the unit circle."""
    w = np.linspace(0.0, np.pi, 512)
    est = model.tf[0, j](np.exp(1j * w))
    ref = TRUTH[0, j](np.exp(1j * w))
    return float(np.linalg.norm(np.ravel(est) - np.ravel(ref)) / np.linalg.norm(np.ravel(ref)))


@pytest.mark.parametrize("seed", [0, 1])
def test_identify_miso_with_feedthrough_offset_and_spikes(seed):
    """The figure of issue 23 on two seeds (the 10-seed study: benchmarks/feedthrough.py):
    both channels' frequency responses within 5 %, and delay='auto' finds (0, 2)."""
    import robustid

    u, _, z = feed_record(seed, 1500, noise=0.25, spikes=0.1)  # about 20 dB SNR
    res = robustid.identify(u=u, y=z, order=2, delay=(0, 2), offset=True, random_state=0)
    assert max(_relative_fr_error(res, j) for j in range(2)) < 0.05
    np.testing.assert_allclose(res.b0, B0, atol=0.05)
    auto = robustid.identify(u=u, y=z, order=2, delay="auto", offset=True, random_state=0)
    assert auto.delay == (0, 2)


def test_model_json_keeps_b0_and_reads_files_without_it(tmp_path):
    from robustid.identification.results import Model

    m = Model(STRUCT, THETA, 0.5)
    d = m.to_dict()
    assert d["b0"] == [0.7, 0.0] and len(d["num"][0]) == 3
    back = Model.from_dict(d)
    np.testing.assert_array_equal(back.params, THETA)
    np.testing.assert_array_equal(back.b0, B0)
    # y0: A(1) y0 = Σ (B_j(1) + b0_j) u0_j + c
    m.u0 = np.array([1.0, 0.0])
    assert m.y0 == pytest.approx((B[0].sum() + B0[0] + C) / (1.0 + A.sum()))
    d["b0"] = [0.6, 0.0]
    with pytest.raises(ValueError, match="b0"):
        Model.from_dict(d)
    old = Model(esr.Structure(2, delay=3), [-1.2, 0.5, 1.0, 0.4]).to_dict()
    del old["b0"]  # written before b0 existed
    assert Model.from_dict(old).b0.tolist() == [0.0]


def test_frequency_response_of_a_feedthrough_is_the_proper_tf():
    from robustid.identification.results import Model

    m = Model(STRUCT, THETA, 1.0)
    w = np.linspace(0.01, np.pi, 50)
    fr = m.frequency_response(w)
    G = STRUCT.tf(A, B, b0=B0)
    for j in range(2):
        np.testing.assert_allclose(fr.response[j], np.ravel(G[0, j](np.exp(1j * w))),
                                   rtol=1e-12)


def test_cli_identifies_with_delay_0(tmp_path, capsys):
    import json

    import pandas as pd

    from robustid.cli import main

    u, _, z = feed_record(4, 1200)
    path = tmp_path / "rec.csv"
    pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1], "y": z}).to_csv(path, index=False)
    out = tmp_path / "model.json"
    argv = ["identify", str(path), "--order", "2", "--delay", "0,2", "--u", "u1,u2",
            "--json", str(out)]
    assert main(argv) == 0
    assert "delay [0, 2]" in capsys.readouterr().out
    model = json.loads(out.read_text())
    assert model["delay"] == [0, 2] and abs(model["b0"][0] - 0.7) < 0.03
    assert main(["identify", str(path), "--order", "2", "--delay", "-1", "--u", "u1,u2"]) != 0
    assert "delay" in capsys.readouterr().err


def test_checkpoint_between_update_and_predict_keeps_H_k():
    """A checkpoint taken after update(z, u) carries H_k (with u[k]) to the predict."""
    import json

    from robustid import RobustPLID

    u, _, z = feed_record(5, 60)
    f = RobustPLID(2, dim_u=2, delay=(0, 2), offset=True, psi="huber")
    f.batch_filter(z[:20], us=u[:20])
    f.update(z[20], u[20])
    g = RobustPLID.from_dict(json.loads(json.dumps(f.to_dict())))
    np.testing.assert_array_equal(g.H, f.H)
    for h in (f, g):
        h.predict(u[20])
        h.batch_filter(z[21:], us=u[21:])
    np.testing.assert_array_equal(g.x, f.x)
