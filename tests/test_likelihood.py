"""The maximum-likelihood refinement (spec §9) against independent facts.

* the compiled sensitivities against finite differences of the same pass;
* the likelihood with gaps against a time-varying Kalman filter written plainly in numpy;
* ARX data: the estimate is the least-squares ARX fit and ``K ≈ θa``;
* output-error data: unbiased (where least-squares ARX is not) and ``K ≈ 0``;
* standard errors against the Monte-Carlo spread;
* several inputs, delays and an offset; the Huber bound; bad input and non-convergence.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
from _helpers import periodic_record

import robustid
from robustid import ConvergenceWarning, MLResult, loglike, refine
from robustid.identification._stages import iv_start as _start
from robustid.likelihood import _Problem, _samples
from robustid.model.esr import Structure

A2 = np.array([-1.5, 0.7])
B2 = np.array([1.0, 0.5])


def simulate_de(st, a, b, c, u, e_eq, v_out):
    """``A(q) x = Σ B_j(q) ũ_j + c + e_eq``, ``y = x + v_out`` (spec §8), from rest."""
    n, N = st.order, len(e_eq)
    b = st.as_b(b)
    ur = st.regressors(u)
    x = np.zeros(N)
    for k in range(n, N):
        x[k] = -a @ x[k - n : k][::-1] + c + e_eq[k]
        for j in range(st.dim_u):
            x[k] += b[j] @ ur[k - n : k, j][::-1]
    return x + v_out


def arx_lstsq(st, u, y):
    """Least-squares ARX on the rows ``k >= n`` (numpy lstsq), public order."""
    n = st.order
    ur = st.regressors(u)
    rows = []
    for k in range(n, len(y)):
        row = list(-y[k - n : k][::-1])
        for j in range(st.dim_u):
            row += list(ur[k - n : k, j][::-1])
        if st.offset:
            row.append(1.0)
        rows.append(row)
    return np.linalg.lstsq(np.array(rows), y[n:], rcond=None)[0]


def reference_loglike(st, theta, K, R, Q, u, y, obs, x0, start=0):
    """The time-varying Kalman filter of the model, plainly (correlated noise ``K R``),
    from the state ``x0`` at sample ``start``."""
    n = st.order
    t = st.from_public(theta)
    A = np.eye(n, k=-1)
    A[:, n - 1] += t[:n]
    a, b, c = st.split(t)
    B = np.column_stack([t[n + j * n : n + (j + 1) * n] for j in range(st.dim_u)])
    ur = st.regressors(u)
    e1 = np.eye(n)[0]
    if K is None:  # state noise
        Qw, M = Q, np.zeros(n)
    else:
        Qw, M = R * np.outer(K, K), R * K
    x, P, ll = x0.astype(float).copy(), np.zeros((n, n)), 0.0
    for k in range(start, len(y)):
        drive = B @ ur[k] + c * e1
        if obs[k]:
            S = P[n - 1, n - 1] + R
            nu = y[k] - x[n - 1]
            ll += -0.5 * (np.log(2 * np.pi * S) + nu * nu / S)
            L = (A @ P[:, n - 1] + M) / S
            x = A @ x + drive + L * nu
            P = A @ P @ A.T + Qw - S * np.outer(L, L)
        else:
            x = A @ x + drive
            P = A @ P @ A.T + Qw
    return ll


def _record(seed, N=600, sigma=0.1, kind="arx"):
    rng = np.random.default_rng(seed)
    st = Structure(2)
    u = rng.normal(size=N)
    w = sigma * rng.normal(size=N)
    if kind == "arx":
        y = simulate_de(st, A2, B2, 0.0, u, w, np.zeros(N))
    else:
        y = simulate_de(st, A2, B2, 0.0, u, np.zeros(N), w)
    return st, u, y


# --------------------------------------------------------------------------------------
# the compiled pass


@pytest.mark.parametrize("delay", [[1, 2], [0, 2]])  # [0, 2]: a direct feedthrough (§10)
@pytest.mark.parametrize("noise", ["innovations", "state"])
def test_sensitivities_match_finite_differences(noise, delay):
    st = Structure(2, dim_u=2, delay=delay, offset=True)
    rng = np.random.default_rng(4)
    N = 120
    u = rng.normal(size=(N, 2))
    y = rng.normal(size=N)
    obs = np.ones(N, dtype=bool)
    obs[[10, 11, 12, 40, 77]] = False
    ur, y_used, obs, _ = _samples(st, u, y, ~obs)
    innov = noise == "innovations"
    Q = None if innov else np.array([[0.3, 0.1], [0.1, 0.2]])
    problem = _Problem(st, ur, y_used, obs, innov, Q, 0.5)
    feed = [0.6] if st.feedthrough else []
    theta = st.from_public([-1.2, 0.5, 1.0, 0.3, -0.4, 0.8, *feed, 0.2])
    parts = [theta, [0.3, -0.2]] if innov else [theta]
    phi = np.concatenate([*parts, [0.1, -0.3]])
    _, nu, s, dnu, ds = problem.run(phi, True)
    nu, s, dnu, ds = nu.copy(), s.copy(), dnu.copy(), ds.copy()
    h = 1e-6
    for q in range(phi.size):
        up, dn = phi.copy(), phi.copy()
        up[q] += h
        dn[q] -= h
        _, nu_p, s_p, _, _ = problem.run(up, False)
        nu_p, s_p = nu_p.copy(), s_p.copy()
        _, nu_m, s_m, _, _ = problem.run(dn, False)
        np.testing.assert_allclose(dnu[:, q], (nu_p - nu_m) / (2 * h), atol=1e-6, rtol=1e-6)
        np.testing.assert_allclose(ds[:, q], (s_p - s_m) / (2 * h), atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("noise", ["innovations", "state"])
def test_loglike_with_gaps_equals_plain_kalman_filter(noise):
    st = Structure(3, dim_u=2, delay=[1, 3], offset=True)
    rng = np.random.default_rng(7)
    N = 300
    u = rng.normal(size=(N, 2))
    theta = np.array([-1.8, 1.3, -0.4, 1.0, 0.2, 0.1, 0.0, 0.5, -0.3, 0.7])
    y = simulate_de(st, theta[:3], theta[3:9].reshape(2, 3), 0.7, u,
                    0.1 * rng.normal(size=N), 0.1 * rng.normal(size=N))
    y[[50, 51, 52, 53, 54, 55, 200]] = np.nan
    flags = np.zeros(N, dtype=bool)
    flags[[100, 101, 150, 250, 251, 252]] = True
    obs = np.isfinite(y) & ~flags
    x0 = np.array([0.2, -0.1, y[0]])
    if noise == "innovations":
        K, R, Q = np.array([0.1, -0.3, 0.6]), 0.03, None
        ours = loglike(u, y, st, theta, K=K, R=R, x0=x0, outliers=flags)
    else:
        K, R, Q = None, 0.02, np.diag([0.02, 0.01, 0.03])
        ours = loglike(u, y, st, theta, R=R, Q=Q, x0=x0, outliers=flags, noise="state")
    # the filter starts at max(nk) - 1 = 2, where every input has entered: x0 is the state
    # there (the delay states free), the outputs before are left out
    ref = reference_loglike(st, theta, K, R, Q, u, y, obs, x0, start=2)
    assert abs(ours - ref) <= 1e-9 * max(1.0, abs(ref))


def test_concentrated_loglike_is_the_maximum_over_R():
    st, u, y = _record(0, N=200, kind="oe")
    theta, K = np.concatenate([A2, B2]), np.array([0.05, -0.1])
    y = y.copy()
    y[[30, 31, 90]] = np.nan
    conc = loglike(u, y, st, theta, K=K)
    grid = [loglike(u, y, st, theta, K=K, R=r) for r in np.geomspace(1e-3, 1.0, 61)]
    assert conc >= max(grid) - 1e-9
    assert conc - max(grid) < 0.05


# --------------------------------------------------------------------------------------
# estimates


def test_arx_data_gives_least_squares_arx_and_arx_gain():
    st, u, y = _record(1, N=1000, sigma=0.1, kind="arx")
    ls = arx_lstsq(st, u, y)
    fit = refine(u, y, st, ls + 0.02, huber=None)
    assert fit.converged
    np.testing.assert_allclose(fit.params, ls, atol=0.25 * fit.bse.max())
    theta_a = -fit.params[:2][::-1]
    np.testing.assert_allclose(fit.K, theta_a, atol=0.05)
    assert isinstance(fit, MLResult) and fit.param_names == ["a1", "a2", "b1", "b2"]


def test_output_error_data_unbiased_and_gain_near_zero():
    truth = np.concatenate([A2, B2])
    est, ses, arx = [], [], []
    for seed in range(4):
        st, u, y = _record(10 + seed, N=800, sigma=0.5, kind="oe")
        ls = arx_lstsq(st, u, y)
        fit = refine(u, y, st, ls, huber=None)
        assert fit.converged
        assert np.max(np.abs(fit.K)) < 0.1
        est.append(fit.params)
        ses.append(fit.bse)
        arx.append(ls)
    mean_err = np.abs(np.mean(est, axis=0) - truth)
    se_mean = np.mean(ses, axis=0) / 2.0  # of the mean of 4
    assert np.all(mean_err < 2.5 * se_mean), (mean_err, se_mean)
    # the least-squares ARX fit is biased on this data (the reason for the refinement)
    assert np.abs(np.mean(arx, axis=0) - truth)[0] > 5 * se_mean[0]


@pytest.mark.parametrize("noise", ["innovations", "state"])
def test_the_gauss_newton_stop_ends_within_a_tenth_of_a_standard_error(monkeypatch, noise):
    """Where the Gauss-Newton step left is below a tenth of a standard error (``SETTLED``)
    the fit stops, in fewer evaluations than MINPACK's relative tolerance alone needs and
    within a tenth of a standard error of where that one ends (``SETTLED = 0``)."""
    import robustid.likelihood._problem as problem

    st, u, y = _record(21, N=800, sigma=0.5, kind="oe")
    start = arx_lstsq(st, u, y)
    extra = {"Q": 1.0} if noise == "state" else {}
    fast = refine(u, y, st, start, noise=noise, **extra)
    settled = problem.SETTLED
    monkeypatch.setattr(problem, "SETTLED", 0.0)
    slow = refine(u, y, st, start, noise=noise, **extra)
    assert fast.converged and slow.converged
    assert "Gauss-Newton" in fast.message and "Gauss-Newton" not in slow.message
    assert fast.n_iter < slow.n_iter
    assert np.all(np.abs(fast.params - slow.params) < 0.1 * slow.bse)
    assert abs(fast.llf - slow.llf) < settled


def test_standard_errors_match_monte_carlo_spread():
    est, ses = [], []
    for seed in range(30):
        st, u, y = _record(100 + seed, N=400, sigma=0.3, kind="oe")
        with warnings.catch_warnings():
            warnings.simplefilter("error", ConvergenceWarning)
            fit = refine(u, y, st, arx_lstsq(st, u, y), huber=None)
        est.append(fit.params)
        ses.append(fit.bse)
    ratio = np.std(est, axis=0, ddof=1) / np.median(ses, axis=0)
    assert np.all((ratio > 0.7) & (ratio < 1.3)), ratio


def test_miso_delays_offset_recovered():
    st = Structure(2, dim_u=2, delay=[1, 3], offset=True)
    rng = np.random.default_rng(3)
    N = 1500
    u = rng.normal(size=(N, 2))
    b = np.array([[1.0, 0.5], [0.0, -0.8]])
    y = simulate_de(st, A2, b, 0.4, u, 0.05 * rng.normal(size=N), 0.05 * rng.normal(size=N))
    truth = np.concatenate([A2, b.ravel(), [0.4]])
    start = arx_lstsq(st, u, y)
    fit = refine(u, y, st, start)
    assert fit.converged
    assert np.all(np.abs(fit.params - truth) < 4 * fit.bse + 1e-3), (fit.params, fit.bse)
    assert fit.param_names[-1] == "c" and fit.c == pytest.approx(0.4, abs=4 * fit.bse[-1])
    assert fit.tf.ninputs == 2


def test_missing_input_and_output_samples():
    st, u, y = _record(5, N=800, sigma=0.1, kind="oe")
    u, y = u.copy(), y.copy()
    u[[100, 400]] = np.nan
    y[[200, 201, 600]] = np.nan
    fit = refine(u, y, st, arx_lstsq(st, np.nan_to_num(u), np.nan_to_num(y)) * 0 +
                 np.concatenate([A2, B2]) + 0.02)
    assert fit.converged
    # NaN y, NaN u and the n outputs each missing input reaches
    assert fit.n_missing == 3 + 2 * (1 + 2)
    assert fit.nobs == 800 - fit.n_missing
    assert np.isnan(fit.innovations[[100, 101, 102, 200, 401]]).all()
    assert np.all(np.abs(fit.params - np.concatenate([A2, B2])) < 4 * fit.bse)


def test_huber_bound_resists_undetected_outliers():
    st, u, y = _record(2, N=1000, sigma=0.1, kind="oe")
    clean = refine(u, y, st, arx_lstsq(st, u, y))
    bad = y.copy()
    bad[[150, 420, 421, 700, 880]] += np.array([30.0, -25.0, 40.0, 50.0, -35.0])
    start = np.concatenate([A2, B2]) + 0.05
    robust = refine(u, bad, st, start, huber=3.0)
    plain = refine(u, bad, st, start, huber=None)
    moved = np.abs(robust.params - clean.params) / clean.bse
    assert np.all(moved < 1.0), moved
    assert np.max(np.abs(plain.params - clean.params) / clean.bse) > 3 * np.max(moved)
    # flagging them instead gives the clean fit too
    flags = np.zeros(1000, dtype=bool)
    flags[[150, 420, 421, 700, 880]] = True
    flagged = refine(u, bad, st, start, outliers=flags)
    assert flagged.n_flagged == 5 and flagged.nobs == 995
    assert np.all(np.abs(flagged.params - clean.params) < clean.bse)


def test_state_noise_reference_on_the_thesis_plant():
    from robustid.data.simulation import simulate, thesis_plant

    data = simulate(thesis_plant(), 800, epsilon=0.2, magnitude=1000.0, random_state=1)
    fit = refine(data.u, data.z, 3, data.theta, outliers=data.outliers, noise="state",
                 R=0.02, Q=0.02)
    assert fit.converged and fit.K is None and fit.R == 0.02
    assert fit.nobs == 800 - data.outliers.sum()
    assert np.all(np.abs(fit.params - data.theta) < 4 * fit.bse)
    assert 0.8 < fit.scale < 1.25
    assert robustid.metrics.parameter_error(fit.params, data.theta) < -1.3


def test_state_noise_relative_to_an_estimated_R():
    from robustid.data.simulation import simulate, thesis_plant

    data = simulate(thesis_plant(), 800, epsilon=0.1, magnitude=1000.0, random_state=2)
    fit = refine(data.u, data.z, 3, data.theta, outliers=data.outliers, noise="state", Q=1.0,
                 huber=None)
    assert fit.converged and fit.n_params == 7
    assert fit.R == pytest.approx(0.02, rel=0.2)
    np.testing.assert_allclose(fit.Q, fit.R * np.eye(3))
    assert np.all(np.abs(fit.params - data.theta) < 4 * fit.bse)
    # the concentrated ℓ equals the known-noise ℓ at the estimated R = Q
    known = loglike(data.u, data.z, 3, fit.params, R=fit.R, Q=fit.R, x0=fit.x0,
                    outliers=data.outliers, noise="state")
    assert fit.llf == pytest.approx(known, abs=1e-8)
    # the estimate does not depend on the scale of a guessed R (it does with R given)
    a = refine(data.u, data.z, 3, data.theta, outliers=data.outliers, noise="state",
               R=0.01, Q=0.01, huber=None)
    b = refine(data.u, data.z, 3, data.theta, outliers=data.outliers, noise="state",
               R=0.04, Q=0.04, huber=None)
    assert np.max(np.abs(a.params - b.params)) > 0.1 * fit.bse.min()


def test_auto_noise_picks_the_form_by_bic():
    from robustid.data.simulation import simulate, thesis_plant

    data = simulate(thesis_plant(), 1000, epsilon=0.1, magnitude=1000.0, random_state=3)
    fit = refine(data.u, data.z, 3, data.theta, outliers=data.outliers, noise="auto")
    assert fit.noise == "state" and set(fit.candidates) == {"innovations", "state"}
    assert fit.bic == min(fit.candidates.values())
    st, u, y = _record(3, N=1000, sigma=0.3, kind="oe")
    fit = refine(u, y, st, arx_lstsq(st, u, y), noise="auto")
    assert fit.noise == "innovations" and fit.bic == min(fit.candidates.values())
    with pytest.raises(ValueError, match="R must be None"):
        refine(u, y, st, arx_lstsq(st, u, y), noise="auto", R=0.1)


def test_result_statistics_and_summary():
    st, u, y = _record(6, N=500, kind="arx")
    fit = refine(u, y, st, arx_lstsq(st, u, y))
    p = fit.n_params
    assert p == 4 + 2 + 1 and fit.nobs == 500
    assert fit.aic == pytest.approx(-2 * fit.llf + 2 * p)
    assert fit.bic == pytest.approx(-2 * fit.llf + p * np.log(500))
    ci = fit.conf_int(0.05)
    np.testing.assert_allclose(ci[:, 1] - ci[:, 0], 2 * 1.959964 * fit.bse, rtol=1e-5)
    np.testing.assert_allclose(fit.zvalues, fit.params / fit.bse)
    assert fit.cov_params().shape == (4, 4)
    assert fit.llf == pytest.approx(loglike(u, y, st, fit.params, K=fit.K, x0=fit.x0))
    text = str(fit.summary())
    for word in ("coef", "std err", "P>|z|", "AIC", "BIC", "Log-Likelihood", "a1", "b2",
                 "No. Observations", "Flagged / missing"):
        assert word in text


# --------------------------------------------------------------------------------------
# bad input, non-convergence


def test_bad_input_names_the_argument():
    st, u, y = _record(0, N=100)
    good = np.concatenate([A2, B2])
    cases = [
        (dict(theta0=[np.nan, 0.7, 1.0, 0.5]), "theta0"),
        (dict(theta0=[1.0, 2.0]), "theta0"),
        (dict(y=y[:50]), "u must have as many"),
        (dict(u=np.ones((100, 2))), "u must have shape"),
        (dict(y=np.ones((100, 3))), "y must have shape"),
        (dict(outliers=np.zeros(99, dtype=bool)), "outliers"),
        (dict(noise="armax"), "noise"),
        (dict(noise="state"), "Q must be given"),
        (dict(noise="state", R=0.1), "Q must be given"),
        (dict(noise="state", R=-1.0, Q=0.1), "R must be a positive"),
        (dict(R=0.1), "R and Q"),
        (dict(K0=[1.0]), "K0"),
        (dict(x0=[np.inf, 0.0]), "x0"),
        (dict(huber=0.0), "huber"),
        (dict(maxiter=0), "maxiter"),
        (dict(y=np.full(100, np.nan)), "usable samples"),
    ]
    for change, match in cases:
        args = dict(u=u, y=y, theta0=good)
        args.update(change)
        with pytest.raises(ValueError, match=match):
            refine(args.pop("u"), args.pop("y"), st, args.pop("theta0"), **args)


def test_non_convergence_keeps_theta0_with_a_warning():
    st, u, y = _record(8, N=400, kind="oe")
    start = np.concatenate([A2, B2]) + 0.1
    with pytest.warns(ConvergenceWarning, match="theta0 is kept") as caught:
        fit = refine(u, y, st, start, maxiter=1)
    assert caught[0].filename == __file__  # the warning points at the caller's line
    assert not fit.converged
    np.testing.assert_array_equal(fit.params, start)
    assert np.all(np.isfinite(fit.params))


def test_auto_noise_warns_once_about_the_fit_it_returns():
    """noise="auto" fits two forms; when neither converges refine warns once, about the
    fit it returns, at the caller's line (it replayed both forms' warnings, the same
    message twice); the quiet form warns nothing and carries the same facts."""
    st, u, y = _record(8, N=400, kind="oe")
    start = np.concatenate([A2, B2]) + 0.1
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = refine(u, y, st, start, noise="auto", maxiter=1)
    assert not fit.converged and set(fit.candidates) == {"innovations", "state"}
    message = f"refine did not converge ({fit.message}); theta0 is kept"
    assert [(w.category, str(w.message), w.filename) for w in caught] == [
        (ConvergenceWarning, message, __file__)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the quiet form never warns
        quiet = robustid.likelihood._estimate(u, y, st, start, noise="auto", maxiter=1)
    assert robustid.likelihood.nonconvergence(quiet) == message
    np.testing.assert_array_equal(quiet.params, fit.params)
    converged = refine(u, y, st, start)
    assert converged.converged and robustid.likelihood.nonconvergence(converged) is None


def test_unstable_start_keeps_theta0_with_a_warning():
    st, u, y = _record(9, N=300, kind="oe")
    start = np.concatenate([A2, B2])
    with pytest.warns(ConvergenceWarning):
        fit = refine(u, y, st, start, K0=[5.0, -5.0])  # A − K C unstable
    assert not fit.converged and np.all(np.isfinite(fit.params))
    np.testing.assert_array_equal(fit.params, start)


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_wild_start_with_flagged_samples_keeps_theta0(seed):
    """A wildly unstable start (a diverged candidate of a structure search) overflowed the
    predictor's variance: lstsq's "SVD did not converge" or scipy's "Residuals are not
    finite" escaped refine. It must keep theta0 with a ConvergenceWarning instead."""
    st = Structure(4, 1, [5], True)
    start = np.array([223.6, -142.1, -215.5, 171.9, -390.9, -143.2, -111.4, -8.5, 194.3])
    rng = np.random.default_rng(seed)
    u = rng.normal(size=1000)
    y = 5.0 + np.convolve(u, [0.0, 1.0, 0.5])[:1000] + 0.1 * rng.normal(size=1000)
    bad = rng.random(1000) < 0.1
    y[bad] += 1000.0
    with pytest.warns(ConvergenceWarning, match="theta0 is kept"), np.errstate(all="ignore"):
        fit = refine(u, y, st, start, outliers=bad)
    assert not fit.converged
    np.testing.assert_array_equal(fit.params, start)


