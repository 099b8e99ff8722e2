"""The state-space family (robustid.subspace): robust N4SID start, ML refinement, result API.

Short records and few seeds: each fit takes a few seconds on a loaded machine.
"""

from __future__ import annotations

import functools
import json
import warnings

import numpy as np
import pandas as pd
import pytest
from _daisy import DAISY, has_record

import robustid
from robustid.subspace import StateSpaceModel, identify_ss, n4sid, refine_ss, robust_start
from robustid.subspace._family import BLOCKS, choose_family
from robustid.subspace._fit import _Packing, local_coordinates, refinement
from robustid.subspace._predictor import Patterns
from robustid.subspace._structure import SSStructure

# a 2-output, 2-input plant of order 4 with direct feedthrough: modes z² − 1.2 z + 0.6
# and z² − 0.5 z + 0.4, both outputs seeing both modes
A = np.array([[1.2, -0.6, 0, 0], [1, 0, 0, 0], [0, 0, 0.5, -0.4], [0, 0, 1, 0]])
B = np.array([[1, 0.3], [0, 0], [0.4, 1], [0, 0]])
C = np.array([[1, 0.5, 0.8, 0], [0.3, 0, 1, 0.6]])
D = np.array([[0.5, 0], [0, 0.3]])
PLANT = StateSpaceModel(A, B, C, D, np.zeros((4, 2)), np.eye(2))
OMEGA = np.linspace(0.0, np.pi, 256)  # a grid of the upper unit circle
U0, Y0 = np.array([0.5, -0.2]), np.array([1.0, 2.0])


def fr_error(H, G=None) -> np.ndarray:
    """Relative 2-norm error per channel over the grid, shape (p, m)."""
    G = PLANT.frequency_response(OMEGA) if G is None else G
    return np.linalg.norm(H - G, axis=0) / np.linalg.norm(G, axis=0)


