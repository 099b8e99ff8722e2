"""RLS, robust RLS, the Kalman parameter estimator and compare_estimators() (spec §6–7)."""

import control
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
import statsmodels.api as sm
from _helpers import python_loop

from robustid import (
    PLID,
    RLS,
    KalmanParameterEstimator,
    RobustPLID,
    arx_regressors,
    compare,
    compare_estimators,
    esr,
)
from robustid.data.simulation import intro_plant, simulate, thesis_plant
from robustid.metrics import parameter_error

matplotlib.use("Agg")
SIGMA = np.sqrt(0.02)


def intro_data(seed, n=1000, epsilon=0.0):
    """The introduction's ARX example y[k+1] = 0.8 y[k] + 0.6 u[k] + v[k].

    For order 1 the state noise of ``simulate`` *is* the equation error v[k], so with no
    measurement noise the record is exactly ARX; outliers (magnitude 1000) are added to
    the measurements from sample 10 on (a clean start, spec §5).
    """
    return simulate(
        intro_plant(),
        n,
        state_noise=SIGMA**2,
        noise_variance=0.0,
        epsilon=epsilon,
        magnitude=1000.0,
        outlier_start=10,
        random_state=seed,
    )


def run(est, data, z=None):
    est.batch_filter(data.z if z is None else z, us=data.u)
    return parameter_error(est.theta, data.theta)


def test_intro_data_is_arx_consistent():
    data = intro_data(0, 2000)
    e = data.z[1:] - 0.8 * data.z[:-1] - 0.6 * data.u[:-1]
    assert abs(e.std() / SIGMA - 1.0) < 0.1 and abs(e.mean()) < 4 * SIGMA / np.sqrt(e.size)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rls_converges_with_gaussian_noise_and_breaks_with_outliers(seed):
    assert run(RLS(1), intro_data(seed)) < -1.5
    # 20 % outliers of 1000: least squares ends more than 30 % off (the LS limit here is
    # a ≈ -0.2 instead of -0.8, log10 error ≈ -0.2; finite records scatter above it)
    assert run(RLS(1), intro_data(seed, epsilon=0.2)) > -0.5


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("psi", ["huber", "hampel_tanh"])
def test_robust_rls_survives_20_percent_outliers(seed, psi):
    data = intro_data(seed, epsilon=0.2)
    rls = RLS(1, psi=psi, scale=SIGMA)
    assert run(rls, data) < -1.5
    assert rls.n_rows == 999


def _rows(data, order, z=None):
    return arx_regressors(data.u, data.z if z is None else z, order)


@pytest.mark.parametrize("order", [1, 3])
def test_rls_is_regularised_least_squares_and_close_to_statsmodels_ols(order):
    data = simulate(thesis_plant() if order == 3 else intro_plant(), 300, random_state=4)
    z = data.z.copy()
    z[[40, 41, 150]] = np.nan  # missing samples: every row touching them is skipped
    phi, target, _ = _rows(data, order, z)
    rls = RLS(order, P0=1e3)
    rls.batch_filter(z, us=data.u)
    exact = np.linalg.solve(phi.T @ phi + np.eye(2 * order) / 1e3, phi.T @ target)
    np.testing.assert_allclose(rls.x[:, 0], exact, rtol=1e-8, atol=1e-10)
    ols = sm.OLS(target, phi).fit().params
    np.testing.assert_allclose(rls.x[:, 0], ols, rtol=1e-3, atol=1e-4)
    assert rls.n_rows == target.size and rls.n_missing == 3
    assert np.allclose(rls.theta, np.concatenate([-ols[:order], ols[order:]]), atol=1e-3)


def test_rls_forgetting_is_exponentially_weighted_least_squares():
    data = simulate(intro_plant(), 200, random_state=6)
    phi, target, _ = _rows(data, 1)
    lam, P0 = 0.97, 10.0
    rls = RLS(1, forgetting=lam, P0=P0)
    rls.batch_filter(data.z, us=data.u)
    w = lam ** np.arange(target.size)[::-1]
    info = (phi.T * w) @ phi + lam**target.size / P0 * np.eye(2)
    np.testing.assert_allclose(rls.x[:, 0], np.linalg.solve(info, (phi.T * w) @ target), rtol=1e-8)
    np.testing.assert_allclose(np.linalg.inv(rls.P), info, rtol=1e-6)


