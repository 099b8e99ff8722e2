"""One results family: the identify result, its components and the other results share
statsmodels' names, shapes and conventions, and read the model JSON of 0.1.

The independent facts: statsmodels' ``eval_measures.aic`` / ``bic`` (``k = df_model``),
the Gaussian log-likelihood summed from the innovations themselves, and statsmodels' OLS
on the ARX regressors of an ARX plant.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import statsmodels.api as sm
from statsmodels.iolib.summary import Summary
from statsmodels.tools import eval_measures

from robustid import Identification, MLResult, esr, identify, refine
from robustid.data.simulation import simulate, thesis_plant
from robustid.identification.results import Model
from robustid.subspace import StateSpaceModel


@pytest.fixture(scope="module")
def result():
    data = simulate(thesis_plant(), 1500, epsilon=0.05, magnitude=50.0, random_state=3)
    return identify(data.u, data.z, 3, random_state=0)


@pytest.fixture(scope="module")
def two_inputs():
    rng = np.random.default_rng(8)
    N = 900
    u = rng.normal(size=(N, 2))
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = (1.2 * y[k - 1] - 0.5 * y[k - 2] + u[k - 1, 0] + 0.4 * u[k - 2, 0]
                + 0.5 * u[k - 2, 1] + 0.1 * rng.normal())
    return identify(u, y, 2, delay=[1, 2], offset=False, random_state=0)


def _arx_record(N=3000, seed=3):
    """An ARX plant ``A(q) y = B(q) u + e``: its least squares is the ML estimate."""
    rng = np.random.default_rng(seed)
    u, e = rng.normal(size=N), 0.3 * rng.normal(size=N)
    y = np.zeros(N)
    for k in range(2, N):
        y[k] = 1.5 * y[k - 1] - 0.7 * y[k - 2] + u[k - 1] + 0.5 * u[k - 2] + e[k]
    return u, y


# --------------------------------------------------------------------------------------
# names and shapes


def test_identify_result_exposes_one_family_of_consistent_lengths(result):
    k = result.structure.n_theta
    assert result.param_names == ["a1", "a2", "a3", "b1", "b2", "b3", "c"] and k == 7
    assert result.params.shape == result.bse.shape == (k,)
    assert result.conf_int().shape == (k, 2) and result.cov_params().shape == (k, k)
    assert result.zvalues.shape == result.pvalues.shape == (k,)
    assert np.isfinite([result.llf, result.aic, result.bic]).all() and result.nobs > 1000
    # the components: the same structure, the same public order and b convention
    assert isinstance(result.ml, MLResult) and result.start is not None
    assert result.ml.structure == result.structure == result.start.structure
    np.testing.assert_array_equal(result.ml.params, result.params)
    assert result.ml.param_names == result.param_names and result.start.theta.shape == (k,)
    assert result.b.shape == result.ml.b.shape == result.start.b.shape == (3,)
    assert (result.llf, result.nobs, result.df_model) == (
        result.ml.llf, result.ml.nobs, result.ml.n_params)


def test_b_is_a_row_per_input_everywhere_with_several_inputs(two_inputs):
    r = two_inputs
    assert r.param_names == ["a1", "a2", "b1_1", "b1_2", "b2_1", "b2_2"]
    assert r.b.shape == r.ml.b.shape == r.start.b.shape == (2, 2)
    np.testing.assert_allclose(r.b, r.ml.b)
    np.testing.assert_allclose(r.b, [[1.0, 0.4], [0.5, 0.0]], atol=0.05)  # from each nk
    assert len(r.params) == len(r.param_names) == len(r.bse) == r.conf_int().shape[0]


# --------------------------------------------------------------------------------------
# likelihood and criteria


def test_criteria_follow_statsmodels_eval_measures(result, two_inputs):
    """aic = -2 llf + 2 k, bic = -2 llf + k log(nobs), k = df_model: the free parameters
    of the likelihood (params, the noise model's K and R or R alone; not x0)."""
    for r in (result, result.ml, two_inputs, two_inputs.ml):
        assert r.aic == pytest.approx(eval_measures.aic(r.llf, r.nobs, r.df_model), rel=1e-12)
        assert r.bic == pytest.approx(eval_measures.bic(r.llf, r.nobs, r.df_model), rel=1e-12)
    n, k = result.order, result.structure.n_theta
    extra = {"innovations": n + 1, "state": 1}[result.ml.noise]
    assert result.df_model == k + extra
    ss = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]],
                         loglike=-12.5, nobs=40)
    assert ss.df_model == ss.n_params == 6
    assert (ss.aic, ss.bic) == (pytest.approx(eval_measures.aic(-12.5, 40, 6)),
                                pytest.approx(eval_measures.bic(-12.5, 40, 6)))