@functools.cache
def record(seed: int, eps: float = 0.0, N: int = 1000, offset: bool = True):
    """White inputs, 10 % (of the output's sd) white output noise, spikes of ±10 sd in a
    fraction ``eps`` of the entries of each output (independently)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(N, 2))
    y = PLANT.simulate(u)
    sd = y.std(axis=0)
    y = y + 0.1 * sd * rng.normal(size=y.shape)
    spikes = rng.random(y.shape) < eps
    y = y + spikes * rng.choice([-1.0, 1.0], size=y.shape) * 10.0 * sd
    if offset:
        return u + U0, y + Y0, spikes  # y = y0 + G (u − u0)
    return u, y, spikes


# --------------------------------------------------------------------------------------
# (a) clean data


@pytest.mark.parametrize("seed", [0, 1])
def test_clean_mimo_frequency_response_within_5_percent(seed):
    u, y, _ = record(seed)
    model = identify_ss(u, y, 4)
    assert model.stage == "ml"
    err = fr_error(model.frequency_response(OMEGA))
    assert np.all(err <= 0.05), err


# --------------------------------------------------------------------------------------
# (b) against an independent N4SID


def test_start_agrees_with_nfoursid_on_clean_data():
    nfoursid = pytest.importorskip("nfoursid.nfoursid")
    u, y, _ = record(2, offset=False)
    df = pd.DataFrame(np.hstack([u, y]), columns=["u1", "u2", "y1", "y2"])
    ref = nfoursid.NFourSID(df, output_columns=["y1", "y2"], input_columns=["u1", "u2"],
                            num_block_rows=10)
    ref.subspace_identification()
    ss, _ = ref.system_identification(rank=4)
    theirs = StateSpaceModel(ss.a, ss.b, ss.c, ss.d, np.zeros((4, 2)), np.eye(2))
    ours = robust_start(u, y, 4, robust=False, offset=False)
    G_theirs = theirs.frequency_response(OMEGA)
    e_ours, e_theirs = fr_error(ours.frequency_response(OMEGA)), fr_error(G_theirs)
    # the same estimate to within the noise: both near the plant, each near the other
    assert np.all(e_theirs <= 0.05) and np.all(e_ours <= 0.05), (e_ours, e_theirs)
    assert np.all(fr_error(ours.frequency_response(OMEGA), G_theirs) <= 0.05)


def test_refinement_does_not_lose_against_its_start_on_the_cd_player_arm():
    """The README's protocol at order 5 with ``D``: the refined model's validation fit per
    output is at least its subspace start's and the README's nfoursid (70.8 / 80.4)."""
    if not has_record("CD_player_arm"):
        pytest.skip("CD_player_arm.dat is absent")
    rec = np.loadtxt(DAISY / "CD_player_arm.dat")
    cut = int(round(rec.shape[0] * 2 / 3))
    u, y = rec[cut:, :2], rec[cut:, 2:]

    def score(model):
        dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam)
        return dev.compare(u - u.mean(axis=0), y - y.mean(axis=0)).fit

    start = identify_ss(rec[:cut, :2], rec[:cut, 2:], 5, refine=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", robustid.ConvergenceWarning)
        refined = identify_ss(rec[:cut, :2], rec[:cut, 2:], 5)
    assert np.all(score(refined) >= score(start)), (score(refined), score(start))
    assert np.all(score(refined) >= [70.8, 80.4])


@pytest.mark.parametrize("seeds, percent", [((4,), 15), ((0, 1, 2), 30)])
def test_spiked_cd_player_arm_keeps_its_clean_fit(seeds, percent):
    """15 or 30 % spikes at mean ± 10 sd in each output (the spikes of real_data.py's
    seeds): the innovations form simulates the estimation data better than its (poorer)
    start, so only comparing it with the output-error model finds the latter (at 30 % with
    the margin of ``focus_margin``: flagged entries make the prediction criterion partly
    multi-step); the fit per output, the median over the seeds as in the corpus table, is
    then within 2 points of the clean fit."""
    if not has_record("CD_player_arm"):
        pytest.skip("CD_player_arm.dat is absent")
    rec = np.loadtxt(DAISY / "CD_player_arm.dat")
    cut = int(round(rec.shape[0] * 2 / 3))
    u, y = rec[cut:, :2], rec[cut:, 2:]

    def spiked(seed):
        y_est = rec[:cut, 2:].copy()
        for j in range(2):
            rng = np.random.default_rng([100 * seed + j, percent])
            idx = rng.choice(cut, int(round(percent / 100 * cut)), replace=False)
            sign = rng.choice([-1.0, 1.0], idx.size)
            y_est[idx, j] = rec[:cut, 2 + j].mean() + sign * 10.0 * rec[:cut, 2 + j].std()
        return y_est

    def fit(y_fit):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", robustid.ConvergenceWarning)
            model = identify_ss(rec[:cut, :2], y_fit, 5)
        assert not np.any(model.K)  # the output-error model
        dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam)
        return dev.compare(u - u.mean(axis=0), y - y.mean(axis=0)).fit

    median = np.median([fit(spiked(seed)) for seed in seeds], axis=0)
    clean = fit(rec[:cut, 2:])
    assert np.all(median >= clean - 2.0), (median, clean)


def test_start_agrees_with_nfoursid_on_the_cd_player_arm():
    """The README's protocol on the real two-output record: the README's nfoursid fit
    (70.8 / 80.4) and robustid's start on clean data within a point per output."""
    if not has_record("CD_player_arm"):
        pytest.skip("CD_player_arm.dat is absent")
    rec = np.loadtxt(DAISY / "CD_player_arm.dat")
    cut = int(round(rec.shape[0] * 2 / 3))
    model = identify_ss(rec[:cut, :2], rec[:cut, 2:], 5, refine=None)
    u, y = rec[cut:, :2], rec[cut:, 2:]
    dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam)
    fit = dev.compare(u - u.mean(axis=0), y - y.mean(axis=0)).fit
    assert np.all(np.abs(fit - [70.8, 80.4]) <= 1.0), fit


# --------------------------------------------------------------------------------------
# (c) 10 % spikes on each output


