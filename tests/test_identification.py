"""identify, identify_many and ``robustid identify / validate`` (spec §4–5, §8–9)."""

import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import control
import matplotlib
import numpy as np
import pandas as pd
import pytest
from _daisy import daisy
from _helpers import periodic_record
from scipy.signal import lfilter

import robustid
from robustid import (
    Identification,
    OutlierWarning,
    esr,
    identify,
    identify_many,
    metrics,
)
from robustid.cli import main
from robustid.data.simulation import simulate, thesis_plant
from robustid.identification.results import Model

matplotlib.use("Agg")


def _data(n_samples=2000, epsilon=0.0, seed=0, **kw):
    return simulate(
        thesis_plant(), n_samples, epsilon=epsilon, magnitude=1000.0, random_state=seed, **kw
    )


def _general_plant(n_samples, seed, a, b, delay, c=0.0, noise=0.05, u=None):
    """Output of A(q) y = Σ B_j(q) u_j[k - nk_j + 1] + c + e (equation error e)."""
    rng = np.random.default_rng(seed)
    b = np.atleast_2d(b)
    m = b.shape[0]
    if u is None:
        u = rng.normal(size=(n_samples, m))
    u = u.reshape(n_samples, m)
    s = esr.Structure(len(a), m, delay, offset=True)
    ureg = s.regressors(u)
    y = np.zeros(n_samples)
    n = len(a)
    for k in range(n, n_samples):
        y[k] = c + noise * rng.normal()
        for i in range(1, n + 1):
            y[k] += -a[i - 1] * y[k - i] + ureg[k - i] @ b[:, i - 1]
    return (u[:, 0] if m == 1 else u), y