def test_random_wild_starts_never_escape_refine():
    """Fuzz: starts of 10⁴ times a random vector (their predictor variances can cancel to
    0 exactly) end in a fit or in the ConvergenceWarning, never in an exception."""
    st = Structure(4, 1, [5], True)
    rng = np.random.default_rng(59)
    u = rng.normal(size=600)
    y = 5.0 + np.convolve(u, [0.0, 1.0, 0.5])[:600] + 0.1 * rng.normal(size=600)
    bad = rng.random(600) < 0.1
    y[bad] += 1000.0
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", ConvergenceWarning)
        for _ in range(60):
            fit = refine(u, y, st, 1e4 * rng.normal(size=st.n_theta), outliers=bad)
            assert np.all(np.isfinite(fit.params))


# ------------------------------------------------------------------------ thin input
def test_refine_on_a_thin_input_names_the_unidentified_directions():
    """A 4-line periodic input and order 5: the inverse information was taken as the
    covariance (huge or garbage standard errors); now the d = 2 directions the input
    leaves unidentified are a basis along which the likelihood barely moves, the
    parameters they move have NaN standard errors, and the pseudo-inverse is finite."""
    u, y = periodic_record(3, n_samples=1000)
    st = Structure(5, offset=True)
    theta0 = _start(st, u, y, np.zeros(u.size, bool))
    fit = refine(u, y, st, theta0)
    basis = fit.unidentified
    assert basis.shape == (11, 2)
    np.testing.assert_allclose(basis.T @ basis, np.eye(2), atol=1e-10)
    assert np.all(np.isnan(fit.bse[:10])) and np.all(np.isfinite(fit.cov_params(mask=False)))
    kw = dict(K=fit.K, x0=fit.x0)
    base = loglike(u, y, st, fit.params, **kw)
    step = 1e-3 * np.linalg.norm(fit.params)
    along = [base - loglike(u, y, st, fit.params + step * v, **kw) for v in basis.T]
    rng = np.random.default_rng(0)
    other = rng.normal(size=(5, 11))
    other -= (other @ basis) @ basis.T
    across = [base - loglike(u, y, st, fit.params + step * v / np.linalg.norm(v), **kw)
              for v in other]
    assert max(along) < 0.01 * min(across)
    rich = refine(u + 0.3 * rng.normal(size=u.size), y, st, theta0)
    assert rich.unidentified.shape == (11, 0) and np.all(np.isfinite(rich.bse))