@pytest.mark.parametrize("seed", [0, 1])
def test_spikes_robust_fit_within_5_percent_where_plain_start_breaks(seed):
    """(10 seeds: ``benchmarks/subspace_real.py --mimo``, 10 of 10 within 5 %.)"""
    u, y, spikes = record(seed, eps=0.10)
    plain = identify_ss(u, y, 4, robust=False, refine=None)
    robust = identify_ss(u, y, 4)
    err_plain = fr_error(plain.frequency_response(OMEGA))
    err_robust = fr_error(robust.frequency_response(OMEGA))
    assert np.all(err_robust <= 0.05), err_robust
    assert np.max(err_plain) > 0.2, err_plain  # the non-robust N4SID breaks
    # the flags are the spikes (per output entry), a few noise samples at most beside them
    assert np.all(robust.flags[spikes])
    assert np.mean(robust.flags[~spikes]) < 0.01
    # the robust start alone is already within the bound
    start = identify_ss(u, y, 4, refine=None)
    assert np.all(fr_error(start.frequency_response(OMEGA)) <= 0.05)


@pytest.mark.parametrize("seed", [1, 4])
def test_spikes_within_005_dex_of_ml_knowing_the_outliers(seed):
    """The efficiency reference of spec §9: Gaussian ML with the true spike positions
    missing (no Huber bound, no flags of its own), from the same start."""
    u, y, spikes = record(seed, eps=0.10)
    robust = identify_ss(u, y, 4)
    reference = refine_ss(robust_start(u, y, 4), u, y, outliers=spikes, huber=None)
    gap = np.log10(fr_error(robust.frequency_response(OMEGA))
                   / fr_error(reference.frequency_response(OMEGA)))
    assert np.all(np.abs(gap) <= 0.05), gap


def test_missing_entry_drops_its_row_of_C():
    Lam = np.array([[2.0, 0.5], [0.5, 1.0]])
    obs = np.array([[True, True], [True, False], [False, False]])
    pat = Patterns(obs, Lam)
    assert np.allclose(pat.gain[0], np.eye(2))  # all measured: E[e | e] = e
    assert np.allclose(pat.gain[1], [[1.0, 0.0], [0.25, 0.0]])  # Λ[:, 0] / Λ[0, 0]
    assert np.allclose(pat.gain[2], 0.0) and pat.logdet[2] == 0.0
    assert pat.logdet[1] == pytest.approx(np.log(2.0))
    assert np.allclose(pat.white[1], [[2.0**-0.5, 0.0], [0.0, 0.0]])


# --------------------------------------------------------------------------------------
# (d) p = 1 agrees with the transfer-function route


def test_siso_agrees_with_identify():
    rng = np.random.default_rng(3)
    N = 800
    u = rng.normal(size=N)
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = 1.5 * y[k - 1] - 0.7 * y[k - 2] + u[k - 1] + 0.5 * u[k - 2]
    y = y + 0.1 * y.std() * rng.normal(size=N) + 3.0
    ss_model = identify_ss(u, y, 2, delay=1)
    tf_model = robustid.identify(u, y, 2, delay=1, random_state=0)
    z = np.exp(1j * OMEGA)
    G_tf = np.array([tf_model.tf(zk) for zk in z]).reshape(-1, 1, 1)
    G_true = ((z**-1 + 0.5 * z**-2) / (1 - 1.5 * z**-1 + 0.7 * z**-2)).reshape(-1, 1, 1)
    G_ss = ss_model.frequency_response(OMEGA)
    assert fr_error(G_ss, G_tf)[0, 0] <= 0.03
    assert fr_error(G_ss, G_true)[0, 0] <= 0.03
    assert ss_model.y0[0] == pytest.approx(np.mean(y), abs=0.2)


