"""Model validation (robustid.validation): simulation, prediction, fit, residuals, delay."""

from __future__ import annotations

from pathlib import Path

import control
import matplotlib
import numpy as np
import pytest
from scipy import stats
from scipy.linalg import block_diag
from statsmodels.tsa.ar_model import AutoReg
from statsmodels.tsa.stattools import acovf

import robustid
from robustid import esr, validation
from robustid.validation import (
    compare,
    estimate_delay,
    estimate_initial_state,
    fit_percent,
    predict,
    residuals,
    scan_delays,
    simulate,
)

matplotlib.use("Agg")


def difference_equation(a, b, c, delay, u, e=None, y_init=None):
    """y[k] = -Σ a_i y[k-i] + Σ_j Σ_i b_ji u_j[k-i-nk_j+1] + c + e[k] (u held before 0)."""
    a = np.asarray(a, float)
    b = np.atleast_2d(np.asarray(b, float))
    u = np.asarray(u, float).reshape(len(u), -1)
    N, n = u.shape[0], a.size
    y = np.zeros(N) if y_init is None else np.array(y_init, float)
    e = np.zeros(N) if e is None else e
    for k in range(n, N):
        acc = c + e[k]
        for i in range(1, n + 1):
            acc -= a[i - 1] * y[k - i]
            for j, d in enumerate(delay):
                acc += b[j, i - 1] * u[max(k - i - d + 1, 0), j]
        y[k] = acc
    return y


A2, B2 = [-1.5, 0.7], [1.0, 0.5]


def test_fit_percent_matlab_formula_and_nan():
    rng = np.random.default_rng(0)
    y = rng.normal(size=100)
    y_hat = y + 0.3 * rng.normal(size=100)
    expected = 100 * (1 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean()))
    assert fit_percent(y, y_hat) == pytest.approx(expected, abs=1e-12)
    assert fit_percent(y, y) == 100.0
    assert fit_percent(y, np.full(100, y.mean())) == pytest.approx(0.0, abs=1e-12)
    # NaN in either leaves the sample out
    y2, yh2 = y.copy(), y_hat.copy()
    y2[5], yh2[17] = np.nan, np.nan
    keep = np.ones(100, bool)
    keep[[5, 17]] = False
    assert fit_percent(y2, yh2) == pytest.approx(fit_percent(y[keep], y_hat[keep]))
    # per column
    both = fit_percent(np.column_stack([y, y]), np.column_stack([y_hat, y]))
    np.testing.assert_allclose(both, [expected, 100.0])
    assert np.isnan(fit_percent(np.ones(5), np.ones(5)))
    assert fit_percent(y, np.full(100, np.inf)) == -np.inf
    assert robustid.fit_percent is fit_percent


def _control_fit(G, u, y):
    """fit % of the free run of ``G`` (control) with a least-squares initial state.

    Independent of robustid.validation: python-control's own state-space realisation
    (delays as states, MATLAB's convention), inputs zero before the record.
    """
    sys = control.ss(G)
    t = np.arange(y.size) * sys.dt
    U = np.atleast_2d(np.asarray(u, float).T)
    base = np.reshape(control.forced_response(sys, T=t, U=U).outputs, -1)
    nx = sys.nstates
    free = np.column_stack(
        [np.reshape(control.initial_response(sys, T=t, X0=x).outputs, -1) for x in np.eye(nx)]
    )
    x0 = np.linalg.lstsq(free, y - base, rcond=None)[0]
    y_hat = base + free @ x0
    return 100 * (1 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean()))


@pytest.mark.parametrize(("delay", "at_rest"), [(1, True), (3, True), (3, False), (8, False)])
def test_compare_fit_equals_control_forced_response(delay, at_rest):
    """Also when the record starts in motion: the inputs from before it that the first
    outputs still feel through the delay are fitted with the initial state, as the
    delay states of control's (and MATLAB's) realisation are."""
    rng = np.random.default_rng(delay)
    s = esr.Structure(2, delay=delay)
    N = 300
    u = np.sign(rng.normal(size=N + 20))
    if at_rest:
        u[:30] = 0.0
    y_init = np.r_[3.0, 2.0, np.zeros(N + 18)]  # a non-zero initial condition
    y = difference_equation(A2, B2, 0.0, s.delay, u, y_init=y_init) + 0.3 * rng.normal(size=N + 20)
    u, y = u[20:], y[20:]  # the record starts 20 samples into the experiment
    theta = np.r_[-1.45, 0.68, 1.05, 0.45]  # a slightly wrong model
    res = compare(s, theta, u, y)
    ref = _control_fit(s.tf(theta[:2], theta[2:]), u, y)
    assert res.fit == pytest.approx(ref, abs=0.1)
    assert 50 < res.fit < 99