def _square_wave(n_samples, period=40, seed=0):
    rng = np.random.default_rng(seed)
    u = np.where((np.arange(n_samples) // (period // 2)) % 2 == 0, 1.0, -1.0)
    return u + 0.0 * rng.normal(size=n_samples)


# ------------------------------------------------------------------- the thesis plant
@pytest.mark.parametrize(("epsilon", "seed"), [(0.1, 0), (0.4, 1)])
def test_identify_converges_through_outliers(epsilon, seed):
    d = _data(epsilon=epsilon, seed=seed)
    result = identify(d.u, d.z, 3, random_state=seed)
    assert metrics.parameter_error(result.tf, d.theta) < -1.5
    assert result.theta_history.shape == (2000, 7)  # a, b and the offset c
    assert abs(result.c) < 0.1
    # the one-sided outliers of 1000 are all flagged, and almost nothing else
    assert np.all(result.outliers[d.outliers])
    assert np.mean(result.outliers[~d.outliers]) < 0.01
    assert result.nobs == int(np.sum(~result.outliers)) >= 0.99 * np.sum(~d.outliers)


def test_identify_clean_data_flags_almost_nothing():
    d = _data(seed=3)
    u_sq = _square_wave(2000)
    u2, y2 = _general_plant(2000, 4, [-1.5, 0.7], [1.0, 0.5], 1, u=u_sq)
    for u, y in ((d.u, d.z), (u2, y2)):
        result = identify(u, y, 2 if u is u2 else 3, random_state=0)
        assert result.outliers.mean() <= 0.01


def test_offset_does_not_change_the_transfer_function():
    d = _data(1500, epsilon=0.1, seed=2)
    base = identify(d.u, d.z, 3, random_state=5)
    moved = identify(d.u + 5.0, d.z + 10.0, 3, random_state=5)
    for x, y in ((base.a, moved.a), (base.b, moved.b)):
        np.testing.assert_allclose(y, x, rtol=1e-3, atol=1e-3 * np.abs(x).max())
    # the operating point: A(1) y0 = B(1) u0 + c, shifted by (5, 10)
    A1, B1 = 1.0 + moved.a.sum(), moved.b.sum()
    assert moved.c - base.c == pytest.approx(10.0 * A1 - 5.0 * B1, rel=1e-2)


def test_delay_and_tf_with_poles_at_the_origin():
    u, y = _general_plant(1500, 1, [-0.7], [1.0], 3, c=2.0)
    result = identify(u, y, 1, delay=3, dt=0.08, random_state=0)
    np.testing.assert_allclose(result.a, [-0.7], atol=0.02)
    np.testing.assert_allclose(result.b, [1.0], atol=0.03)
    assert result.c == pytest.approx(2.0, abs=0.1)
    assert result.tf.dt == 0.08
    np.testing.assert_allclose(result.tf.den[0][0], [1.0, result.a[0], 0.0, 0.0])


def test_two_inputs_with_different_delays_through_outliers():
    u, y = _general_plant(2000, 7, [-1.2, 0.5], [[1.0, 0.4], [0.5, -0.3]], [1, 3])
    rng = np.random.default_rng(8)
    z = y.copy()
    bad = rng.random(y.size) < 0.1
    z[bad] += 1000.0
    result = identify(u, z, 2, delay=[1, 3], random_state=0)
    true = np.r_[-1.2, 0.5, 1.0, 0.4, 0.5, -0.3]
    est = result.params[:6]
    assert np.log10(np.linalg.norm(est - true) / np.linalg.norm(true)) < -1.5
    assert result.b.shape == (2, 2)
    assert (result.tf.ninputs, result.tf.noutputs) == (2, 1)
    assert np.all(result.outliers[bad])


def test_garbage_in_shows_as_a_low_fit_and_many_flags_warn():
    u, y = _general_plant(1500, 2, [-1.5, 0.7], [1.0, 0.5], 1, c=50.0)
    noise = np.random.default_rng(0).normal(size=1500)
    for uu, yy, options in ((y, u, {}), (noise, y, {}), (u, y, {"offset": False})):
        result = identify(uu[:1000], yy[:1000], 2, random_state=0, **options)
        assert result.compare(uu[1000:], yy[1000:]).fit < 50.0
    z = y.copy()
    z[np.random.default_rng(1).random(1500) < 0.3] += 1e3
    with pytest.warns(OutlierWarning, match="flagged") as caught:
        identify(u, z, 2, random_state=0)
    assert caught[0].filename == __file__  # the warning points at the caller's line


def _held_binary_plant(n_samples, seed, noise=0.05):
    """An output-error plant around 20 driven by a binary input held 5 samples, delay 2."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice([4.0, 6.0], n_samples // 5 + 1), 5)[:n_samples]
    x = np.zeros(n_samples)
    for k in range(3, n_samples):
        x[k] = 1.5 * x[k - 1] - 0.7 * x[k - 2] + (u[k - 2] - 5) + 0.5 * (u[k - 3] - 5)
    return u, 20 + x + noise * rng.standard_normal(n_samples)


def test_known_noise_refines_from_the_better_start():
    """Low-noise output-error data, R and Q given: the robust pass ends far from the
    offline start (a1 -1.31 on seed 0), and the known-noise refinement, a local optimiser,
    stayed there (validation fit 16 %); it is now also run from the offline start."""
    u_val, y_val = _held_binary_plant(600, 1)
    for seed in (0, 2):
        u, y = _held_binary_plant(600, seed)
        result = identify(u, y, 2, delay=2, R=0.0025, Q=1e-3, random_state=0)
        np.testing.assert_allclose(result.a, [-1.5, 0.7], atol=0.01)
        assert result.compare(u_val, y_val).fit > 98.0


def test_constant_or_garbage_output_is_an_error_or_a_warning_not_a_crash():
    u, y = _held_binary_plant(600, 0)
    with pytest.raises(ValueError, match="y is constant"):
        identify(u, np.full(600, 20.0), 2, delay=2)
    # u and y swapped: a two-level "output" whose plateaus the model predicts exactly
    # (every innovation 0 once the steps are flagged: log(0) raised "math domain error")
    with pytest.warns(OutlierWarning, match="u and y swapped"):
        identify(y, u, 2, delay=2, random_state=0)


def test_statistics_cover_the_truth_and_summary_reads():
    d = _data(2000, seed=11)
    result = identify(d.u, d.z, 3, offset=False, R=0.02, Q=0.02, random_state=0)
    true = np.r_[-1.8, 1.3, -0.4, 1.0, 0.0, 0.0]
    ci = result.conf_int(0.001)
    assert np.all((ci[:, 0] <= true) & (true <= ci[:, 1]))
    assert result.cov_params().shape == (6, 6)
    assert np.all(result.bse > 0)
    assert np.isfinite([result.llf, result.aic, result.bic]).all()
    assert result.bic > result.aic  # log(N) > 2
    text = str(result.summary())
    assert "std err" in text and "a1" in text and "BIC" in text
    fr = result.frequency_response(alpha=0.05)
    assert fr.magnitude_bounds.shape == (2, 1, fr.omega.size)
    assert np.all(fr.magnitude_bounds[0] <= fr.magnitude + 1e-12)
    mag = np.abs(control.frequency_response(result.tf, fr.omega).complex).reshape(-1)
    np.testing.assert_allclose(fr.magnitude[0], mag, rtol=1e-9)
    fig = result.plot_bode()
    assert len(fig.axes) == 2


def test_refine_none_and_bad_refine():
    d = _data(1000, epsilon=0.1, seed=12)
    result = identify(d.u, d.z, 3, refine=None, random_state=0)
    assert result.ml is None and np.isnan(result.aic)
    assert metrics.parameter_error(result.tf, d.theta) < -1.3
    with pytest.raises(ValueError, match="refine"):
        identify(d.u, d.z, 3, refine="pem")


def test_validation_methods_and_json_round_trip():
    d = _data(1500, seed=13)
    result = identify(d.u[:1000], d.z[:1000], 3, offset=False, random_state=0)
    cmp = result.compare(d.u[1000:], d.z[1000:])
    assert cmp.fit > 60.0
    back = Model.from_dict(json.loads(json.dumps(result.to_dict())))
    assert back.compare(d.u[1000:], d.z[1000:]).fit == pytest.approx(cmp.fit, abs=1e-9)
    pred = result.predict(d.u[1000:], d.z[1000:], horizon=1)
    assert np.nanstd(d.z[1000:] - pred) < np.nanstd(d.z[1000:])
    res = result.residuals(d.u[1000:], d.z[1000:])
    assert res.acf.shape[0] == 26 and res.white
    with pytest.raises(ValueError, match="format"):
        Model.from_dict({**result.to_dict(), "format": "robustid.model/0"})
    assert type(Identification.from_dict(result.to_dict())) is Identification


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("theta", [0.1] * 5, r"theta must have shape \(6,\)"),
        ("cov", [[1.0]], r"cov must be a \(6, 6\) matrix"),
        ("dt", -1, "dt must be a finite number > 0"),
        ("offset", "false", "'offset' must be true or false"),
        ("order", 2.7, "order must be an integer"),
        ("a", [0.0, 0.0, 0.0], "'a' disagrees with its 'theta'"),
        ("den", [[1.0, 0.5]], "'den' disagrees with its 'theta'"),
        ("time_unit", "min", "'time_unit' must be 's' or 'sample'"),
    ],
)
def test_a_hand_edited_model_json_is_refused_naming_the_key(key, value, match):
    """Each of these was accepted: a short theta failed in numpy's reshape, a 1 x 1 cov
    broke summary() later, "false" read as True, 2.7 as order 2, and edits to a, b, c,
    num or den were ignored without a word (theta alone rebuilds the model)."""
    d = _data(600, seed=13)
    doc = identify(d.u, d.z, 3, offset=False, random_state=0).to_dict()
    with pytest.raises(ValueError, match=match):
        Model.from_dict({**doc, key: value})


def test_frequency_response_checks_alpha_and_omega():
    """alpha = 0 gave an infinite band, alpha = -0.1 NaN, 1.5 a band upside down; NaN,
    negative or above-Nyquist frequencies were accepted."""
    d = _data(600, seed=13)
    m = identify(d.u, d.z, 3, offset=False, random_state=0)
    for alpha in (0, -0.1, 1.5):
        with pytest.raises(ValueError, match="alpha must be in"):
            m.frequency_response([1.0], alpha=alpha)
    with pytest.raises(TypeError, match="alpha"):
        m.frequency_response([1.0], alpha=None)
    for omega in ([np.nan], [-1.0, 1.0], [4.0], []):
        with pytest.raises(ValueError, match="omega"):
            m.frequency_response(omega)
    assert m.frequency_response([np.pi]).magnitude.shape == (1, 1)


def test_an_indefinite_covariance_still_gives_a_model():
    """The observed information of a short step record (47 of 200 samples flagged) has an
    indefinite inverse: the argument check of Model refused it and identify raised."""
    d = simulate(
        thesis_plant(), 200, u=np.r_[np.zeros(40), np.ones(160)], epsilon=0.05, random_state=1
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = identify(d.u, d.z, 3, random_state=0)
    assert np.all(np.isfinite(result.params)) and result.cov.shape == (7, 7)
    assert "coef" in str(result.summary())


def test_degenerate_data_give_clear_errors():
    d = _data(600, seed=13)
    with pytest.raises(ValueError, match="u and y hold no samples"):
        identify(np.zeros(0), np.zeros(0), 2)
    with pytest.raises(ValueError, match="squares overflow"):
        identify(d.u, d.z * 1e300, 3)
    with pytest.raises(ValueError, match="got window=5"):
        identify(d.u, d.z, 3, window=5)
    with pytest.raises(TypeError, match="u must be real"):
        identify(d.u + 1j, d.z, 3)
    with pytest.raises(TypeError, match="text or complex"):  # read as numbers before
        identify(pd.Series(d.u.astype(str), dtype=object), d.z, 3)
    y = d.z.copy()
    y[400:] = np.nan  # the sensor lost during the hold-out third: every score was NaN
    with pytest.raises(ValueError, match="held-out part .* has 0 measured outputs"):
        robustid.select_structure(d.u, y, orders=[1, 2], delays=[1], criterion="validation")
    with pytest.raises(ValueError, match="holdout must be a share in"):
        robustid.select_structure(d.u, d.z, orders=[1], delays=[1], criterion="validation",
                                  holdout=1.0)


def test_missing_samples_and_a_thesis_start():
    d = _data(epsilon=0.1, seed=6)
    u, z = d.u.copy(), d.z.copy()
    z[100:110] = np.nan
    u[500] = np.nan
    result = identify(u, z, 3, init=None, R=0.02, Q=0.02, offset=False)
    assert result.start is None
    assert metrics.parameter_error(result.tf, d.theta) < -1.5
    assert result.missing[100:110].all() and result.missing[500]
    assert not result.outliers[result.missing].any()
    with pytest.raises(ValueError, match="R must be given"):
        identify(d.u, d.z, 3, init="none")


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((np.zeros(100), np.zeros(99), 3), {}, r"\(100,\).*\(99,\)"),
        ((np.zeros((100, 2)), np.zeros(100), 3), {"delay": [1, 2, 3]}, "delay"),
        ((np.zeros(100), np.zeros(100), 1), {"delay": -1}, "delay must be >= 0"),
        ((np.zeros(100), np.zeros(100), 1), {"delay": 1.5}, "delay"),
        ((np.zeros(100), np.zeros(100), 0), {}, "order must be an integer >= 1"),
        ((np.zeros(100), np.zeros(100), 1), {"init": "xyz"}, "init must be None or one of"),
        ((np.zeros(100), np.zeros(100), 1), {"psi": "tukey"}, "psi must be one of"),
        ((np.zeros(100), np.zeros(100), 1), {"R": -1.0}, "R must be a finite number > 0"),
        ((np.zeros(100), np.zeros(100), 1), {"dt": 0.0}, "dt must be a finite number > 0"),
        ((np.ones(200), np.arange(200.0), 2), {}, "persistently exciting"),
    ],
)
def test_identify_rejects_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        identify(*args, **kwargs)


# ------------------------------------------------------------------------------ pandas
def test_pandas_workflow_with_time_index_two_inputs_and_a_gap():
    u, y = _general_plant(1600, 21, [-1.2, 0.5], [[1.0, 0.4], [0.5, -0.3]], [1, 2], c=3.0)
    idx = pd.date_range("2026-01-01", periods=1600, freq="50ms")
    df = pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1], "y": y}, index=idx)
    gap = df.index[400:500]
    est = df.iloc[:1200].drop(gap)
    result = identify(est, u=["u1", "u2"], y="y", order=2, delay=[1, 2], random_state=0)
    assert result.dt == pytest.approx(0.05)
    assert result.missing.sum() == 100 and result.missing[400:500].all()
    assert result.u_names == ("u1", "u2")
    val = df.iloc[1200:]
    assert result.compare(val[["u1", "u2"]].to_numpy(), val["y"].to_numpy()).fit > 90.0
    with pytest.raises(ValueError, match="irregular"):
        bad = df.iloc[:300].copy()
        bad.index = bad.index + pd.to_timedelta(np.r_[0, 7, np.zeros(298)], unit="ms")
        identify(bad, u=["u1", "u2"], y="y", order=2)


def test_pandas_inputs_frame_and_column_vector_output():
    """identify(df[["u1", "u2"]], df["y"]) and df[["y"]] or a (N, 1) array as the output,
    as a statsmodels user writes them: the same model as the column-name form."""
    u, y = _general_plant(800, 22, [-1.2, 0.5], [[1.0, 0.4], [0.5, -0.3]], [1, 2], c=3.0)
    df = pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1], "temp": y})
    ref = identify(df, u=["u1", "u2"], y="temp", order=2, delay=[1, 2], random_state=0)
    for yy in (df["temp"], df[["temp"]], y[:, None]):
        res = identify(df[["u1", "u2"]], yy, 2, delay=[1, 2], random_state=0)
        np.testing.assert_array_equal(res.params, ref.params)
        assert res.u_names == ("u1", "u2")
    assert identify(df[["u1", "u2"]], df[["temp"]], 2, delay=[1, 2]).y_name == "temp"
    with pytest.raises(ValueError, match=r"y shape \(N,\) or \(N, 1\) \(one output\)"):
        identify(u, np.c_[y, y], 2)


def test_pandas_u_and_y_with_different_indexes_is_an_error():
    """Series of u and y on different indexes were paired by position (a shifted y gave a
    model of the wrong delay, silently); now a clear error, as statsmodels gives."""
    u, y = _general_plant(400, 23, [-0.5], [[1.0]], [1])
    idx = pd.date_range("2026-01-01", periods=400, freq="1s")
    us, ys = pd.Series(u, index=idx), pd.Series(y, index=idx + pd.Timedelta("3s"))
    with pytest.raises(ValueError, match="different indexes: align them first"):
        identify(us, ys, 1)
    res = identify(us, ys.set_axis(idx), 1)
    assert res.dt == pytest.approx(1.0)


def test_validation_methods_read_pandas_like_identify():
    """A validation DataFrame with a gap in its time index: the stretches on either side
    are separate experiments, each with its own initial state (the gap was spliced out and
    the fit fell from 99 to 80 %); another sample time warns; predict starts from the
    least-squares initial state (it started from 0, 20 below the operating point)."""
    u, y = _held_binary_plant(600, 0)
    est = pd.DataFrame({"u": u, "y": y},
                       index=pd.date_range("2026-01-01", periods=600, freq="100ms"))
    result = identify(est, u="u", y="y", order=2, delay=2, random_state=0)
    u2, y2 = _held_binary_plant(600, 1)
    val = pd.DataFrame({"u": u2, "y": y2}, index=est.index)
    whole = result.compare(val[["u"]], val["y"]).fit
    gap = val.drop(val.index[200:260])
    assert result.compare(gap[["u"]], gap["y"]).fit == pytest.approx(whole, abs=0.5)
    assert whole > 98.0
    slow = val.set_axis(pd.date_range("2026-01-01", periods=600, freq="300ms"))
    with pytest.warns(UserWarning, match="sampled every 0.3 s, the model every 0.1 s"):
        result.compare(slow[["u"]], slow["y"])
    e = y2 - result.predict(u2, y2)
    assert np.max(np.abs(e[:5])) < 10 * np.sqrt(result.R)
    cut = est.drop(est.index[100:120])
    streams = identify_many({"a": cut["u"]}, {"a": cut["y"]}, 2, delay=2, progress=False)
    assert streams["a"].dt == pytest.approx(0.1) and streams["a"].missing.sum() == 20


def test_a_float_seconds_index_gives_dt_and_the_columns_name_the_model(tmp_path):
    """The README's ``read_csv(..., index_col="t")`` on a time column in seconds gives a
    float index, which identify ignored (dt 1); its column names are the labels of
    ``model.tf`` (they were u[0] / y[0]), of the JSON, of the residual plot and of the
    compare plot, whose time axis is the record's (it started at 0)."""
    import matplotlib.pyplot as plt

    u, y = _held_binary_plant(900, 0)
    csv = tmp_path / "plant.csv"
    pd.DataFrame({"t": 2.0 * np.arange(900), "lamp": u, "temp": y}).to_csv(csv, index=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # pandas: the seconds are no dates
        df = pd.read_csv(csv, index_col="t", parse_dates=True)
    assert df.index.dtype == float
    est, val = df.iloc[:600], df.iloc[600:]
    model = identify(est, u="lamp", y="temp", order=2, delay=2, random_state=0)
    assert model.dt == 2.0 and model.time_unit == "s"
    assert model.tf.input_labels == ["lamp"] and model.tf.output_labels == ["temp"]
    back = Model.from_dict(json.loads(json.dumps(model.to_dict())))
    assert (back.tf.input_labels, back.tf.output_labels, back.dt) == (["lamp"], ["temp"], 2.0)
    res = model.compare(val[["lamp"]], val["temp"])
    fig = res.plot()
    ax = fig.axes[0]
    assert ax.get_lines()[0].get_xdata()[0] == 1200.0 and ax.get_ylabel() == "temp"
    assert ax.get_xlabel() == "time (s)"
    plt.close(fig)
    fig = model.residuals(val[["lamp"]], val["temp"]).plot()
    assert "with 'lamp'" in fig.axes[1].get_title()
    plt.close(fig)
    # a model JSON written before the names and the time unit were kept still reads
    old = {k: v for k, v in model.to_dict().items() if k not in ("u_names", "y_name",
                                                                    "time_unit")}
    legacy = Model.from_dict(old)
    assert legacy.tf.input_labels == ["u"] and legacy.dt == 2.0 and legacy.time_unit == "s"


def test_sample_time_from_any_index_and_a_warning_when_none():
    """Integer indexes are seconds, or sample numbers with dt given (row k at k dt; their
    gaps are missing samples); a Timedelta index gives dt; an index or a column of times
    that gives none warns that dt = 1 is assumed; a RangeIndex and arrays are silent."""
    from robustid.data._record import as_record

    u, y = _held_binary_plant(300, 0)
    rec = as_record(None, pd.Series(u, index=10 * np.arange(300)), y, dt=0.1)
    assert rec.dt == pytest.approx(1.0) and rec.start == pytest.approx(0.0)
    kept = np.r_[0:100, 101:300]
    rec = as_record(None, pd.Series(u[kept], index=kept + 50), y[kept], dt=0.5)
    assert rec.dt == 0.5 and np.isnan(rec.y[100]) and rec.y.size == 300
    assert rec.start == pytest.approx(25.0)
    assert as_record(None, pd.Series(u, index=2 * np.arange(300)), y).dt == 2.0
    rec = as_record(None, pd.Series(u, index=pd.to_timedelta(np.arange(300), unit="s")), y)
    assert rec.dt == 1.0 and rec.note is None
    df = pd.DataFrame({"u": u, "y": y})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = identify(df, u="u", y="y", order=2, delay=2, random_state=0)  # RangeIndex
    assert model.dt == 1.0 and model.time_unit == "sample"
    assert model.plot_bode().axes[1].get_xlabel() == "frequency (rad/sample)"
    named = df.set_axis([f"row{k}" for k in range(300)])
    with pytest.warns(UserWarning, match=r"holds no time.*dt = 1 \(one sample\) is assumed"):
        assert identify(named, u="u", y="y", order=2, delay=2, random_state=0).dt == 1.0
    stamped = df.assign(when=pd.date_range("2026-01-01", periods=300, freq="2s"))
    with pytest.warns(UserWarning, match=r"column 'when' holds times.*set_index\('when'\)"):
        identify(stamped, u="u", y="y", order=2, delay=2, random_state=0)
    with pytest.warns(UserWarning, match="dt = 0.5 s is given, the time index steps by 2 s"):
        identify(stamped.set_index("when"), u="u", y="y", order=2, delay=2, dt=0.5,
                 random_state=0)
    with pytest.raises(ValueError, match="strictly increasing"):
        as_record(None, pd.Series(u, index=np.r_[np.nan, np.arange(1.0, 300.0)]), y)


def test_plot_shows_the_final_model_and_plot_convergence_the_robust_pass():
    """plot() drew the robust pass (its a1, its weights) beside the final flags; it now
    shows the final model on the estimation data: the output with the flagged samples,
    the model's simulation and its fit, the inputs, the weights of the final fit (0 where
    flagged, as the summary counts); legends beside the axes, not over the traces."""
    import matplotlib.pyplot as plt

    u, y = _held_binary_plant(600, 0)
    z = y.copy()
    z[50::40] += 30.0
    idx = pd.Index(100.0 + 0.5 * np.arange(600))
    result = identify(pd.Series(u, idx, name="heater"), pd.Series(z, idx, name="temp"), 2,
                      delay=2, random_state=0)
    assert result.outliers[50::40].all()
    fig = result.plot()
    ax_y, ax_u, ax_w = fig.axes
    measured, simulated, flagged = ax_y.get_lines()
    assert flagged.get_xdata().size == result.outliers.sum()
    used = ~(result.outliers | result.missing)
    ref = Model.compare(result, u, np.where(used, z, np.nan), offset="model")
    np.testing.assert_allclose(simulated.get_ydata(), ref.y_hat)
    assert f"fit {ref.fit:.1f} %" in simulated.get_label() and ref.fit > 95.0
    assert simulated.get_xdata()[0] == 100.0 and ax_w.get_xlabel() == "time (s)"
    assert ax_y.get_ylim()[1] < z.max()  # the spikes at the axis' edge, not squeezing it
    weights = ax_w.get_lines()[0].get_ydata()
    assert np.all(weights[result.outliers] == 0.0)
    assert np.isnan(weights[0])  # before the delay reaches the record: not in the fit
    assert np.all((weights[used][1:] > 0.0) & (weights[used][1:] <= 1.0))
    assert f"{result.outliers.sum()} flagged" in ax_w.get_title()
    assert ax_u.get_lines()[0].get_label() == "heater" and ax_y.get_ylabel() == "temp"
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.get_legend().get_window_extent().x0 >= ax.get_window_extent().x1
    plt.close(fig)
    fig = result.plot_convergence(truth=[-1.5, 0.7, 1.0, 0.5, 5.0], fig=plt.figure())
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_ydata(),
                                  result.theta_history[:, 0])
    assert "robust pass" in fig.axes[0].get_title()
    plt.close(fig)


def test_bode_band_of_the_log_magnitude_stays_above_zero():
    """The band of |G| by the delta method crossed 0 where the standard error exceeded the
    magnitude (the axis ran to -6000 dB); the band of log |G| cannot. Frequencies in rad/s
    with a known dt, the Nyquist frequency drawn."""
    import matplotlib.pyplot as plt

    s = esr.Structure(2, delay=2)
    model = Model(s, [-1.2, 0.5, 1.0, -0.9], dt=0.5, cov=0.2 * np.eye(4), u_names="heater",
                  y_name="temp")
    fr = model.frequency_response()
    assert np.all(fr.magnitude_bounds[0] > 0.0)
    ratio = fr.magnitude_bounds[1] / fr.magnitude
    np.testing.assert_allclose(fr.magnitude / fr.magnitude_bounds[0], ratio)  # even in dB
    assert fr.magnitude_bounds[0].min() < 0.5 * fr.magnitude.min()  # a wide band indeed
    fig = model.plot_bode()
    ax_m, ax_p = fig.axes
    assert ax_m.get_ylim()[0] > -200.0
    assert ax_p.get_xlabel() == "frequency (rad/s)"
    nyquist = [ln for ln in ax_m.get_lines() if "Nyquist" in ln.get_label()]
    assert nyquist and nyquist[0].get_xdata()[0] == pytest.approx(2 * np.pi)
    assert ax_m.get_lines()[0].get_label() == "heater → temp"
    plt.close(fig)


@pytest.mark.parametrize("order", [2, 3])
def test_bode_of_the_heating_model_stays_above_minus_200_db(order):
    """DaISy heating (order 3: the band of |G| reached 0 near Nyquist, -6000 dB)."""
    import matplotlib.pyplot as plt

    u, y = _daisy("heating_system")
    n_est = 2 * y.size // 3
    df = pd.DataFrame({"lamp": u[:n_est], "temp": y[:n_est]}, index=2.0 * np.arange(n_est))
    model = identify(df, u="lamp", y="temp", order=order, delay=2, random_state=0)
    assert model.dt == 2.0
    fig = model.plot_bode()
    assert fig.axes[0].get_ylim()[0] > -200.0
    plt.close(fig)


def test_leading_missing_inputs_are_held_at_the_first_known_one():
    """Inputs missing at the start of a record are taken at rest at the first known input
    (as before the record), not 0: at an operating point of 50 that was a fake step."""
    rng = np.random.default_rng(3)
    u = 50.0 + rng.normal(size=300)
    y = lfilter([0.0, 0.1], [1.0, -0.9], u - 50.0) + 50.0 + 0.01 * rng.normal(size=300)
    model = Model(esr.Structure(1, offset=True), np.r_[-0.9, 0.1, 0.0])
    u_gap = u.copy()
    u_gap[:3] = np.nan
    e = y - model.predict(u_gap, y)
    assert np.max(np.abs(e[1:])) < 0.5  # was 5 where u[0..2] entered as 0


def test_identify_many_dicts_and_process_pool():
    runs = {f"s{s}": _data(600, epsilon=0.1, seed=s) for s in range(3)}
    us = {k: r.u for k, r in runs.items()}
    zs = {k: r.z for k, r in runs.items()}
    serial = identify_many(us, zs, 3, progress=False, random_state=11)
    assert list(serial) == list(runs)
    with ProcessPoolExecutor(max_workers=2) as pool:
        parallel = identify_many(
            list(us.values()), list(zs.values()), 3, executor=pool, progress=False,
            random_state=11,
        )
    assert all(isinstance(r, Identification) for r in parallel)
    for s, p in zip(serial.values(), parallel, strict=True):
        np.testing.assert_array_equal(s.params, p.params)
        np.testing.assert_array_equal(s.outliers, p.outliers)
    with pytest.raises(ValueError, match="same number of streams"):
        identify_many(list(us.values()), list(zs.values())[:2], 3, progress=False)


# --------------------------------------------------------------------------------- CLI
def test_cli_identify_validate_round_trip(tmp_path, capsys):
    d = _data(1500, epsilon=0.1, seed=8)
    est, val = tmp_path / "est.csv", tmp_path / "val.csv"
    t = 0.1 * np.arange(1500)
    for path, sl in ((est, slice(0, 1000)), (val, slice(1000, 1500))):
        np.savetxt(path, np.c_[t[sl], d.z[sl], d.u[sl]], delimiter=",", header="t,out,inp",
                   comments="")
    out_json, out_png = tmp_path / "fit.json", tmp_path / "fit.png"
    argv = [str(est), "--order", "3", "--u", "inp", "--y", "out", "--time-column", "t"]
    argv += ["--validate", str(val), "--json", str(out_json), "--plot", str(out_png)]
    assert main(["identify", *argv]) == 0
    out = capsys.readouterr().out
    assert "z^3" in out and "flagged" in out
    fit_identify = float(out.split("validation fit on")[1].split(":")[1].split("%")[0])
    doc = json.loads(out_json.read_text())
    assert doc["dt"] == pytest.approx(0.1) and doc["delay"] == [1] and doc["offset"] is True
    assert out_png.stat().st_size > 0
    assert main(["validate", str(out_json), str(val)]) == 0
    fit_validate = float(capsys.readouterr().out.split(":")[-1].split("%")[0])
    assert fit_validate == pytest.approx(fit_identify, abs=0.01)
    model = Model.from_dict(doc)
    table = pd.read_csv(val)
    fit_api = model.compare(table["inp"].to_numpy(), table["out"].to_numpy()).fit
    assert fit_api == pytest.approx(fit_validate, abs=0.01)


def test_cli_says_when_dt_is_assumed_and_reads_sample_numbers(tmp_path, capsys):
    """Without --time-column and --dt the CLI gave dt = 1 without a word; an integer time
    column with --dt holds sample numbers (row k at k dt: every 10th sample logged at
    0.05 s is a record sampled every 0.5 s, which read as 0.05 s)."""
    u, y = _held_binary_plant(400, 0)
    csv, doc = tmp_path / "plant.csv", tmp_path / "m.json"
    pd.DataFrame({"k": 10 * np.arange(400), "u": u, "y": y}).to_csv(csv, index=False)
    argv = ["identify", str(csv), "--order", "2", "--delay", "2", "--json", str(doc)]
    assert main(argv) == 0
    assert "dt = 1 assumed (no --time-column, no --dt)" in capsys.readouterr().out
    assert json.loads(doc.read_text())["time_unit"] == "sample"
    assert main([*argv, "--time-column", "k", "--dt", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "dt = 0.5" in out and "assumed" not in out
    assert json.loads(doc.read_text())["time_unit"] == "s"


def test_cli_errors_exit_2_with_a_message(tmp_path, capsys):
    csv = tmp_path / "data.csv"
    csv.write_text("u,y\n1,2\n")
    assert main(["identify", str(csv), "--order", "1", "--y", "nope"]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    assert main(["identify", str(tmp_path / "missing.csv"), "--order", "1"]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["identify", str(csv), "--order", "1", "--init", "none"]) == 2
    assert "--R" in capsys.readouterr().err
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "robustid.model/0"}))
    assert main(["validate", str(other), str(csv)]) == 2
    assert "format" in capsys.readouterr().err
    header = tmp_path / "header.csv"  # an IndexError deep in the reader
    header.write_text("u,y\n")
    assert main(["identify", str(header), "--order", "1"]) == 2
    assert "has no data rows" in capsys.readouterr().err


def test_cli_reads_spreadsheet_exports_and_names_the_bad_cell(tmp_path, capsys):
    """Semicolons, spaces after the separators, a validation file with a gap in its time
    column (the stretches are separate experiments); a text cell or an empty time stamp
    is named by its row, a column named twice is an error."""
    u, y = _held_binary_plant(600, 0)
    u2, y2 = _held_binary_plant(600, 1)
    t = 0.1 * np.arange(600)
    est, val, model = tmp_path / "est.csv", tmp_path / "val.csv", tmp_path / "m.json"
    rows = (f"{a}; {b}; {c}" for a, b, c in zip(t, u, y, strict=True))
    est.write_text("t; u; y\n" + "\n".join(rows))
    keep = np.r_[0:200, 260:600]
    pd.DataFrame({"t": t[keep], "u": u2[keep], "y": y2[keep]}).to_csv(val, index=False)
    argv = ["identify", str(est), "--order", "2", "--delay", "2", "--time-column", "t"]
    assert main([*argv, "--json", str(model)]) == 0
    capsys.readouterr()
    assert main(["validate", str(model), str(val), "--time-column", "t"]) == 0
    assert float(capsys.readouterr().out.split(":")[-1].strip(" %\n")) > 98.0
    bad = pd.DataFrame({"t": t, "u": u.astype(object), "y": y})
    bad.loc[17, "u"] = "ERR"
    bad.to_csv(est, index=False)
    assert main(argv) == 2
    assert "'ERR' in data row 18" in capsys.readouterr().err
    bad = pd.DataFrame({"t": t, "u": u, "y": y})
    bad.loc[5, "t"] = np.nan
    bad.to_csv(est, index=False)
    assert main(argv) == 2
    assert "time column 't' is empty in data row 6" in capsys.readouterr().err
    assert main(["identify", str(est), "--order", "2", "--u", "u,u"]) == 2
    assert "named twice" in capsys.readouterr().err
    # a European export: semicolons and decimal commas
    rows = (f"{a:.1f};{b:.6f};{c:.6f}".replace(".", ",") for a, b, c in zip(t, u, y, strict=True))
    est.write_text("t;u;y\n" + "\n".join(rows))
    assert main([*argv, "--validate", str(val)]) == 0
    assert float(capsys.readouterr().out.split(":")[-1].strip(" %\n")) > 98.0


# ------------------------------------------------------------------------ real records
def _daisy(name):
    rec = daisy(name)
    return rec.u, rec.y


def _protocol_fit(result, u, y):
    """The shared protocol's score: the dynamics on the mean-removed validation data."""
    s = result.structure
    dyn = esr.Structure(s.order, s.dim_u, s.delay, offset=False)
    return Model(dyn, result.params[: dyn.n_theta]).compare(u - u.mean(), y - y.mean()).fit


@pytest.mark.parametrize(
    ("name", "order", "delay", "target"),
    [("dryer", 2, 3, 91.0), ("heating_system", 2, 2, 90.0), ("heating_system", 3, 2, 89.5)],
)
def test_real_records_raw_data_clean_and_with_spikes(name, order, delay, target):
    u, y = _daisy(name)
    n_est = 2 * y.size // 3
    fits = []
    for share in (0.0, 0.15):
        rng = np.random.default_rng(1)
        z = y[:n_est].copy()
        bad = rng.random(n_est) < share
        z[bad] = y[:n_est].mean() + rng.choice([-10.0, 10.0], bad.sum()) * y[:n_est].std()
        with warnings.catch_warnings():
            warnings.simplefilter("error", OutlierWarning)
            result = identify(u[:n_est], z, order, delay=delay, random_state=0)
        assert np.all(result.outliers[bad])
        assert result.outliers[~bad].mean() <= 0.02
        fits.append(_protocol_fit(result, u[n_est:], y[n_est:]))
    assert fits[0] >= target
    assert abs(fits[1] - fits[0]) <= 2.0


# ----------------------------------------------------------------- structure selection
def test_select_structure_ignores_outliers():
    from robustid import select_structure

    u, y = _general_plant(800, 31, [-1.2, 0.5], [1.0, 0.4], 2, noise=0.05)
    z = y.copy()
    z[np.random.default_rng(32).random(800) < 0.1] += 1000.0
    picks = []
    for data in (y, z):
        sel = select_structure(u, data, orders=[1, 2, 3], delays=[1, 2, 3], random_state=0)
        picks.append((sel.order, sel.delay))
        assert list(sel.table.columns[:3]) == ["order", "delay", "n_params"]
        assert len(sel.table) == 9
    assert picks == [(2, 2), (2, 2)]


def test_candidate_start_is_consistent_on_output_error_data():
    """select_structure starts each candidate from an instrumental-variable ARX fit: on
    output-error data (white noise added to the output) least squares is biased, the IV
    estimate is not, so the refinement does not start far from the optimum."""
    from robustid.identification._stages import iv_start as _start
    from robustid.robust.offline import arx_regressors
    from robustid.validation import simulate

    rng = np.random.default_rng(4)
    st = esr.Structure(2, delay=1, offset=True)
    theta = np.array([-1.5, 0.7, 1.0, 0.5, 0.2])
    u = rng.normal(size=3000)
    x = simulate(st, theta, u)
    y = x + 0.5 * x.std() * rng.normal(size=u.size)  # 6 dB: LS-ARX badly biased
    flags = np.zeros(u.size, bool)
    iv = _start(st, u, y, flags)
    phi, target, _ = arx_regressors(u, y, 2, delay=1, intercept=True)
    ls = np.linalg.lstsq(phi, target, rcond=None)[0]
    ls_a = -ls[:2]
    assert np.abs(iv[:2] - theta[:2]).max() < 0.05
    assert np.abs(ls_a - theta[:2]).max() > 0.2
    y[[100, 2000]] = np.nan  # missing outputs (not flagged) keep the IV steps
    assert np.abs(_start(st, u, y, flags)[:2] - theta[:2]).max() < 0.05


def _structure_benchmark():
    """benchmarks/structure.py as a module (its random plants and records)."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "structure.py"
    spec = importlib.util.spec_from_file_location("structure_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("order", "delay", "seed"), [(4, 4, 11), (4, 3, 13)])
def test_common_flags_keep_the_absurd_values_the_start_flagged(order, delay, seed):
    """The flags shared by all candidates come from a moderate model with the shortest
    delay; on these records of the structure benchmark its one-step predictions let two
    or three outliers of 1000 through (they then ruled every candidate's likelihood: the
    chosen structures were (2, 5) and (4, 5)). Samples that the gross pre-screen and the
    start both flag stay flagged. (Those were the records of these seeds before the
    benchmark drew its plants from a random stream of their own; the seeds now give other
    plants, inputs and noise, on which the same must hold.)"""
    from robustid.identification.selection import common_flags

    bench = _structure_benchmark()
    u, z = bench.record(order, delay, seed, 1000, 0.1)
    _, clean = bench.record(order, delay, seed, 1000, 0.0)
    outliers = np.abs(z - clean) > 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        flags, _, _ = common_flags(u, z, esr.Structure(4, delay=1, offset=True), seed)
    assert not np.any(outliers & ~flags)


def test_structure_auto_and_its_errors():
    u, y = _general_plant(600, 33, [-0.6], [1.0], 3, c=1.0)
    result = identify(u, y, "auto", delay="auto", random_state=0)
    assert (result.order, result.delay) == (1, (3,))
    with pytest.raises(ValueError, match="too few samples for order selection"):
        identify(u[:8], y[:8], "auto", delay=1)


def test_auto_structure_on_noise_free_data_is_the_smallest_exact_order():
    """Noise-free records: the refinement's Huber scale (the MAD of innovations that are
    mostly exactly 0) raised ZeroDivisionError, and every order >= 2 fits to rounding
    error, which ranked order 6 first; the criterion's variance floor makes them tie."""
    u = np.repeat(np.random.default_rng(5).choice([-1.0, 1.0], 60), 5)
    y = 5.0 + lfilter([0.0, 0.1, 0.08], [1.0, -1.6, 0.8], u)
    result = identify(u, y, "auto", delay="auto", random_state=0)
    assert (result.order, result.delay) == (2, (1,))
    np.testing.assert_allclose(result.a, [-1.6, 0.8], atol=1e-6)


def test_auto_order_keeps_to_the_orders_the_input_excites():
    """A sum of two sines is persistently exciting of order 4: order="auto" chooses among
    orders 1 and 2 (it failed on the order-4 flagging model); a given order 3 is fitted
    with a warning that says so (it was an error)."""
    rng = np.random.default_rng(6)
    t = np.arange(600)
    u = np.sin(0.05 * t) + 0.5 * np.sin(0.31 * t)
    y = lfilter([0.0, 0.1, 0.08], [1.0, -1.6, 0.8], u) + 0.01 * rng.normal(size=t.size)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the start's 2SLS step is skipped
        result = identify(u, y, "auto", delay=1, random_state=0)
    assert result.order <= 2
    assert result.compare(u, y).fit > 90.0
    with pytest.warns(robustid.ExcitationWarning, match="rank 5 < 7; it supports order 2"):
        thin = identify(u, y, 3, random_state=0)
    assert thin.compare(u, y).fit > 90.0


def test_every_other_sample_missing_runs_without_the_offline_start():
    """Half-rate data (every other output missing): no complete ARX row, so the offline
    start says what to do instead; init=None then runs (the model screen, which has no
    scale either, keeps the gross flags: it raised, and P0 was NaN)."""
    u, y = _general_plant(600, 35, [-0.5], [1.0, 0.5], 1, noise=0.01)
    y[::2] = np.nan
    y[[101, 301]] = [50.0, -50.0]
    with pytest.raises(ValueError, match=r"init=None, R=\.\.\.\) runs the online filter"):
        identify(u, y, 2, random_state=0)
    result = identify(u, y, 2, init=None, R=1e-4, random_state=0)
    np.testing.assert_array_equal(np.flatnonzero(result.outliers), [101, 301])
    assert np.all(np.isfinite(result.params))


def test_auto_delay_at_the_longest_delay_tried_warns():
    """A dead time of 12 samples: at order 3 only delay 10 (lags 10–12) reaches it."""
    u, y = _general_plant(600, 34, [-0.6], [1.0], 12)
    with pytest.warns(UserWarning, match="chose 10, the longest delay it tries") as caught:
        result = identify(u, y, 3, delay="auto", random_state=0)
    assert result.delay == (10,)
    assert caught[0].filename == __file__


def test_auto_structure_on_the_dryer_record():
    u, y = _daisy("dryer")
    n_est = 2 * y.size // 3
    result = identify(u[:n_est], y[:n_est], "auto", delay="auto", random_state=0)
    assert result.delay == (3,)
    assert _protocol_fit(result, u[n_est:], y[n_est:]) >= 91.0


@pytest.mark.parametrize("k0", [30, 100])
def test_a_single_step_test_is_identified_not_screened_away(k0):
    """One input step in a record mostly at one level: the MAD of y is the noise's, so the
    gross screen flagged the transient (and a short first level), the start interpolated
    it away and identify returned a = [0.001, -0.008], b = [688, -683] (fit -1501 %);
    delay="auto" picked 9 for 1. The transient is the record's only excitation."""
    rng = np.random.default_rng(0)
    u = np.r_[np.zeros(k0), np.ones(600 - k0)]
    st = esr.Structure(2)
    y = robustid.validation.simulate(st, [-1.2, 0.5, 1.0, 0.4], u) + 0.02 * rng.normal(size=600)
    m = identify(u, y, 2, random_state=0)
    assert not m.start.screened  # the pre-screen's flags of the transient withdrawn
    np.testing.assert_allclose(m.a, [-1.2, 0.5], atol=0.03)
    np.testing.assert_allclose(m.b, [1.0, 0.4], atol=0.08)
    assert not m.outliers[k0 : k0 + 20].any() and m.compare(u, y).fit > 97.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        auto = identify(u, y, 2, delay="auto", random_state=0)
    assert auto.structure.delay == (1,)
    # with 5 % spikes and two bursts away from the steps (a second input steps at 400):
    # the outliers stay flagged, the transient does not
    rng = np.random.default_rng(1)
    u2 = np.c_[u, np.r_[np.zeros(400), np.ones(200)]]
    st2 = esr.Structure(2, 2)
    y2 = robustid.validation.simulate(st2, [-1.2, 0.5, 1.0, 0.4, 0.5, -0.3], u2)
    y2 += 0.02 * rng.normal(size=600)
    bad = np.zeros(600, dtype=bool)
    bad[rng.choice(np.arange(k0 + 30, 600), 30, replace=False)] = True
    bad[250:260] = bad[450:458] = True
    y2[bad] += 1000.0 * (0.5 + rng.random(bad.sum()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        m2 = identify(u2, y2, 2, random_state=0)
    assert m2.outliers[bad].all() and not m2.outliers[k0 : k0 + 20].any()
    np.testing.assert_allclose(m2.a, [-1.2, 0.5], atol=0.03)


# ------------------------------------------------------------------------- uncertainty
def test_online_theta_cov_agrees_with_the_refinement_in_magnitude():
    d = _data(2000, seed=14)
    result = identify(d.u, d.z, 3, offset=False, R=0.02, Q=0.02, random_state=0)
    from robustid import RobustPLID

    plid = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02, P0=10.0, x0=np.r_[np.zeros(3),
                      result.filter.x[3:, 0]])
    plid.run(d.z, d.u, history=False)
    ratio = np.sqrt(np.diag(plid.theta_cov)) / result.bse
    assert np.all((ratio > 0.2) & (ratio < 5.0)), ratio


def test_output_error_data_are_fitted_without_bias():
    errors, ses = [], []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        u = rng.normal(size=800)
        x = np.zeros(800)
        for k in range(1, 800):
            x[k] = 1.5 * x[k - 1] - 0.7 * x[k - 2] + u[k - 1] + 0.5 * u[k - 2] if k > 1 else 0.0
        y = x + 0.3 * rng.normal(size=800)
        result = identify(u, y, 2, offset=False, random_state=0)
        errors.append(result.params[:4] - [-1.5, 0.7, 1.0, 0.5])
        ses.append(result.bse[:4])
    errors, ses = np.array(errors), np.array(ses)
    mean, se_of_mean = errors.mean(axis=0), errors.std(axis=0, ddof=1) / np.sqrt(len(errors))
    assert np.all(np.abs(mean) < 3.0 * se_of_mean + 1e-12), (mean, se_of_mean)
    # the reported standard errors match the spread over the seeds
    ratio = errors.std(axis=0, ddof=1) / np.median(ses, axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


# ------------------------------------------------------------------------ thin input
def test_a_thin_input_is_fitted_with_a_warning_as_well_as_the_true_order():
    """A periodic input of 4 spectral lines excites orders up to 4: order 6 raised "u is
    not persistently exciting of order 12"; it now warns (naming the rank and the order it
    supports) and fits the validation part of the same spectrum as well as the true order
    3, the unidentified parameters with NaN standard errors, the band at the input's lines
    finite and order="auto" within the excited orders."""
    u, y = periodic_record(0)
    est, val = slice(0, 1200), slice(1200, None)
    true = identify(u[est], y[est], 3, random_state=0)
    with pytest.warns(robustid.ExcitationWarning, match=r"rank 9 < 13; it supports order 4") as w:
        thin = identify(u[est], y[est], 6, random_state=0)
    assert len(w) == 1 and w[0].filename == __file__
    fit_true = true.compare(u[val], y[val]).fit
    fit_thin = thin.compare(u[val], y[val]).fit
    assert fit_true > 96.0 and fit_thin >= 95.0 and fit_thin > fit_true - 0.5
    assert thin.ml.unidentified.shape == (13, 4) and true.ml.unidentified.shape == (7, 0)
    assert np.all(np.isnan(thin.bse[:12])) and np.all(np.isfinite(true.bse))
    assert np.all(np.isnan(thin.conf_int()[:12]))
    assert "4 directions of params" in str(thin.summary())
    lines = 2.0 * np.pi * np.array([1, 2, 3, 5]) / 40
    band = thin.frequency_response(lines).magnitude_bounds
    assert np.all(np.isfinite(band))
    assert np.all(band[0] <= np.abs(true.frequency_response(lines).response) * 1.01)
    back = Model.from_dict(json.loads(json.dumps(thin.to_dict())))
    np.testing.assert_array_equal(np.isnan(back.bse), np.isnan(thin.bse))
    auto = identify(u[est], y[est], "auto", delay=1, random_state=0)
    assert auto.order <= 4 and auto.compare(u[val], y[val]).fit >= 95.0


def test_a_given_order_the_input_does_not_excite_is_ranked_with_a_warning():
    """select_structure with only orders the input does not excite raised; it ranks the
    lowest with one warning (identify(order=6, delay="auto") took this path)."""
    u, y = periodic_record(1, n_samples=900)
    with pytest.warns(robustid.ExcitationWarning, match="supports order 4"):
        sel = robustid.select_structure(u, y, orders=[6], delays=[1, 2], random_state=0)
    # on this input u[k - 1] is a combination of u[k - 2 … k - 9]: order 6 cannot tell
    # delay 1 from 2, so both are ranked (and fitted), either may win
    assert sel.order == 6 and len(sel.table) == 2 and np.all(np.isfinite(sel.table["bic"]))


def test_auto_delay_with_heavy_spikes_on_a_short_several_input_record():
    """estimate_delay counted only the rows free of gross outliers in all n + 1 samples:
    with 30 % spikes 8 % of them at order 6, so "need at least 90 samples for max_delay 10
    and order 6, got 578"; the rows of clean targets (flagged regressors interpolated)
    now identify the delays."""
    rng = np.random.default_rng(0)
    u = rng.normal(size=(578, 3))
    structure = esr.Structure(2, dim_u=3, delay=[1, 2, 3], offset=True)
    theta = [-1.2, 0.5, 1.0, 0.4, 0.5, -0.3, 0.8, 0.2, 3.0]
    y = robustid.validation.simulate(structure, theta, u) + 0.05 * rng.normal(size=578)
    spikes = rng.choice(578, 173, replace=False)
    y[spikes] = np.mean(y) + rng.choice([-1.0, 1.0], 173) * 10.0 * np.std(y)
    assert robustid.estimate_delay(u, y, order=6) == (1, 2, 3)


def test_auto_order_beside_a_rich_input_keeps_the_orders_it_identifies():
    """A single sine beside a white input: the white input tells A, the sine two numbers
    of B_2, so orders up to 2 are identified; order selection kept to order 1 (every
    input had to be persistently exciting of order 2n) and missed the true order 2."""
    rng = np.random.default_rng(0)
    t = np.arange(1000)
    u = np.c_[rng.normal(size=1000), np.sin(0.3 * t)]
    structure = esr.Structure(2, 2, [1, 1], offset=True)
    y = robustid.validation.simulate(structure, [-1.2, 0.5, 1.0, 0.4, 0.5, -0.3, 1.0], u)
    y += 0.05 * rng.normal(size=1000)
    sel = robustid.select_structure(u, y, orders=[1, 2, 3], delays=[1], random_state=0)
    assert sel.order == 2 and set(sel.table["order"]) == {1, 2}