def test_delays_per_input_feedthrough_and_dead_time():
    """A MISO plant with ``nk = (0, 3)``: input 1 acts within the sample, input 2 after
    three samples; ``delay=(0, 3)`` recovers both channels, and the python-control
    realisation (with its chain of delay states) has the same frequency response."""
    rng = np.random.default_rng(5)
    N = 800
    u = rng.normal(size=(N, 2))
    y = np.zeros(N)
    for k in range(3, N):
        y[k] = 0.7 * y[k - 1] + 0.8 * u[k, 0] + 0.5 * u[k - 3, 1]
    y = y + 0.05 * y.std() * rng.normal(size=N)
    model = identify_ss(u, y, 1, delay=(0, 3))
    z = np.exp(1j * OMEGA)
    G_true = np.stack([0.8 / (1 - 0.7 / z), 0.5 * z**-3 / (1 - 0.7 / z)], axis=-1)[:, None, :]
    assert np.all(fr_error(model.frequency_response(OMEGA), G_true) <= 0.05)
    assert model.D[0, 1] == 0.0 and model.input_delay.tolist() == [0, 2]
    assert model.ss.nstates == 3
    assert np.allclose(model.tf(z[40]), model.frequency_response(OMEGA[40:41])[0], atol=1e-8)
    back = StateSpaceModel.from_dict(json.loads(json.dumps(model.to_dict())))
    assert np.allclose(back.simulate(u), model.simulate(u))


# --------------------------------------------------------------------------------------
# result API


@functools.cache
def fitted():
    u, y, _ = record(0)
    return identify_ss(u, y, 4), u, y


def test_python_control_views():
    model, _, _ = fitted()
    assert model.ss.dt == 1.0 and model.ss.nstates == 4
    tf = model.tf
    assert (tf.noutputs, tf.ninputs) == (2, 2)
    z = np.exp(1j * 0.3)
    assert np.allclose(tf(z), model.frequency_response([0.3])[0], atol=1e-6)


def test_simulate_predict_compare():
    model, u, y = fitted()
    res = model.compare(u, y)
    assert res.fit.shape == (2,) and np.all(res.fit > 85.0)
    assert res.y_hat.shape == y.shape
    # the operating point is in the simulated output
    assert np.allclose(model.simulate(u, res.x0).mean(axis=0), y.mean(axis=0), atol=0.2)
    one = model.predict(u, y)
    assert robustid.fit_percent(y, one).min() > res.fit.min() - 1.0
    three = model.predict(u, y, horizon=3)
    assert np.all(robustid.fit_percent(y, three) <= robustid.fit_percent(y, one) + 0.5)
    # a missing entry is predicted like a flagged one: its row of C is dropped
    y_gap = y.copy()
    y_gap[100:110, 0] = np.nan
    p_gap = model.predict(u, y_gap)
    assert np.all(np.isfinite(p_gap))
    assert np.allclose(p_gap[:100], one[:100])


def test_residuals_and_criteria():
    model, u, y = fitted()
    e = model.residuals
    assert e.shape == y.shape
    assert np.allclose(np.cov(e[~model.flags.any(axis=1)], rowvar=False), model.Lam, rtol=0.1)
    assert model.nobs == y.shape[0] - np.all(model.flags, axis=1).sum()
    assert model.aic == pytest.approx(-2 * model.llf + 2 * model.n_params)
    assert model.bic > model.aic
    summary = model.summary()
    head = {row[0].data.strip(): row[1].data.strip() for row in summary.tables[0]}
    head.update({row[2].data.strip(): row[3].data.strip() for row in summary.tables[0]})
    assert head["Order:"] == "4" and head["Outputs / inputs:"] == "2 / 2"
    assert head["Stage:"] == "ml" and head["Df Model:"] == str(model.n_params)
    assert float(head["BIC:"]) == pytest.approx(model.bic, rel=1e-5)
    assert "flagged %" in str(summary) and "Poles:" in summary.as_html()
    # the refinement does not lower the likelihood of its start
    start = identify_ss(u, y, 4, refine=None)
    assert model.llf >= start.llf - 1.0


def test_frequency_band_is_calibrated():
    """Over seeds, ``(|Ĝ| − |G|) / sd`` at 17 frequencies has an RMS near 1 (measured
    over 12 seeds with 10 % spikes: 0.95–1.18 per channel, coverage 92–97 %)."""
    w = OMEGA[::16]
    true = np.abs(PLANT.frequency_response(w))
    z = []
    for seed in range(5):
        u, y, _ = record(seed)
        mag, bounds = identify_ss(u, y, 4).frequency_band(w)
        z.append((mag - true) / ((bounds[1] - mag) / 1.959964))
    rms = np.sqrt(np.mean(np.square(z)))
    assert 0.6 <= rms <= 1.6, rms
    start = identify_ss(u, y, 4, refine=None)
    with pytest.raises(ValueError, match="no parameter covariance"):
        start.frequency_band(w)