@pytest.mark.parametrize("noise", ["innovations", "state"])
def test_llf_is_the_gaussian_likelihood_of_its_own_innovations(noise):
    u, y = _arx_record(600, seed=5)
    options = {"R": 0.1, "Q": 0.01} if noise == "state" else {}
    fit = refine(u, y, 2, [-1.4, 0.6, 0.9, 0.4], noise=noise, huber=None, **options)
    nu, S = fit.innovations, fit.innovation_variance
    used = np.isfinite(nu)
    assert used.sum() == fit.nobs
    direct = -0.5 * np.sum(np.log(2 * np.pi * S[used]) + nu[used] ** 2 / S[used])
    assert fit.llf == pytest.approx(direct, rel=1e-9)


def test_bse_matches_statsmodels_ols_on_an_arx_plant():
    """On an ARX plant the refinement's predictor is the ARX one (K -> θa) and its
    estimate the least-squares one; the standard errors agree with OLS's to the few per
    cent by which the free gain K (correlated with a) widens those of a (measured 2.8 %)."""
    u, y = _arx_record()
    X = np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
    ols = sm.OLS(y[2:], X).fit()
    r = identify(u, y, 2, offset=False, random_state=0)
    assert r.ml.noise == "innovations"
    np.testing.assert_allclose(r.ml.K, -r.params[:2][::-1], atol=0.02)
    np.testing.assert_allclose(r.params, ols.params, atol=0.3 * ols.bse.max())
    np.testing.assert_allclose(r.bse, ols.bse, rtol=0.05)
    np.testing.assert_allclose(r.conf_int(), ols.conf_int(), atol=0.3 * ols.bse.max())


# --------------------------------------------------------------------------------------
# summary


def test_summaries_are_statsmodels_summaries_that_print_their_parameters(result):
    ss = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]])
    bare = Model(esr.Structure(2), [-1.2, 0.5, 1.0, 0.3])
    for owner, names in ((result, result.param_names), (result.ml, result.param_names),
                         (bare, ["a1", "a2", "b1", "b2"]), (ss, [])):
        s = owner.summary()
        assert isinstance(s, Summary)
        text = str(s)
        assert text == s.as_text() and "<table" in s.as_html()
        assert "Log-Likelihood" in text and "AIC" in text and "BIC" in text
        rows = [line.split()[0] for line in text.splitlines() if line.split()]
        assert all(name in rows for name in names)
    text = str(result.summary(alpha=0.1))
    assert "[0.05" in text and "0.95]" in text and "std err" in text
    assert "std err" not in str(bare.summary())  # no covariance: the coefficients alone


def test_summary_of_a_least_squares_pass_says_there_is_no_likelihood():
    data = simulate(thesis_plant(), 800, random_state=1)
    r = identify(data.u, data.z, 3, offset=False, refine=None, random_state=0)
    assert r.ml is None and math.isnan(r.llf) and math.isnan(r.aic)
    assert r.df_model == 6 and r.nobs == int(np.sum(~(r.outliers | r.missing)))
    text = str(r.summary())
    assert "No refinement (refine=None)" in text and "b3" in text


# --------------------------------------------------------------------------------------
# the old spellings, the JSON


def test_old_spellings_are_deprecated_aliases(result):
    ss = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]], loglike=-3.0)
    for owner, old, new in ((result, "theta", "params"), (result, "loglike", "llf"),
                            (result, "initial", "start"), (result.ml, "names", "param_names"),
                            (result.ml, "loglike", "llf"), (ss, "loglike", "llf")):
        with pytest.warns(DeprecationWarning, match=f"{old} is deprecated.*use .*{new}"):
            value = getattr(owner, old)
        assert value is getattr(owner, new) or np.array_equal(value, getattr(owner, new))