def test_compare_with_offset_and_two_inputs_equals_control():
    """Offset c == a constant second input with numerator [c, 0] (control has no offset)."""
    rng = np.random.default_rng(7)
    N = 400
    s = esr.Structure(2, dim_u=2, delay=[2, 4], offset=True)
    u = np.column_stack([rng.normal(size=N), np.sign(rng.normal(size=N))])
    u[:8] = 0.0
    b = np.array([[1.0, 0.5], [-0.3, 0.8]])
    c = 2.5
    y = difference_equation(A2, b, c, s.delay, u, y_init=np.full(N, 12.0))
    y += 0.2 * rng.normal(size=N)
    theta = np.r_[A2, b.ravel(), c]
    res = compare(s, theta, u, y)
    # control converts only SISO systems without slycot: stack the channels' realisations
    channels = [
        control.ss(control.tf(b[0], [1, *A2, 0], 1.0)),
        control.ss(control.tf(b[1], [1, *A2, 0, 0, 0], 1.0)),
        control.ss(control.tf([c, 0.0], [1, *A2], 1.0)),
    ]
    G = control.ss(
        block_diag(*[ch.A for ch in channels]),
        block_diag(*[ch.B for ch in channels]),
        np.hstack([ch.C for ch in channels]),
        np.zeros((1, 3)),
        1.0,
    )
    ref = _control_fit(G, np.column_stack([u, np.ones(N)]), y)
    assert res.fit == pytest.approx(ref, abs=0.1)
    assert res.fit > 90
    # the settled level is the operating point
    y_sim = simulate(s, theta, np.zeros((N, 2)), x0=res.x0)
    assert y_sim[-1] == pytest.approx(s.dc_offset(A2, c), rel=1e-6)


@pytest.mark.parametrize("scale", [1e-30, 1e30])
@pytest.mark.parametrize("horizon", [None, 1, 3])
@pytest.mark.parametrize("offset", ["model", "estimate"])
def test_compare_is_scale_equivariant(scale, horizon, offset):
    """The fit of ``scale · y`` by the model with ``scale · b`` and ``scale · c`` is the
    same: the least-squares initial condition mixes initial states, past inputs and (with
    ``offset="estimate"``) the constant (other units), and its columns are responses, not
    differences from a large base output."""
    rng = np.random.default_rng(11)
    s = esr.Structure(2, delay=3, offset=True)
    theta = np.r_[-1.45, 0.68, 1.05, 0.45, 2.0]
    u = rng.normal(size=200)
    y = simulate(s, np.r_[A2, B2, 2.0], u, x0=[1.0, 30.0]) + 0.2 * rng.normal(size=200)
    ref = compare(s, theta, u, y, horizon=horizon, offset=offset).fit
    scaled = np.r_[theta[:2], scale * theta[2:]]
    fit = compare(s, scaled, u, scale * y, horizon=horizon, offset=offset).fit
    assert fit == pytest.approx(ref, abs=1e-6)


def test_estimate_initial_state_recovers_x0_exactly():
    rng = np.random.default_rng(3)
    s = esr.Structure(3, dim_u=2, delay=[1, 3], offset=True)
    theta = np.r_[-1.8, 1.3, -0.4, 1.0, 0.2, 0.1, 0.0, 0.5, -0.2, 0.05]
    u = rng.normal(size=(200, 2))
    x0 = np.array([0.3, -2.0, 4.0])
    y = simulate(s, theta, u, x0=x0)
    np.testing.assert_allclose(estimate_initial_state(s, theta, u, y), x0, atol=1e-8)
    y[[5, 50, 51]] = np.nan  # missing samples are left out of the fit
    np.testing.assert_allclose(estimate_initial_state(s, theta, u, y), x0, atol=1e-8)
    res = compare(s, theta, u, y)
    assert res.fit == pytest.approx(100.0, abs=1e-6)
    # the prediction error of the ARX predictor with the true x0 is zero as well
    y_pred = predict(s, theta, u, y, x0="estimate")
    assert np.nanmax(np.abs(y_pred - y)[:4]) < 1e-8


def test_simulate_offset_and_delay():
    s = esr.Structure(1, delay=3, offset=True)
    u = np.r_[0.0, 1.0, np.zeros(6)]
    y = simulate(s, [-0.5, 2.0, 1.0], u, x0=[2.0])  # at rest at c / A(1) = 2
    np.testing.assert_allclose(y, [2, 2, 2, 2, 4, 3, 2.5, 2.25])
    np.testing.assert_allclose(y, difference_equation([-0.5], [2.0], 1.0, (3,), u, y_init=y))