def test_to_dict_round_trip():
    model, u, _ = fitted()
    back = StateSpaceModel.from_dict(json.loads(json.dumps(model.to_dict())))
    assert np.allclose(back.simulate(u), model.simulate(u))
    assert back.llf == model.llf
    assert np.array_equal(back.x0, model.x0) and np.array_equal(back.cov, model.cov)
    assert (back.converged, back.message) == (model.converged, model.message)
    # the uncertainty the JSON now keeps is usable: the same frequency band
    w = np.linspace(0.1, 3.0, 5)
    bands = zip(back.frequency_band(w), model.frequency_band(w), strict=True)
    assert all(np.allclose(a, b) for a, b in bands)


def test_from_dict_reads_a_dict_without_the_fit_report():
    model, u, _ = fitted()
    old = {k: v for k, v in model.to_dict().items()
           if k not in ("x0", "cov", "converged", "message")}
    back = StateSpaceModel.from_dict(old)
    assert back.converged and back.message == "" and back.cov is None
    assert np.array_equal(back.x0, np.zeros(model.order))
    assert np.allclose(back.simulate(u), model.simulate(u))


def test_pandas_input_and_missing_output():
    u, y, _ = record(1, N=600)
    y = y.copy()
    y[50:60, 1] = np.nan
    idx = pd.timedelta_range(0, periods=600, freq="100ms")
    model = identify_ss(pd.DataFrame(u, index=idx), pd.DataFrame(y, index=idx), 4,
                        refine=None)
    assert model.dt == pytest.approx(0.1)
    assert np.all(model.flags[50:60, 1])
    assert np.max(fr_error(model.frequency_response(OMEGA / 0.1))) <= 0.1


def test_n4sid_recovers_first_order_plant_exactly():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(400, 1))
    y = np.zeros((400, 1))
    for k in range(1, 400):
        y[k] = 0.7 * y[k - 1] + 2.0 * u[k - 1] + 0.5 * u[k]
    A_, B_, C_, D_, _, _, sv = n4sid(u, y, 1)
    assert A_[0, 0] == pytest.approx(0.7, abs=1e-8)
    assert (C_ @ B_)[0, 0] == pytest.approx(2.0 + 0.7 * 0.5, abs=1e-6)  # G = D + C B z⁻¹ + …
    assert D_[0, 0] == pytest.approx(0.5, abs=1e-8)
    assert sv[1] < 1e-8 * sv[0]  # one state: one nonzero singular value


# --------------------------------------------------------------------------------------
# (e) bad input


def test_bad_input():
    u, y, _ = record(0)
    with pytest.raises(ValueError, match=r"u and y must have the same number.*\(1000, 2\)"):
        identify_ss(u[:-5], y, 4)
    with pytest.raises(ValueError, match="order must be an integer >= 1, got 0"):
        identify_ss(u, y, 0)
    with pytest.raises(TypeError, match="order must be an integer"):
        identify_ss(u, y, 2.5)
    with pytest.raises(ValueError, match=r"y \(60, 2\) and u \(60, 2\): order 4 needs"):
        identify_ss(u[:60], y[:60], 4)
    with pytest.raises(ValueError, match="refine must be"):
        identify_ss(u, y, 4, refine="pem")
    with pytest.raises(ValueError, match=r"y must have shape \(N,\) or \(N, d\)"):
        identify_ss(u, y[:, :, None], 4)
    with pytest.raises(ValueError, match="u must be finite"):
        identify_ss(np.where(np.arange(1000)[:, None] == 3, np.nan, u), y, 4)
    with pytest.raises(ValueError, match=r"delay must be one integer or 2 \(one per input\), "
                       r"got shape \(3,\)"):
        identify_ss(u, y, 4, delay=[0, 1, 1])
    with pytest.raises(ValueError, match="delay must be >= 0"):
        identify_ss(u, y, 4, delay=-1)
    with pytest.raises(TypeError, match="delay must be an integer"):
        identify_ss(u, y, 4, delay=0.5)
    model, _, _ = fitted()
    with pytest.raises(ValueError, match=r"u must have 2 column\(s\) for this model"):
        model.simulate(u[:, :1])
    with pytest.raises(ValueError, match="horizon must be an integer >= 1"):
        model.predict(u, y, horizon=0)