def test_the_refinement_is_damped_along_the_unidentified_directions(monkeypatch):
    """Along the directions a thin input leaves unidentified the likelihood is nearly flat
    and the Levenberg–Marquardt steps drifted with the noise; the damping towards the start
    (RIDGE) shortens that drift at a negligible cost in likelihood."""
    problem_module = sys.modules["robustid.likelihood._problem"]
    u, y = periodic_record(3, n_samples=1000)
    st = Structure(6, offset=True)
    theta0 = _start(st, u, y, np.zeros(u.size, bool))

    def drift():
        fit = refine(u, y, st, theta0)
        basis = fit.unidentified
        return np.linalg.norm(basis.T @ (fit.params - theta0)), fit.llf

    damped, ll_damped = drift()
    monkeypatch.setattr(problem_module, "RIDGE", 0.0)
    free, ll_free = drift()
    assert damped < 0.8 * free and ll_damped > ll_free - 1.0


def test_unit_variance_residuals_are_the_general_normalisation_exactly():
    """The output-error model's shortcut (e = ν, ∂e = ∂ν at s = 1, ∂s = 0) gives the
    general formulas' values bit for bit, and fails where they fail."""
    from robustid.likelihood._problem import _normalised

    rng = np.random.default_rng(0)
    nu, dnu = rng.normal(size=50), rng.normal(size=(50, 6))
    s, ds = np.ones(50), np.zeros((50, 6))
    for jac in (False, True):
        fast = _normalised(nu, s, dnu, ds, jac, True)
        general = _normalised(nu, s, dnu, ds, jac, False)
        assert fast[0] and general[0]
        np.testing.assert_array_equal(fast[1], general[1])
        if jac:
            np.testing.assert_array_equal(fast[2], general[2])
    dnu[3, 2] = np.inf
    assert not _normalised(nu, s, dnu, ds, True, True)[0]
    assert not _normalised(nu, s, dnu, ds, True, False)[0]