def test_predict_one_step_is_the_arx_difference_equation():
    rng = np.random.default_rng(4)
    N = 200
    s = esr.Structure(2, dim_u=2, delay=[2, 3], offset=True)
    b = np.array([[1.0, 0.5], [0.3, -0.2]])
    c = 0.7
    u = rng.normal(size=(N, 2))
    y = rng.normal(size=N) * 3.0  # any data: the predictor is an algebraic identity
    theta = np.r_[A2, b.ravel(), c]
    y_hat = predict(s, theta, u, y)
    direct = np.full(N, np.nan)
    for k in range(2, N):
        acc = c - A2[0] * y[k - 1] - A2[1] * y[k - 2]
        for j, d in enumerate(s.delay):
            for i in (1, 2):
                acc += b[j, i - 1] * u[max(k - i - d + 1, 0), j]
        direct[k] = acc
    np.testing.assert_allclose(y_hat[2:], direct[2:], rtol=1e-12, atol=1e-12)
    # K = θa is the same predictor in innovations form
    K = s.from_public(theta)[:2]
    np.testing.assert_allclose(predict(s, theta, u, y, K=K), y_hat, atol=1e-12)


def test_predict_two_steps_direct_and_missing_samples():
    rng = np.random.default_rng(5)
    N = 120
    s = esr.Structure(2)
    u = rng.normal(size=N)
    y = rng.normal(size=N)
    theta = np.r_[A2, B2]
    one = predict(s, theta, u, y)
    two = predict(s, theta, u, y, horizon=2)
    # ŷ[k+2|k] = -a1 ŷ[k+1|k] - a2 y[k] + b1 u[k+1] + b2 u[k]
    direct = -A2[0] * one[1:-1] - A2[1] * y[:-2] + B2[0] * u[1:-1] + B2[1] * u[:-2]
    np.testing.assert_allclose(two[2:], direct, atol=1e-12)
    # missing samples: open loop through them, the difference equation again n later
    y_gap = y.copy()
    y_gap[50:53] = np.nan
    gap = predict(s, theta, u, y_gap)
    assert np.all(np.isfinite(gap))
    np.testing.assert_allclose(gap[:51], one[:51], atol=1e-12)
    np.testing.assert_allclose(gap[55:], one[55:], atol=1e-12)
    assert not np.allclose(gap[51:55], one[51:55])


def test_predict_large_horizon_equals_simulate():
    rng = np.random.default_rng(6)
    N = 150
    s = esr.Structure(3, delay=2, offset=True)
    theta = np.r_[-1.8, 1.3, -0.4, 1.0, 0.5, 0.2, 0.3]
    u = rng.normal(size=N)
    y = simulate(s, theta, u) + rng.normal(size=N)
    x0 = [1.0, 2.0, 3.0]
    sim = simulate(s, theta, u, x0=x0)
    for h in (N, 10 * N, np.inf, None):
        np.testing.assert_allclose(predict(s, theta, u, y, horizon=h, x0=x0), sim, atol=1e-10)
    # a long finite horizon converges to the free run (stable model)
    np.testing.assert_allclose(
        predict(s, theta, u, y, horizon=100, x0=x0)[100:], sim[100:], atol=1e-6
    )
    # an innovations gain of 0 is the output-error predictor: the free run
    np.testing.assert_allclose(predict(s, theta, u, y, K=np.zeros(3), x0=x0), sim, atol=1e-12)


def _arx_data(N, rng, sigma=0.2):
    u = np.sign(rng.normal(size=N))
    e = sigma * rng.normal(size=N)
    y = difference_equation(A2, B2, 0.0, (1,), u, e=e)
    return u, y


def _ls_arx(u, y, n):
    phi, target, _ = robustid.arx_regressors(u, y, n)
    p = np.linalg.lstsq(phi, target, rcond=None)[0]
    return np.r_[-p[:n], p[n:]]


def test_residuals_whiteness_true_model_passes_wrong_order_fails():
    rng = np.random.default_rng(8)
    u, y = _arx_data(1000, rng)
    good = residuals(esr.Structure(2), np.r_[A2, B2], u, y)
    assert good.white and good.white_pvalue > 0.01
    assert good.independent.all()
    assert good.nobs == 1000
    assert good.acf[0] == 1.0 and good.acf.shape == (26,) and good.ccf.shape == (1, 51)
    # Šidák: 25 lags inside ±bound together with probability 99 %
    per_lag = 1 - 0.99 ** (1 / 25)
    assert good.bound == pytest.approx(stats.norm.isf(per_lag / 2) / np.sqrt(1000))
    bad = residuals(esr.Structure(1), _ls_arx(u, y, 1), u, y)
    assert not bad.white and bad.white_pvalue < 1e-6
    assert bad.n_outside > 0
    assert "NOT white" in bad.summary()