# --------------------------------------------------------------------------------------
# identify(model=...), the refinement's coordinates and its cap


def test_identify_model_ss_is_identify_ss():
    u, y, _ = record(0)
    via = robustid.identify(u, y, 4, model="ss", delay=0)
    direct = identify_ss(u, y, 4)
    assert isinstance(via, StateSpaceModel)
    assert np.allclose(via.frequency_response(OMEGA), direct.frequency_response(OMEGA))
    assert isinstance(robustid.identify(u, y, 4, model="auto", delay=0), StateSpaceModel)


def test_identify_model_bad_input():
    u, y, _ = record(0)
    with pytest.raises(ValueError, match=r"model must be one of \('tf', 'ss', 'auto'\), "
                       r"got 'arx'"):
        robustid.identify(u, y, 4, model="arx")
    with pytest.raises(ValueError, match=r"one output\) for the transfer-function family "
                       r"\(model='tf'\), got \(1000, 2\) \(2 outputs\): use model='ss'"):
        robustid.identify(u, y, 4)
    with pytest.raises(ValueError, match="integer order and delay"):
        robustid.identify(u, y, "auto", model="ss")
    with pytest.raises(ValueError, match="focus must be one of"):
        identify_ss(u, y, 4, focus="fast")


def test_identify_model_ss_refuses_the_transfer_function_options():
    """An option the state-space family has no use for is an error that names it, never
    ignored; options at their defaults (given or not) are accepted."""
    u, y, _ = record(0)
    for option in ({"psi": "huber"}, {"R": 0.1}, {"window": 200}, {"criterion": "aic"},
                   {"instruments": 0}, {"norm": "huber"}, {"init": None}):
        name = next(iter(option))
        with pytest.raises(ValueError, match=rf"^{name}: option\(s\) of the "
                           r"transfer-function family \(model='tf'\), not of the state-space"):
            robustid.identify(u, y, 4, model="ss", delay=0, **option)
    fit = robustid.identify(u, y, 4, model="ss", delay=0, psi="hampel_tanh", init="lts",
                            R=None, criterion="bic")
    assert isinstance(fit, StateSpaceModel)


def test_identify_model_auto_checks_the_options_before_any_fit():
    """``model="auto"`` fits both families and keeps the one that fits; a bad option must
    be its ValueError, not a failed transfer-function fit that leaves the state space."""
    u, y, _ = record(0)
    u1, y1 = u[:, 0], y[:, 0]
    for option, message in (({"R": -1.0}, "R must be"), ({"window": -3}, "window must be"),
                            ({"instruments": -1}, "instruments must be"),
                            ({"instruments": 3}, r"instruments must be 0 or >= 2 \* order = 4"),
                            ({"focus": "fast"}, "focus must be one of"),
                            ({"fading": 2.0}, r"fading must be in \(0, 1\]"),
                            ({"x0": np.zeros(3)}, r"x0 must have shape \(7,\)")):
        with pytest.raises(ValueError, match=message):
            robustid.identify(u1, y1, 2, model="auto", **option)
    with pytest.raises(TypeError, match="unexpected keyword argument 'fadeing'"):
        robustid.identify(u1, y1, 2, model="auto", fadeing=0.99)


def test_model_auto_on_one_output_fits_the_plant():
    """A SISO plant both families contain: ``model="auto"`` returns a model of either
    family within 3 % of the plant, its choice from the per-stretch hold-out fits."""
    rng = np.random.default_rng(3)
    N = 900
    u = rng.normal(size=N)
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = 1.5 * y[k - 1] - 0.7 * y[k - 2] + u[k - 1] + 0.5 * u[k - 2]
    y = y + 0.1 * y.std() * rng.normal(size=N)
    family, fits = choose_family(u, y, SSStructure.of(u, y, 2, delay=1),
                                 fit_tf=robustid.identify, random_state=0)
    assert family in ("tf", "ss") and fits["tf"].shape == fits["ss"].shape == (BLOCKS,)
    assert np.all(np.abs(fits["tf"] - fits["ss"]) < 1.0)  # a tie: both contain the plant
    model = robustid.identify(u, y, 2, model="auto", random_state=0)
    z = np.exp(1j * OMEGA)
    G_true = (z**-1 + 0.5 * z**-2) / (1 - 1.5 * z**-1 + 0.7 * z**-2)
    if isinstance(model, StateSpaceModel):
        G = model.frequency_response(OMEGA)[:, 0, 0]
    else:
        G = np.array([model.tf(zk) for zk in z]).ravel()
    assert np.linalg.norm(G - G_true) / np.linalg.norm(G_true) <= 0.03


