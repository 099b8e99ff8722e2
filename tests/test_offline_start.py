"""initial_guess on real-plant structures (spec §5, §8; issue #12 items 4-5)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _daisy import daisy
from scipy.signal import lfilter

from robustid.data.simulation import simulate, thesis_plant
from robustid.robust.offline import LTS, arx_regressors, initial_guess
from robustid.robust.offline.arx import ExcitationWarning
from robustid.robust.offline.start import Fallback, _initial_guess, minimum_samples


def _square(seed: int, size: int = 2000):
    """Order-2 plant driven by a square wave of period 40, Gaussian output noise."""
    rng = np.random.default_rng(seed)
    u = np.where((np.arange(size) // 20) % 2 == 0, 1.0, -1.0)
    y = lfilter([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], u) + 0.1 * rng.normal(size=size)
    return u, y


def _staircase(seed: int = 0):
    """5 input steps in 534 samples around 130 (like the heating record), delay 2."""
    rng = np.random.default_rng(seed)
    u = np.repeat([9.0, 4.0, 8.0, 3.0, 7.0, 5.0], [100, 100, 90, 90, 80, 74])
    y = 130.0 + 0.5 * lfilter([0, 0, 0.3, 0.2], [1, -1.8, 0.81], u - 6.0)
    return u, y + 0.2 * rng.normal(size=u.size)


def _daisy(name: str):
    rec = daisy(name)
    size = 2 * len(rec) // 3  # the estimation part
    return rec.u[:size], rec.y[:size]


def _agreement(g, ref, u, delay):
    """NRMSE fit (%) of the free-run step responses of ``g`` to those of ``ref``."""
    ut = np.r_[np.full(delay - 1, u[0]), u][: u.size] - u.mean()
    sims = [lfilter(np.r_[0.0, m.b], np.r_[1.0, m.a], ut) for m in (g, ref)]
    return 100.0 * (1.0 - np.linalg.norm(sims[0] - sims[1]) / np.linalg.norm(sims[1]))


def test_arx_rows_with_two_inputs_delay_and_intercept():
    u = np.column_stack([np.arange(6.0), 10.0 * np.arange(6.0)])
    y = 100.0 + np.arange(6.0)
    phi, target, k = arx_regressors(u, y, 2, delay=[1, 2], intercept=True)
    # rows need u2[k-1-1] >= sample 0: k >= 2; [y[k], y[k-1], u1[k], u1[k-1], u2[k-1], u2[k-2], 1]
    np.testing.assert_array_equal(k, [2, 3, 4])
    np.testing.assert_array_equal(phi[0], [102.0, 101.0, 2.0, 1.0, 10.0, 0.0, 1.0])
    np.testing.assert_array_equal(target, [103.0, 104.0, 105.0])


def test_two_inputs_delay_offset_recovered_exactly_without_noise():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(400, 2))
    y = np.zeros(400)
    for k in range(3, 399):  # y[k+1] = 1.2 y[k] - 0.5 y[k-1] + u1[k] + 0.5 u2[k-2] + 0.3
        y[k + 1] = 1.2 * y[k] - 0.5 * y[k - 1] + u[k, 0] + 0.5 * u[k - 2, 1] + 0.3
    g = initial_guess(u, y + 0.0, 2, delay=[1, 3], offset=True, random_state=0)
    np.testing.assert_allclose(g.a, [-1.2, 0.5], atol=1e-8)
    np.testing.assert_allclose(g.b, [[1.0, 0.0], [0.5, 0.0]], atol=1e-8)
    assert g.c == pytest.approx(0.3, abs=1e-8)
    assert g.structure.dim_x == 2 + 2 + 4 + 1 == g.x0.size
    assert g.theta.shape == (7,) and g.tf.ninputs == 2
    # x0 predicts the next sample (x_n is the one-step prediction of y[400])
    assert not g.outliers.any()


@pytest.mark.parametrize("method", ["lts", "lms", "mm", "huber"])
def test_staircase_input_never_crashes(method):
    u, y = _staircase()
    for order in (1, 3, 6):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            g = initial_guess(u, y, order, method, delay=2, offset=True, random_state=0)
        assert np.array_equal(g.P0, g.P0.T) and np.all(np.isfinite(g.x0))
        assert g.outliers.mean() <= 0.02, (order, g.method)
    assert "mm" not in g.method or method == "mm"


def test_binary_input_orders_1_to_10_give_symmetric_P0():
    rng = np.random.default_rng(1)
    u = np.repeat(rng.choice([3.41, 6.41], 100), 6)[:600]
    y = 4.8 + lfilter([0, 0, 0, 0.07, 0.04], [1, -1.3, 0.44], u - 4.9) + 0.01 * rng.normal(size=600)
    for order in range(1, 11):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            g = initial_guess(u, y, order, delay=3, offset=True, random_state=0)
        assert np.array_equal(g.P0, g.P0.T)
        assert np.all(np.linalg.eigvalsh(g.P0) > 0)


def test_rank_deficient_reweighting_warns_in_robustids_words():
    """A reweighted fit on collinear rows warns as the estimator (not statsmodels'
    SingularMatrixWarning from inside robustid), and initial_guess, whose 2SLS step
    handles such rows, stays silent on a staircase record."""
    from statsmodels.tools.sm_exceptions import SingularMatrixWarning

    from robustid.robust.offline._results import RegressionData, reweighted_fit

    x = np.r_[np.zeros(5), np.ones(5)]
    data = RegressionData(x + np.arange(10.0), np.column_stack([np.ones(10), x, np.arange(10.0)]))
    inliers = np.arange(10) < 5  # x is 0 on these rows: collinear with nothing left
    res, caught = _warnings_of(reweighted_fit, data, inliers, "LTS")
    assert [(c[0], c[1][:49]) for c in caught] == [
        (UserWarning, "LTS: the reweighted fit's rows are rank deficient")]  # only ours
    assert not reweighted_fit(data, np.ones(10, bool), "LTS").rank < 3
    assert np.all(np.isfinite(res.params))
    u = np.repeat([1.0, -0.5, 0.8, -1.0, 0.2, 0.6], 67)[:400]
    y = 3.0 + lfilter([0.0, -0.3, 0.5], [1.0, -1.2, 0.36], u)
    y += 0.002 * np.random.default_rng(1).normal(size=400)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SingularMatrixWarning)
        initial_guess(u, y, 2, offset=True, random_state=0)


def _warnings_of(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` and every warning it issued (category, message, file)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = fn(*args, **kwargs)
    return value, [(w.category, str(w.message), w.filename) for w in caught]


def test_a_fallback_is_a_record_of_the_guess_and_one_warning():
    """A regression method that fails (LTS given a bad option) is a Fallback of the guess,
    whose label is derived from it, and one UserWarning at the caller's line; the quiet
    form that identify's stages call returns the same guess and warns nothing."""
    d = simulate(thesis_plant(), 600, epsilon=0.1, magnitude=1000.0, random_state=0)
    g, caught = _warnings_of(initial_guess, d.u, d.z, 3, "lts", random_state=0, n_starts=-1)
    failed = Fallback("regression", "lts", "mm", "failed: n_starts must be >= 1, got -1")
    assert g.fallbacks == (failed,) and (g.regression, g.iv) == ("mm", True)
    assert g.method == "mm+iv (lts failed: n_starts must be >= 1, got -1)"
    assert caught == [(UserWarning, "initial_guess: lts failed: n_starts must be >= 1, got "
                       "-1; used mm", __file__)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet, thin = _initial_guess(d.u, d.z, 3, "lts", random_state=0, n_starts=-1)
    assert quiet.fallbacks == g.fallbacks and thin is None
    np.testing.assert_array_equal(quiet.theta, g.theta)
    with pytest.raises(ValueError, match="stage must be one of"):
        Fallback("2SLS", "lts", "ls", "why")


def test_a_silent_fallback_is_in_the_label_only():
    """On the staircase record, order 3, the LTS fit is replaced by 2SLS on all screened
    rows (a consensus fallback): a record and a note of the label, no warning."""
    u, y = _staircase()
    g, caught = _warnings_of(initial_guess, u, y, 3, delay=2, offset=True, random_state=0)
    assert caught == []
    (f,) = g.fallbacks
    assert (f.stage, f.replaced, f.by) == ("candidates", "lts", "2SLS on the screened rows")
    assert (g.regression, g.iv) == ("ls", True)
    assert g.method == f"iv ({f.note})" and f.note.startswith("lts fit flagged ")


def test_a_thin_window_warns_its_excitation_once():
    """A window of one sine is not persistently exciting of order 4: initial_guess warns
    one ExcitationWarning; the quiet form returns the same message instead."""
    t = np.arange(400)
    u = np.sin(0.3 * t)
    y = lfilter([0.0, 1.0], [1.0, -0.5], u) + 0.01 * np.random.default_rng(0).normal(size=400)
    _, caught = _warnings_of(initial_guess, u, y, 2, random_state=0)
    thin = [c for c in caught if c[0] is ExcitationWarning]
    assert len(thin) == 1 and thin[0][2] == __file__
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, message = _initial_guess(u, y, 2, random_state=0)
    assert message == thin[0][1]


def test_lts_on_a_staircase_design_finds_nonsingular_subsets():
    u, y = _staircase()
    phi, target, _ = arx_regressors(u, y, 3, delay=2, intercept=True)
    res = LTS(target, phi).fit(random_state=0, n_starts=50, exhaustive=False)
    assert np.all(np.isfinite(res.params))


def test_near_collinear_inputs_fall_back_without_crashing():
    rng = np.random.default_rng(2)
    u1 = rng.normal(size=500)
    u = np.column_stack([u1, u1 + 1e-9 * rng.normal(size=500)])
    y = lfilter([0, 1.0], [1, -0.5], u1) + 0.05 * rng.normal(size=500)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        g = initial_guess(u, y, 1, random_state=0)
    assert np.all(np.isfinite(g.theta)) and np.array_equal(g.P0, g.P0.T)


def test_offset_makes_the_fit_shift_invariant():
    d = simulate(thesis_plant(), 1000, random_state=3)
    g0 = initial_guess(d.u, d.z, 3, offset=True, random_state=0)
    g1 = initial_guess(d.u + 5.0, d.z + 10.0, 3, offset=True, random_state=0)
    ref = np.r_[g0.a, g0.b]
    assert np.max(np.abs(np.r_[g1.a, g1.b] - ref)) <= 1e-3 * np.max(np.abs(ref))
    assert g1.outliers.sum() == g0.outliers.sum() <= 10
    big = initial_guess(d.u, d.z + 1e4, 3, offset=True, random_state=0)
    np.testing.assert_allclose(big.a, g0.a, rtol=1e-3, atol=1e-4)


def test_errors_a_user_understands():
    u, y = _staircase()
    with pytest.raises(ValueError, match="not persistently exciting of order 4 \\(order n = 2\\)"):
        initial_guess(np.full(534, 3.0), y, 2, offset=True)
    with pytest.raises(ValueError, match="order 12 needs at least 97 samples"):
        initial_guess(u[:60], y[:60], 12)
    assert minimum_samples(12, 48) == 97
    assert minimum_samples(3, 12) == 25


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dynamics_are_not_outliers_on_clean_simulated_plants(seed):
    u, y = _square(seed)
    g = initial_guess(u, y, 2, random_state=0)
    assert g.outliers.mean() <= 0.01  # measured: 0.00 / 0.05 / 0.05 %
    np.testing.assert_allclose(g.a, [-1.5, 0.7], atol=0.02)
    d = simulate(thesis_plant(), 2000, random_state=seed)
    assert initial_guess(d.u, d.z, 3, random_state=0).outliers.mean() <= 0.01  # 0.05/0/0.15 %


def _held_binary(seed: int, size: int = 400):
    """Order-2 plant around 5 driven by a binary input held 1–15 samples, output noise."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice([-1.0, 1.0], size), rng.integers(1, 16, size))[:size]
    y = 5.0 + lfilter([0.0, 0.1, 0.08], [1.0, -1.6, 0.8], u)
    return u, y + 0.01 * rng.normal(size=size)


def test_quantised_output_steps_are_not_outliers():
    """An A/D converter with a step of 0.1 output sd on a slow plant driven by a
    staircase: most one-step errors are exactly 0, their MAD scale was 0, and every change
    by one step was flagged (14-22 % of the samples); the scale is now floored at half the
    record's resolution."""
    from robustid import identify
    from robustid.robust.offline.screen import resolution

    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1, 1, size=6), 150)
    x = lfilter([0.0, 0.0, 0.03], [1.0, -0.97], u)
    step = 0.1 * x.std()
    y = np.round((20.0 + x + 0.01 * x.std() * rng.normal(size=u.size)) / step) * step
    assert resolution(y) == pytest.approx(step)
    for order in (1, 2):
        result = identify(u[:600], y[:600], order, delay=2, random_state=0)
        assert result.outliers.mean() <= 0.005
        assert result.compare(u[600:], y[600:]).fit > 90.0
    # spikes off the grid (3 %) do not hide the step
    z = y.copy()
    spikes = rng.choice(600, 18, replace=False)
    z[spikes] += 5.0 * x.std() * (1.0 + rng.uniform(size=18))
    assert resolution(z) == pytest.approx(step)
    result = identify(u[:600], z[:600], 1, delay=2, random_state=0)
    assert result.outliers[spikes].all()
    assert np.delete(result.outliers[:600], spikes).mean() <= 0.005