def test_residuals_correlations_match_statsmodels():
    rng = np.random.default_rng(9)
    N = 500
    u = np.zeros(N)
    for k in range(1, N):  # a coloured input: prewhitened by an AR model
        u[k] = 0.8 * u[k - 1] + rng.normal()
    y = difference_equation(A2, B2, 0.0, (1,), u, e=0.2 * rng.normal(size=N))
    y[[20, 21, 300]] = np.nan
    flags = np.zeros(N, bool)
    flags[[100, 400]] = True
    res = residuals(esr.Structure(2), np.r_[A2, B2], u, y, outliers=flags, max_lag=10)
    e = res.resid
    assert np.isnan(e[[20, 21, 300, 100, 400]]).all()
    assert res.nobs == 495
    r = acovf(e, adjusted=True, demean=False, missing="conservative", nlag=10)
    np.testing.assert_allclose(res.acf, r / r[0], atol=1e-12)
    # the whiteness statistic: the largest |acf| over lags 1..10, Šidák p-value
    stat = np.sqrt(495) * np.max(np.abs(res.acf[1:]))
    assert res.white_stat == pytest.approx(stat)
    assert res.white_pvalue == pytest.approx(1 - (1 - 2 * stats.norm.sf(stat)) ** 10)
    # the input prewhitened by its least-squares AR(p) (statsmodels' AutoReg), p by AIC
    p = int(res.prewhiten_order[0])
    assert p >= 1
    uc = u - u.mean()
    ar = AutoReg(uc, p, trend="n").fit()
    v = np.r_[np.full(p, np.nan), ar.resid]
    ok = np.isfinite(e)
    for tau_ in (-3, 0, 2):
        i = tau_ + 10
        if tau_ >= 0:
            prod, both = e[tau_:] * v[: N - tau_], ok[tau_:] & np.isfinite(v[: N - tau_])
        else:
            prod, both = e[:tau_] * v[-tau_:], ok[:tau_] & np.isfinite(v[-tau_:])
        expected = np.nansum(prod) / both.sum() / np.sqrt(r[0] * np.nanmean(v**2))
        assert res.ccf[0, i] == pytest.approx(expected)