#: A model JSON as robustid 0.1 wrote it (``identify(...).to_dict()`` of an order-1 fit
#: with an offset, two outliers at 20 and 50); no ``df_model``, no ``missing_indices``.
JSON_0_1 = {
    "format": "robustid.model/1", "order": 1, "dim_u": 1, "delay": [1], "offset": True,
    "dt": 1.0, "time_unit": "sample",
    "theta": [-0.7043272261399735, 0.49934786200147585, 0.1964399464462104],
    "names": ["a1", "b1", "c"], "num": [[0.49934786200147585]],
    "den": [[1.0, -0.7043272261399735]], "a": [-0.7043272261399735],
    "b": [[0.49934786200147585]], "c": 0.1964399464462104, "y0": 0.3688336574661388,
    "u0": [-0.175], "K": [0.6846401873622594], "R": 0.0016558308641135581,
    "cov": [[5.436081703314563e-05, 3.211615789152723e-07, 1.9992369036352452e-05],
            [3.211615789152723e-07, 2.804566713549755e-05, 4.584737819646296e-06],
            [1.9992369036352452e-05, 4.584737819646296e-06, 3.358561644555798e-05]],
    "unidentified": None, "u_names": ["u"], "y_name": "y", "Q": None, "psi": "hampel",
    "init": "lts", "refine": "ml", "converged": True, "loglike": 129.52505621035328,
    "aic": -249.05011242070657, "bic": -237.26656828725862, "n_samples": 80, "n_used": 78,
    "n_missing": 0, "n_outliers": 2, "outlier_indices": [20, 50],
    "initial": {"method": "lts+iv", "theta": [-0.7041960851025026, 0.49895150805858157,
                                              0.19737991985098713],
                "R": 0.0007261603910242179},
}


def test_a_model_json_written_by_0_1_still_reads():
    model = Model.from_dict(JSON_0_1)
    assert type(model) is Model and model.param_names == ["a1", "b1", "c"]
    np.testing.assert_array_equal(model.params, JSON_0_1["theta"])
    np.testing.assert_allclose(model.bse, np.sqrt(np.diag(JSON_0_1["cov"])))
    back = Identification.from_dict(JSON_0_1)
    assert type(back) is Identification
    assert back.llf == JSON_0_1["loglike"] and back.nobs == 78
    assert back.df_model == 5  # 3 params, K, R: recovered from the file's AIC
    assert back.aic == pytest.approx(JSON_0_1["aic"]) and back.bic == pytest.approx(
        JSON_0_1["bic"])
    assert np.flatnonzero(back.outliers).tolist() == [20, 50] and back.missing is None
    assert back.ml is None and back.start is None and back.theta_history is None
    assert (back.psi, back.init, back.refine, back.converged) == ("hampel", "lts", "ml", True)
    text = str(back.summary())
    assert "2 / 0" in text and "hampel / lts" in text and "c " in text
    with pytest.raises(ValueError, match="estimation record"):
        back.plot()
    again = Identification.from_dict(json.loads(json.dumps(back.to_dict())))
    assert (again.llf, again.df_model, again.nobs) == (back.llf, 5, 78)
    assert again.to_dict()["initial"] == JSON_0_1["initial"]


def test_identification_from_dict_round_trip_and_refusals(result):
    d = json.loads(json.dumps(result.to_dict()))
    back = Identification.from_dict(d)
    for name in ("llf", "aic", "bic", "nobs", "df_model", "converged", "psi"):
        assert getattr(back, name) == getattr(result, name), name
    np.testing.assert_array_equal(back.outliers, result.outliers)
    np.testing.assert_array_equal(back.missing, result.missing)
    np.testing.assert_array_equal(back.bse, result.bse)
    assert str(back.summary().tables[1]) == str(result.summary().tables[1])
    plain = Model(esr.Structure(1), [-0.5, 1.0]).to_dict()
    with pytest.raises(ValueError, match="Model.from_dict"):
        Identification.from_dict(plain)
    with pytest.raises(ValueError, match="outlier_indices"):
        Identification.from_dict({**d, "outlier_indices": [d["n_samples"]]})