def test_a_sensor_dropout_is_flagged_not_withdrawn_as_a_transient():
    """A data link that reads 0 for 30 samples (about 5 output sd below the operating
    point, too long for the gross screen's window): the model cannot follow it even from
    the measured past, so the run stays flagged (it was withdrawn as an unmodelled
    transient and ruined the fit); a model that misfits everywhere still re-anchors."""
    from robustid import esr, identify
    from robustid.robust.offline import model_screen

    u, y = _held_binary(3)
    z = y.copy()
    z[100:130] = 0.0
    st = esr.Structure(2, offset=True)
    flags = model_screen(st, [-1.6, 0.8, 0.1, 0.08, 1.0], u, z)
    assert flags[100:130].all() and flags.sum() <= 32
    result = identify(u, z, 2, random_state=0)
    assert result.outliers[100:130].all() and result.outliers.sum() <= 32
    np.testing.assert_allclose(result.a, [-1.6, 0.8], atol=0.02)
    # no offset on data around 5: every one-step error is off by about the same bias
    misfit = model_screen(esr.Structure(2), [-1.5, 0.6, 0.1, 0.08], u, y)
    assert misfit.mean() < 0.05


@pytest.mark.parametrize(("name", "order", "delay"), [("dryer", 2, 3), ("heating_system", 3, 2)])
def test_daisy_records_clean_and_with_spikes(name, order, delay):
    u, y = _daisy(name)
    clean = initial_guess(u, y, order, delay=delay, offset=True, random_state=0)
    assert clean.outliers.mean() <= 0.02  # measured: 0 % on both
    rng = np.random.default_rng(0)
    for fraction in (0.15, 0.30):
        bad = rng.random(y.size) < fraction
        z = y.copy()
        z[bad] = y.mean() + rng.choice([-1.0, 1.0], bad.sum()) * 10.0 * y.std()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            g = initial_guess(u, z, order, delay=delay, offset=True, random_state=0)
        assert g.outliers[bad].mean() >= 0.95
        assert g.outliers[~bad].mean() <= 0.05
        # the steady-state gain B(1) / A(1) stays close to the clean fit's
        gain = np.sum(g.b) / (1 + np.sum(g.a))
        assert gain == pytest.approx(np.sum(clean.b) / (1 + np.sum(clean.a)), rel=0.15)
        # the same dynamics: the free-run responses to the input agree (order 3 on the
        # heating record is over-parametrised, its coefficients are not individually close)
        assert _agreement(g, clean, u, delay) > 90.0