def _staircase(N, rng, hold=40):
    """A slow staircase input (as the DaISy heating record's): a new level every ``hold``."""
    return np.repeat(rng.normal(size=N // hold + 1), hold)[:N]


def _coloured(N, rng, pole=0.9, sigma=0.1):
    e = np.zeros(N)
    w = sigma * rng.normal(size=N)
    for k in range(1, N):
        e[k] = pole * e[k - 1] + w[k]
    return e


def test_residuals_verdict_is_the_band_drawn():
    # A staircase input and coloured noise independent of it: the raw cross-correlations
    # are large at many lags (the old per-lag ±z/sqrt(N) bounds had 15-25 lags "outside"
    # while the joint test said "independent", as on the DaISy heating record).
    rng = np.random.default_rng(21)
    N = 400
    cases = []
    for _ in range(3):
        u = _staircase(N, rng, hold=10)
        y = difference_equation(A2, B2, 0.0, (1,), u, e=_coloured(N, rng))  # AR(1) eq. error
        cases.append(residuals(esr.Structure(2), np.r_[A2, B2], u, y))  # true model
        cases.append(residuals(esr.Structure(2), np.r_[A2, 1.0, 0.0], u, y))  # b2 missed
    for res in cases:
        fig = res.plot()
        axes = fig.axes
        for ax, band, passed, values in zip(
            axes,
            [res.bound, res.xcorr_bound],
            [res.white, bool(res.independent[0])],
            [res.acf[1:], res.ccf[0]],
            strict=True,
        ):
            patch = ax.patches[0]
            corners = patch.get_transform().transform(patch.get_path().vertices)
            ys = ax.transData.inverted().transform(corners)[:, 1]
            assert (ys.min(), ys.max()) == pytest.approx((-band, band))  # the test's band
            assert passed == bool(np.all(np.abs(values) <= band))  # verdict = stems inside
            assert ("passed" if passed else "FAILED") in ax.get_title()
        matplotlib.pyplot.close(fig)
        assert res.white == (res.n_outside == 0) and res.white == (res.white_pvalue > res.alpha)
        assert res.independent[0] == (res.independence_pvalue[0] > res.alpha)
    true_model, missed = cases[0::2], cases[1::2]
    assert all(r.independent[0] for r in true_model)  # independent noise: no dependence
    assert not any(r.white for r in true_model)  # the AR(1) noise is not white
    assert not any(r.independent[0] for r in missed)  # a missed input term is found


def test_residuals_independence_level_with_a_coloured_input():
    # Under independence the test rejects at about its level alpha whatever the colour of
    # the input and of the residuals (prewhitened input, simultaneous band).
    rng = np.random.default_rng(22)
    N, alpha, runs = 300, 0.05, 60
    rejected = 0
    for _ in range(runs):
        u = _staircase(N, rng, hold=25)
        y = difference_equation(A2, B2, 0.0, (1,), u, e=_coloured(N, rng))
        res = residuals(esr.Structure(2), np.r_[A2, B2], u, y, alpha=alpha, max_lag=15)
        rejected += not res.independent[0]
    assert rejected <= 8  # binomial(60, 0.05): P(> 8) < 1 %


def test_residuals_flagged_outliers_are_left_out():
    rng = np.random.default_rng(10)
    u, y = _arx_data(800, rng)
    spikes = rng.choice(800, 40, replace=False)
    y[spikes] += 30.0
    theta = np.r_[A2, B2]
    flagged = np.zeros(800, bool)
    flagged[spikes] = True
    clean = residuals(esr.Structure(2), theta, u, y, outliers=flagged)
    assert clean.nobs == 760 and clean.white
    assert np.nanmax(np.abs(clean.resid)) < 1.5


def test_estimate_delay_rejects_10_percent_outliers():
    rng = np.random.default_rng(11)
    N = 500
    u = np.sign(rng.normal(size=N))
    for true in (1, 2, 3, 4):
        y = difference_equation(A2, B2, 1.0, (true,), u, e=0.05 * rng.normal(size=N))
        y[rng.choice(N, N // 10, replace=False)] += 25.0 * rng.choice([-1, 1], N // 10)
        found, loss = scan_delays(u, y, max_delay=8)
        assert found == true
        assert loss.shape == (9,) and np.argmin(loss) == true  # entry d: delay d


def test_estimate_delay_two_inputs():
    rng = np.random.default_rng(12)
    N = 600
    u = np.sign(rng.normal(size=(N, 2)))
    b = np.array([[1.0, 0.5], [-0.8, 0.4]])
    y = difference_equation(A2, b, 0.0, (2, 4), u, e=0.05 * rng.normal(size=N))
    y[rng.choice(N, 60, replace=False)] += 20.0
    found, loss = scan_delays(u, y, max_delay=6)
    assert found == (2, 4)
    assert loss.shape == (2, 7)


def test_plots_return_figures():
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(13)
    u, y = _arx_data(300, rng)
    s, theta = esr.Structure(2), np.r_[A2, B2]
    res = compare(s, theta, u, y, plot=True)
    assert res.plot().axes
    fig, ax = plt.subplots()
    assert compare(s, theta, u, y, ax=ax).plot(ax) is fig
    ra = residuals(esr.Structure(2, dim_u=2), np.r_[A2, B2, 0.1, 0.0], np.c_[u, u[::-1]], y)
    f = ra.plot()
    assert len(f.axes) == 3
    assert ra.plot(fig=plt.figure()).axes
    assert "CompareResult(fit=" in repr(res) and "ResidualAnalysis(" in repr(ra)
    plt.close("all")


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda s, u, y: simulate("s", [0.1, 1.0], u), TypeError, "structure"),
        (
            lambda s, u, y: simulate(s, [0.1, 1.0, 2.0], u),
            ValueError,
            r"theta must have shape \(2,\)",
        ),
        (lambda s, u, y: simulate(s, [0.1, np.nan], u), ValueError, "theta must be finite"),
        (
            lambda s, u, y: simulate(s, [0.1, 1.0], np.ones((5, 2))),
            ValueError,
            r"u must have shape",
        ),
        (
            lambda s, u, y: simulate(s, [0.1, 1.0], np.r_[u[:-1], np.nan]),
            ValueError,
            "u must be finite",
        ),
        (
            lambda s, u, y: simulate(s, [0.1, 1.0], u, x0=[1, 2]),
            ValueError,
            r"x0 must have shape \(1,\)",
        ),
        (lambda s, u, y: simulate(s, [0.1, 1.0], u, x0="estimate"), ValueError, "needs the output"),
        (
            lambda s, u, y: predict(s, [0.1, 1.0], u, y[:-1]),
            ValueError,
            r"y must have shape \(10,\)",
        ),
        (lambda s, u, y: predict(s, [0.1, 1.0], u, y, horizon=0), ValueError, "horizon"),
        (lambda s, u, y: predict(s, [0.1, 1.0], u, y, horizon=1.5), TypeError, "horizon"),
        (lambda s, u, y: predict(s, [0.1, 1.0], u, y, K=[1, 2]), ValueError, r"K must have shape"),
        (lambda s, u, y: residuals(s, [0.1, 1.0], u, y, outliers=[0] * 10), TypeError, "outliers"),
        (lambda s, u, y: residuals(s, [0.1, 1.0], u, y, max_lag=9), ValueError, "max_lag"),
        (lambda s, u, y: residuals(s, [0.1, 1.0], u, y, alpha=1.5), ValueError, "alpha"),
        (lambda s, u, y: fit_percent(y, y[:-1]), ValueError, "y_hat"),
        (lambda s, u, y: estimate_delay(u, y, max_delay=0), ValueError, "max_delay"),
        (lambda s, u, y: estimate_delay(u, y, max_delay=2, order=1), ValueError, "need at least"),
        (lambda s, u, y: estimate_delay(u, y, method="ols"), ValueError, "method"),
        # a fit of too few, no or constant measured samples (100 %, NaN and NaN before)
        (lambda s, u, y: compare(s, [0.1, 1.0], u[:3], y[:3]), ValueError, "3 measured"),
        (lambda s, u, y: compare(s, [0.1, 1.0], u, y * np.nan), ValueError, "0 measured"),
        (lambda s, u, y: compare(s, [0.1, 1.0], u, 0 * y + 2), ValueError, "y is constant"),
        # complex data lost their imaginary part with a ComplexWarning; text was read
        (lambda s, u, y: compare(s, [0.1, 1.0], u + 1j, y), TypeError, "u must be real"),
        (lambda s, u, y: fit_percent(y.astype(str), y), TypeError, "y must be a numeric"),
        (lambda s, u, y: estimate_delay(u + 1j, y), TypeError, "u must be real"),
        # the operating point: the choices are listed
        (
            lambda s, u, y: compare(s, [0.1, 1.0], u, y, offset="mean"),
            ValueError,
            "offset must be one of 'model', 'estimate', 'none', got 'mean'",
        ),
        (lambda s, u, y: predict(s, [0.1, 1.0], u, y, offset=None), ValueError, "'none'"),
        (lambda s, u, y: residuals(s, [0.1, 1.0], u, y, offset=1), ValueError, "'estimate'"),
        (
            lambda s, u, y: estimate_initial_state(s, [0.1, 1.0], u, y, offset="e"),
            ValueError,
            "offset must be one of",
        ),
        (
            lambda s, u, y: robustid.Model(s, [0.1, 1.0]).compare(u, y, offset="raw"),
            ValueError,
            "'model', 'estimate', 'none'",
        ),
        (lambda s, u, y: validation.detrend(y, type="mean"), ValueError, "'linear', 'constant'"),
        (lambda s, u, y: validation.detrend(np.ones((2, 2, 2))), ValueError, r"\(N, m\)"),
        (lambda s, u, y: validation.detrend(["a", "b"]), TypeError, "data must be"),
    ],
)
def test_bad_input_names_the_argument(call, exc, match):
    s = esr.Structure(1)
    u = np.arange(10.0)
    y = np.arange(10.0) ** 0.5
    with pytest.raises(exc, match=match):
        call(s, u, y)


def test_module_exports():
    assert robustid.validation is validation
    assert robustid.estimate_delay is estimate_delay
    assert robustid.detrend is validation.detrend


def test_estimate_delay_constant_input_fails_clearly():
    y = np.random.default_rng(14).normal(size=200)
    with pytest.raises(ValueError, match="failed for every delay"):
        estimate_delay(np.ones(200), y, max_delay=3)


# ------------------------------------------------------------- operating points (offset=)
def _other_levels(s, theta, N=300, seed=21, du=2.0, dy=5.0, noise=0.0):
    """Data of the model at other levels: ``y = G (u + du) + dy`` (x0 from rest)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=N)
    y = simulate(s, theta, u + du, x0=[1.0, -3.0]) + dy + noise * rng.normal(size=N)
    return u, y


def test_offset_estimate_fits_the_records_operating_point():
    """The fitted constant takes up the output's level and, through the DC gain, the
    input's: c' = c + A(1) dy + B(1) du, and the fit is exact; the model's own c misses."""
    s = esr.Structure(2, delay=3, offset=True)
    theta = np.r_[A2, B2, 0.3]
    u, y = _other_levels(s, theta)
    A1, B1 = 1 + sum(A2), sum(B2)
    res = compare(s, theta, u, y, offset="estimate")
    assert res.fit == pytest.approx(100.0, abs=1e-8)
    assert res.c == pytest.approx(0.3 + A1 * 5.0 + B1 * 2.0, rel=1e-9)
    model = compare(s, theta, u, y, offset="model")
    assert model.c == 0.3 and model.fit < 50.0
    assert compare(s, theta, u, y).fit == model.fit  # the functional default: the model
    # Model's default is the record's own operating point
    m = robustid.Model(s, theta)
    assert m.compare(u, y).fit == pytest.approx(100.0, abs=1e-8)
    assert m.compare(u, y, offset="model").fit == pytest.approx(model.fit, abs=1e-9)


def test_offset_estimate_for_a_model_without_offset_and_none_drops_c():
    s0 = esr.Structure(2, delay=2)
    u, y = _other_levels(s0, np.r_[A2, B2])
    m0 = robustid.Model(s0, np.r_[A2, B2])
    assert m0.compare(u, y).fit == pytest.approx(100.0, abs=1e-8)
    assert m0.compare(u, y, offset="none").fit == m0.compare(u, y, offset="model").fit < 60
    # data in deviations: "none" is exact for a model with an offset, "model" is not
    s1 = esr.Structure(2, delay=2, offset=True)
    m1 = robustid.Model(s1, np.r_[A2, B2, 4.0])
    u, y = _other_levels(s1, np.r_[A2, B2, 0.0], du=0.0, dy=0.0)
    none = m1.compare(u, y, offset="none")
    assert none.fit == pytest.approx(100.0, abs=1e-8) and none.c == 0.0
    assert m1.compare(u, y, offset="model").fit < 60


@pytest.mark.parametrize("horizon", [1, 4])
def test_offset_estimate_in_predict_and_residuals(horizon):
    """ARX data at another operating point: with the constant fitted the prediction is
    exact (also with a given x0: the constant alone is fitted) and the residuals have no
    mean; with the model's constant they carry the level as a bias."""
    s = esr.Structure(2, delay=2, offset=True)
    theta = np.r_[A2, B2, 0.5]
    rng = np.random.default_rng(5)
    u = rng.normal(size=400)
    y = difference_equation(A2, B2, 0.5 + 2.0, [2], u, y_init=np.r_[3.0, 4.0, np.zeros(398)])
    m = robustid.Model(s, theta)
    exact = m.predict(u, y, horizon=horizon)
    np.testing.assert_allclose(exact[horizon + 2:], y[horizon + 2:], atol=1e-8)
    biased = m.predict(u, y, horizon=horizon, offset="model")
    assert np.abs(biased - y)[50:].min() > 1.0
    # x0 = 0 given: the constant alone is fitted (the first samples' transient pulls it a
    # little), the level is taken up
    given = predict(s, theta, u, y, horizon=horizon, x0=None, offset="estimate")
    assert np.abs(given - y)[50:].max() < 0.05
    y_noisy = y + 0.1 * rng.normal(size=400)
    fitted = m.residuals(u, y_noisy).resid
    kept = m.residuals(u, y_noisy, offset="model").resid
    assert abs(np.nanmean(fitted)) < 0.02 < 1.0 < abs(np.nanmean(kept))


def test_offset_estimate_per_stretch_of_a_record_with_input_gaps():
    """Each stretch between input gaps is its own experiment with its own level."""
    s = esr.Structure(2, delay=2, offset=True)
    theta = np.r_[A2, B2, 0.3]
    u1, y1 = _other_levels(s, theta, N=150, seed=1, du=1.0, dy=2.0)
    u2, y2 = _other_levels(s, theta, N=150, seed=2, du=-3.0, dy=7.0)
    u = np.r_[u1, np.full(10, np.nan), u2]
    y = np.r_[y1, np.full(10, np.nan), y2]
    m = robustid.Model(s, theta)
    res = m.compare(u, y)
    assert res.fit == pytest.approx(100.0, abs=1e-8)
    assert res.c == pytest.approx(0.3 + 0.2 * 2.0 + 1.5 * 1.0, rel=1e-9)
    assert m.compare(u, y, offset="model").fit < 90


def test_detrend_matches_scipy_and_keeps_pandas_and_missing_samples():
    import pandas as pd
    from scipy import signal

    rng = np.random.default_rng(3)
    x = rng.normal(size=(60, 2)) + np.c_[0.1 * np.arange(60), np.full(60, 5.0)]
    for kind in ("linear", "constant"):
        np.testing.assert_allclose(
            validation.detrend(x, type=kind), signal.detrend(x, axis=0, type=kind), atol=1e-12
        )
        np.testing.assert_allclose(
            validation.detrend(x[:, 0], type=kind), signal.detrend(x[:, 0], type=kind),
            atol=1e-12,
        )
    index = pd.to_timedelta(2.0 * np.arange(60), unit="s")
    df = pd.DataFrame(x, columns=["u", "y"], index=index)
    out = validation.detrend(df)
    assert isinstance(out, pd.DataFrame) and list(out.columns) == ["u", "y"]
    assert out.index.equals(index)
    np.testing.assert_allclose(out.to_numpy(), signal.detrend(x, axis=0), atol=1e-12)
    series = validation.detrend(df["y"], type="constant")
    assert isinstance(series, pd.Series) and series.name == "y"
    # a gap in the time index: the line is fitted against time, not the row number
    line = pd.Series(3.0 + 0.5 * np.r_[0:20, 40:60], index=np.r_[0:20, 40:60].astype(float))
    np.testing.assert_allclose(validation.detrend(line).to_numpy(), 0.0, atol=1e-12)
    # NaN stays missing and is left out of the fit
    z = x[:, 0].copy()
    z[[4, 30]] = np.nan
    d = validation.detrend(z)
    assert np.isnan(d[[4, 30]]).all()
    keep = np.isfinite(z)
    t = np.arange(60.0)[keep]
    np.testing.assert_allclose(d[keep], z[keep] - np.polyval(np.polyfit(t, z[keep], 1), t),
                               atol=1e-12)


# ------------------------------------------------------------------------ real records
DAISY = next(
    (p / "shared/data/daisy" for p in Path(__file__).resolve().parents[2:]
     if (p / "shared/data/daisy").is_dir()),
    Path(__file__).resolve().parents[2] / "shared/data/daisy",
)


@pytest.mark.skipif(not (DAISY / "dryer.dat").is_file(), reason=f"no DaISy data at {DAISY}")
def test_dryer_raw_validation_with_estimated_offset_scores_the_protocol():
    """Dryer, order 2, delay 3, fitted on the raw estimation part: compare on the raw
    validation part with offset="estimate" is within a point of the protocol's score
    (../shared/data/daisy/README.md: dynamics only, each part mean-removed)."""
    est, val = robustid.load_daisy(DAISY / "dryer.dat").split(2 / 3)
    model = robustid.identify(est.u, est.y, 2, delay=3, random_state=0)
    dyn = esr.Structure(2, delay=3)
    protocol = compare(dyn, model.params[: dyn.n_theta], val.u - val.u.mean(),
                       val.y - val.y.mean()).fit
    fit = model.compare(val.u, val.y, offset="estimate").fit
    assert protocol > 85.0
    assert abs(fit - protocol) < 1.0
    assert model.compare(val.u, val.y, offset="model").fit < protocol - 3.0


def test_estimate_delay_return_loss_is_deprecated_and_scan_delays_agrees():
    rng = np.random.default_rng(13)
    u = np.sign(rng.normal(size=400))
    y = difference_equation(A2, B2, 1.0, (2,), u, e=0.05 * rng.normal(size=400))
    scan = scan_delays(u, y, max_delay=5)
    assert isinstance(estimate_delay(u, y, max_delay=5), int)
    assert estimate_delay(u, y, max_delay=5) == scan.delay == 2
    with pytest.warns(FutureWarning, match="scan_delays"):
        found, loss = estimate_delay(u, y, max_delay=5, return_loss=True)
    assert found == scan.delay
    np.testing.assert_array_equal(loss, scan.loss)


def test_delay_scan_returns_its_trial_fits_notes_and_the_public_forms_warn_them_once():
    """On a staircase input (six levels of 67 samples) order 6 leaves LMS reweightings on
    collinear rows: the quiet form returns the message and warns nothing; estimate_delay
    and scan_delays issue it once, as the UserWarning reweighted_fit would, at the
    caller's line, with the same delay and losses."""
    import warnings

    from scipy.signal import lfilter

    from robustid.validation._delay import _scan_delays

    u = np.repeat([1.0, -0.5, 0.8, -1.0, 0.2, 0.6], 67)[:400]
    y = 3.0 + lfilter([0.0, -0.3, 0.5], [1.0, -1.2, 0.36], u)
    y += 0.002 * np.random.default_rng(1).normal(size=400)
    options = dict(order=6, max_delay=4, method="lms")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet, notes = _scan_delays(u, y, **options)
    assert [note[:49] for note in notes] == ["LMS: the reweighted fit's rows are rank deficient"]
    for public in (estimate_delay, scan_delays):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            found = public(u, y, **options)
        assert [(w.category, str(w.message), w.filename) for w in caught] == [
            (UserWarning, notes[0], __file__)]
        assert getattr(found, "delay", found) == quiet.delay
    np.testing.assert_array_equal(found.loss, quiet.loss)