@pytest.mark.parametrize("order", [1, 3])
def test_kalman_parameter_estimator_equals_rls(order):
    data = simulate(thesis_plant() if order == 3 else intro_plant(), 300, random_state=order)
    z = data.z.copy()
    z[[30, 100, 101]] = np.nan
    rls, kpe = RLS(order, P0=50.0), KalmanParameterEstimator(order, Q_theta=0.0, R=1.0, P0=50.0)
    out_rls, out_kpe = rls.batch_filter(z, us=data.u), kpe.batch_filter(z, us=data.u)
    for a, b in zip(out_rls, out_kpe, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-8)
    assert kpe.n_missing == 3 and kpe.n_rows == rls.n_rows
    # R scales P only: KPE(R, P0) has RLS(P0 / R)'s estimate and R times its P
    kpe_r = KalmanParameterEstimator(order, R=0.02, P0=1.0)
    kpe_r.batch_filter(z, us=data.u)
    rls_r = RLS(order, P0=50.0)
    rls_r.batch_filter(z, us=data.u)
    np.testing.assert_allclose(kpe_r.x, rls_r.x, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(kpe_r.P, 0.02 * rls_r.P, rtol=1e-6, atol=1e-12)


def test_kalman_parameter_estimator_tracks_a_drifting_parameter():
    rng = np.random.default_rng(3)
    N = 1500
    a = np.where(np.arange(N) < N // 2, 0.8, 0.4)
    u = rng.normal(0, 1, N)
    y = np.zeros(N)
    for k in range(N - 1):
        y[k + 1] = a[k] * y[k] + 0.6 * u[k] + 0.05 * rng.normal()
    frozen, drifting = (
        KalmanParameterEstimator(1, R=0.0025),
        KalmanParameterEstimator(1, R=0.0025, Q_theta=1e-5),
    )
    for est in (frozen, drifting):
        est.batch_filter(y, us=u)
    assert abs(drifting.a[0] + 0.4) < 0.05 < abs(frozen.a[0] + 0.4)


def test_theta0_and_attributes():
    rls = RLS(1, theta0=[-0.8, 0.6])
    np.testing.assert_array_equal(rls.x[:, 0], [0.8, 0.6])
    np.testing.assert_array_equal(rls.a, [-0.8])
    assert np.allclose(RLS(2, theta0=intro_plant()).theta, [-0.8, 0.0, 0.6, 0.0])
    assert rls.tf.dt == 1.0 and repr(rls).startswith("RLS(order=1")


def test_missing_samples_are_skipped():
    data = intro_data(5, 300)
    z = data.z.copy()
    z[::7] = np.nan
    for est in (RLS(1), RLS(1, psi="hampel_tanh", scale=SIGMA), KalmanParameterEstimator(1)):
        assert run(est, data, z) < -1.2
        assert est.n_missing == np.isnan(z).sum()
    est = RLS(1)
    est.update(None)
    assert est.weight == 0.0 and est.n_missing == 1
    est.predict(1.0)
    est.predict(1.0)  # predict without update: a missing sample
    assert est.n_missing == 2 and np.all(np.isnan(est.phi[:1]))


@pytest.mark.parametrize(
    ("factory", "name", "error"),
    [
        (lambda: RLS(0), "order", ValueError),
        (lambda: RLS(1.5), "order", TypeError),
        (lambda: RLS(1, forgetting=1.5), "forgetting", ValueError),
        (lambda: RLS(1, P0=-1.0), "P0", ValueError),
        (lambda: RLS(1, P0=np.ones((3, 3))), "P0", ValueError),
        (lambda: RLS(1, psi="bogus"), "psi", ValueError),
        (lambda: RLS(1, psi="huber", scale=0.0), "scale", ValueError),
        (lambda: RLS(1, theta0=[1.0]), "theta0", ValueError),
        (lambda: RLS(1, theta0=thesis_plant()), "theta0", ValueError),
        (lambda: RLS(1, dt=-1.0), "dt", ValueError),
        (lambda: KalmanParameterEstimator(1, R=0.0), "R", ValueError),
        (lambda: KalmanParameterEstimator(1, Q_theta=-1.0), "Q_theta", ValueError),
        (lambda: RLS(1).update("a"), "z", TypeError),
        (lambda: RLS(1).predict(np.nan), "u", ValueError),
        (lambda: RLS(1).batch_filter([1.0, 2.0], us=[1.0]), "same length", ValueError),
    ],
)
def test_bad_arguments_are_named(factory, name, error):
    with pytest.raises(error, match=name):
        factory()


# ------------------------------------------------------------------ compare_estimators()
def test_compare_is_the_deprecated_name_of_compare_estimators():
    data = simulate(intro_plant(), 300, noise_variance=0.0, random_state=0)
    with pytest.warns(FutureWarning, match="renamed robustid.compare_estimators"):
        old = compare(data.u, data.z, 1, truth=intro_plant())
    new = compare_estimators(data.u, data.z, 1, truth=intro_plant())
    assert old.table["log10_error"].equals(new.table["log10_error"])


def test_compare_table_and_robust_beats_non_robust():
    data = intro_data(1, 600, epsilon=0.2)
    result = compare_estimators(data.u, data.z, 1, truth=intro_plant())
    table = result.table
    assert list(table.columns) == ["log10_error", "us_per_sample", "n_flagged", "tf"]
    assert table.index.name == "estimator" and len(table) == 5
    err = table["log10_error"]
    assert err["robust PLID (Hampel)"] < -1.0 and err["PLID"] > -0.5
    assert err["robust RLS (Hampel)"] < -1.0 and err["RLS"] > -0.5
    n_out = int(data.outliers.sum())
    for name in ("RLS", "KPE", "PLID"):
        assert table.loc[name, "n_flagged"] == 0
    # each outlier is flagged; with the regressor cleaning a few clean rows may be too
    assert n_out <= table.loc["robust RLS (Hampel)", "n_flagged"] <= 1.2 * n_out
    assert (table["us_per_sample"] > 0).all()
    assert table.loc["RLS", "tf"].dt == 1.0
    for name, hist in result.histories.items():
        assert hist["theta"].shape == (600, 2) and hist["weight"].shape == (600,)
        final = np.concatenate(esr.ab_from_tf(table.loc[name, "tf"]))
        np.testing.assert_allclose(hist["theta"][-1], final, rtol=1e-10, atol=1e-12)
    assert result.truth is not None and "RLS" in repr(result)
    fig = result.plot()
    assert len(fig.axes[0].get_lines()) == 5
    assert plt.fignum_exists(fig.number)  # pyplot-managed
    plt.close(fig)


def test_compare_runs_the_compiled_path_with_the_loop_s_results():
    data = intro_data(4, 400, epsilon=0.1)

    def line_up():
        return {
            "RLS": RLS(1),
            "robust RLS": RLS(1, psi="hampel_tanh", scale=0.2),
            "robust PLID": RobustPLID(1, psi="hampel_tanh", R=0.02, Q=0.02),
        }

    result = compare_estimators(data.u, data.z, 1, estimators=line_up(), truth=intro_plant())
    for name, est in line_up().items():
        ref = python_loop(est, data.z, data.u)
        theta, weight = ref.theta, ref.weight
        np.testing.assert_allclose(result.histories[name]["theta"], theta, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(result.histories[name]["weight"], weight, rtol=1e-9, atol=1e-9)


def test_compare_with_given_estimators_and_without_truth():
    data = intro_data(2, 300)
    plid = PLID(1, R=0.01, Q=0.01)
    result = compare_estimators(
        data.u, data.z, 1, estimators={"mine": plid, "factory": lambda: RobustPLID(1, psi="huber")}
    )
    table = result.table
    assert list(table.index) == ["mine", "factory"]
    assert table["log10_error"].isna().all()
    assert parameter_error(plid.theta, data.theta) < -1.0  # the instance ran in place
    with pytest.raises(ValueError, match="truth is needed"):
        result.plot()


@pytest.mark.parametrize(
    ("kwargs", "name", "error"),
    [
        ({"estimators": [RLS(1)]}, "estimators", TypeError),
        ({"estimators": {"x": 3}}, "estimators", TypeError),
        ({"estimators": {"x": RLS(2)}}, "order", ValueError),
        ({"truth": [0.8, 0.6]}, "truth", TypeError),
        ({"order": 0}, "order", ValueError),
    ],
)
def test_compare_bad_arguments(kwargs, name, error):
    data = intro_data(0, 50)
    args = {"order": 1, **kwargs}
    with pytest.raises(error, match=name):
        compare_estimators(data.u, data.z, **args)


@pytest.mark.parametrize("make", [RLS, KalmanParameterEstimator])
def test_arx_baselines_identify_a_miso_plant_with_delays(make):
    """Noise-free ARX data of A(q) y = B_1(q) u_1[k] + B_2(q) u_2[k-2] from python-control."""
    a, b = np.array([-1.1, 0.3]), np.array([[1.0, 0.5], [-0.6, 0.8]])
    G = esr.tf_from_ab(a, b, delay=(1, 3))
    u = np.random.default_rng(1).standard_normal((200, 2))
    u[:3] = 0.0
    y = sum(control.forced_response(G[0, j], U=u[:, j]).y[0] for j in range(2))
    f = make(2, dim_u=2, delay=(1, 3))
    f.batch_filter(y, us=u)
    np.testing.assert_allclose(f.theta, np.r_[a, b.ravel()], atol=1e-4)
    assert f.b.shape == (2, 2) and f.theta_cov.shape == (6, 6)
    np.testing.assert_allclose(np.ravel(f.tf.dcgain()), b.sum(1) / (1 + a.sum()), rtol=1e-3)
    assert f.tf.den[0][1].size == 5  # two delay poles at the origin
    with pytest.raises(ValueError, match="theta0"):
        make(2, dim_u=2, theta0=G[0, 0])


@pytest.mark.parametrize("make", [RLS, KalmanParameterEstimator])
def test_arx_baselines_identify_a_direct_feedthrough_with_mixed_delays(make):
    """Noise-free data of the proper B_1(z) / A(z) (nk = 0) plus B_2(z) / (A(z) z) (nk = 2),
    simulated by python-control; the compiled RLS agrees with its Python loop."""
    a, b, b0 = np.array([-1.1, 0.3]), np.array([[1.0, 0.5], [-0.6, 0.8]]), np.array([0.7, 0.0])
    G = esr.tf_from_ab(a, b, delay=(0, 2), b0=b0)
    assert G.num[0][0].size == 3 and G.den[0][0].size == 3  # proper: num of degree n
    u = np.random.default_rng(2).standard_normal((200, 2))
    u[:3] = 0.0
    y = sum(control.forced_response(G[0, j], U=u[:, j]).y[0] for j in range(2))
    f = make(2, dim_u=2, delay=(0, 2))
    f.batch_filter(y, us=u)
    np.testing.assert_allclose(f.theta, np.r_[a, b.ravel(), b0[0]], atol=1e-4)
    np.testing.assert_allclose(f.b0, b0, atol=1e-4)
    assert f.theta_cov.shape == (7, 7)
    np.testing.assert_allclose(np.ravel(f.tf.dcgain()), (b.sum(1) + b0) / (1 + a.sum()),
                               rtol=1e-3)
    robust = {"psi": "huber"} if make is RLS else {}  # RLS: the compiled path
    ref = python_loop(make(2, dim_u=2, delay=(0, 2), **robust), y, u)
    g = make(2, dim_u=2, delay=(0, 2), **robust)
    np.testing.assert_allclose(g.batch_filter(y, us=u)[0], ref.means, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="u"):
        g.update(1.0)