def test_local_coordinates_are_orthogonal_to_a_change_of_basis():
    """A finite change of state basis moves the packed parameters (to first order) along
    directions orthogonal to every local coordinate, and leaves the frequency response."""
    model, _, _ = fitted()
    n, (p, m) = model.order, model.shape
    packing = _Packing(SSStructure(n, m, p, model.delay))
    values = {k: getattr(model, k) for k in ("A", "B", "C", "D", "K", "y0", "x0")}
    Q = local_coordinates(packing, values)
    assert Q.shape == (packing.pack(values).size, packing.pack(values).size - n * n)
    assert np.allclose(Q.T @ Q, np.eye(Q.shape[1]))
    T = np.eye(n) + 1e-6 * np.random.default_rng(0).normal(size=(n, n))
    Ti = np.linalg.inv(T)
    moved = dict(values, A=T @ model.A @ Ti, B=T @ model.B, C=model.C @ Ti, K=T @ model.K,
                 x0=T @ model.x0)
    step = packing.pack(moved) - packing.pack(values)
    assert np.linalg.norm(Q.T @ step) <= 1e-4 * np.linalg.norm(step)
    other = StateSpaceModel(moved["A"], moved["B"], moved["C"], model.D, moved["K"], model.Lam)
    assert np.allclose(other.frequency_response(OMEGA), model.frequency_response(OMEGA))


def test_refinement_at_its_cap_warns_and_output_error_focus():
    """At its cap the refinement says so on its result (no warning below the surface);
    identify_ss warns once, for the kept model, and refine_ss warns too. One Gauss-Newton
    step from the subspace start (two evaluations) already lands within a tenth of a
    standard error of the optimum on this plant: settled, though at the cap."""
    u, y, _ = record(1)
    start = robust_start(u, y, 4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        structure = SSStructure.of(u, y, 4)  # robust_start's: delay 0, an offset
        capped = refinement(structure, start, u, y, huber=3.0, maxiter=1)
        settled = refinement(structure, start, u, y, huber=3.0, maxiter=2)
    assert not caught and not capped.converged and "maxiter=1" in capped.message
    assert settled.converged and settled.message == ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = identify_ss(u, y, 4, maxiter=1)
    assert [w.category for w in caught] == [robustid.ConvergenceWarning], caught
    assert str(caught[0].message) == model.message and caught[0].filename == __file__
    with pytest.warns(robustid.ConvergenceWarning, match="maxiter=1"):
        refine_ss(start, u, y, maxiter=1)
    assert identify_ss(u, y, 4).converged
    oe = identify_ss(u, y, 4, focus="simulation")
    assert np.all(oe.K == 0.0) and oe.stage == "ml"
    assert np.all(fr_error(oe.frequency_response(OMEGA)) <= 0.05)


def test_refinement_that_keeps_no_round_says_so(monkeypatch):
    """A first round whose innovations' covariance fails returns a copy of the start with
    ``converged=False`` and a warning, and leaves the caller's model as it was."""
    import robustid.subspace._fit as fit

    u, y, _ = record(0)
    start = robust_start(u, y, 4)
    monkeypatch.setattr(fit, "_residual_cov", lambda e, flags, fallback: None)
    with pytest.warns(robustid.ConvergenceWarning, match="no refinement round was kept"):
        kept = refine_ss(start, u, y)
    assert kept is not start and not kept.converged
    assert start.converged and start.message == ""
    assert np.array_equal(kept.A, start.A)