@pytest.mark.parametrize("epsilon", [0.1, 0.4])
def test_thesis_one_sided_outliers_are_flagged(epsilon):
    d = simulate(thesis_plant(), 2000, epsilon=epsilon, magnitude=1000.0, random_state=1)
    g = initial_guess(d.u, d.z, 3, random_state=0)
    assert g.outliers[d.outliers].all() and g.outliers[~d.outliers].mean() < 0.01
    np.testing.assert_allclose(g.a, [-1.8, 1.3, -0.4], atol=0.06)
    assert g.method == "lts+iv"


def test_step_responses_are_the_flag_runs_at_input_steps_within_the_levels():
    """The pre-screen's runs that answer an input step are withdrawn; bursts away from
    the steps and values beyond the record's levels are not: a burst of 1000 right at a
    step stays an outlier."""
    from robustid import esr
    from robustid.robust.offline.start import _step_responses

    u = np.r_[np.zeros(100), np.ones(200), np.zeros(100)][:, None]
    y = np.r_[np.zeros(100), np.full(200, 5.0), np.zeros(100)]
    flags = np.zeros(400, dtype=bool)
    flags[101:110] = True  # the response to the first step
    flags[200:208] = True  # a burst between the steps
    flags[301:306] = True  # at the second step, but beyond the levels: a burst of 1000
    y[301:306] = 1000.0
    out = _step_responses(flags, u, y, esr.Structure(2))
    np.testing.assert_array_equal(np.flatnonzero(out), np.r_[101:110])


def test_a_shared_gross_screen_gives_the_same_start_and_is_checked():
    """initial_guess(gross=...) (identify shares its gross screen) equals computing it."""
    from robustid.robust.offline.arx import gross_screen

    data = simulate(thesis_plant(), 800, epsilon=0.15, magnitude=1000.0, random_state=3)
    gross = gross_screen(data.z, min(51, data.z.size // 5))
    own = initial_guess(data.u, data.z, 3, offset=True, random_state=0)
    shared = initial_guess(data.u, data.z, 3, offset=True, random_state=0, gross=gross)
    assert np.array_equal(shared.theta, own.theta)
    assert np.array_equal(shared.outliers, own.outliers)
    assert np.array_equal(shared.gross_outliers, own.gross_outliers)
    assert shared.gross_outliers is not gross  # the caller's mask is not handed back
    with pytest.raises(ValueError, match="gross must be a boolean mask of shape"):
        initial_guess(data.u, data.z, 3, random_state=0, gross=gross[:-1])
