"""Tests of robustid.robust.offline: LTS / LMS / MM / Huber, ARX rows and the outlier screen."""

from __future__ import annotations

import warnings
from itertools import combinations

import numpy as np
import pytest
import statsmodels.api as sm
from _helpers import periodic_record
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter
from statsmodels.datasets import stackloss
from statsmodels.robust.norms import HuberT

from robustid.robust._scale import mad_scale, median
from robustid.robust.offline import (
    LMS,
    LTS,
    ExcitationWarning,
    arx,
    arx_regressors,
    fit_huber,
    fit_mm,
    fit_robust,
    initial_guess,
    screen_outliers,
)
from robustid.robust.offline.arx import (
    _rolling_median_mad,
    check_excitation,
    excitation_ranks,
    unidentified_count,
)
from robustid.robust.offline.lts import best_distinct

PLANT_A = [1.0, -1.8, 1.3, -0.4]  # ALGORITHMS.md section 7: z^2 / (z^3 - 1.8 z^2 + 1.3 z - 0.4)


@pytest.fixture(scope="module")
def stack():
    data = stackloss.load_pandas().data
    return data.iloc[:, 0].to_numpy(), sm.add_constant(data.iloc[:, 1:].to_numpy())


def test_lts_reproduces_robustbase_ltsreg_on_stackloss(stack):
    # R: robustbase::ltsReg(stack.loss ~ ., data = stackloss, alpha = 0.5)
    res = LTS(*stack).fit(random_state=0)
    raw = [-37.32332647, 0.74092106, 0.39152672, 0.01113454]
    rew = [-37.65245890, 0.79768556, 0.57734046, -0.06706018]
    np.testing.assert_allclose(res.raw_params, raw, atol=1e-6)
    assert res.objective == pytest.approx(2.9323912, abs=1e-6)
    np.testing.assert_allclose(res.params, rew, atol=1e-6)
    assert res.scale == pytest.approx(1.921877, abs=1e-6)
    np.testing.assert_array_equal(np.flatnonzero(res.outliers) + 1, [1, 3, 4, 21])
    assert res.h == 13 and res.best_subset.size == 13 and res.nobs == 21


def test_lts_reweighted_inference_is_least_squares_on_the_inliers(stack):
    y, x = stack
    res = LTS(y, x).fit(random_state=0)
    inl = res.weights == 1
    ols = sm.OLS(y[inl], x[inl]).fit()
    np.testing.assert_allclose(res.params, ols.params, rtol=1e-12)
    np.testing.assert_allclose(res.bse, ols.bse, rtol=1e-10)
    np.testing.assert_allclose(res.cov_params(), ols.cov_params(), rtol=1e-10)


def test_lts_objective_is_the_exhaustive_optimum():
    # independent check: enumerate every h-subset of a small problem
    rng = np.random.default_rng(3)
    n = 14
    x = np.column_stack([np.ones(n), rng.normal(size=n)])
    y = x @ [0.5, -1.0] + rng.standard_t(2, size=n)
    h = (n + 3) // 2
    best = min(
        np.sum(sm.OLS(y[list(s)], x[list(s)]).fit().resid ** 2) for s in combinations(range(n), h)
    )
    assert LTS(y, x).fit(random_state=0).objective == pytest.approx(best, rel=1e-10)


def _leverage_data(seed: int):
    rng = np.random.default_rng(seed)
    n, beta = 200, np.array([1.0, 2.0, -1.0])
    x = np.column_stack([np.ones(n), rng.normal(size=(n, 2))])
    y = x @ beta + 0.5 * rng.normal(size=n)
    bad = rng.choice(n, 60, replace=False)  # 30 % bad leverage points
    x[bad, 1:] = rng.normal(10.0, 0.5, size=(60, 2))
    y[bad] = rng.normal(-50.0, 1.0, size=60)
    return y, x, beta, bad


@pytest.mark.parametrize("seed", [0, 1])
def test_high_breakdown_fits_recover_coefficients_where_ols_and_huber_fail(seed):
    y, x, beta, bad = _leverage_data(seed)
    for res in (LTS(y, x).fit(random_state=seed), LMS(y, x).fit(random_state=seed), fit_mm(y, x)):
        assert np.max(np.abs(res.params - beta)) < 0.2, res.method
        assert res.outliers[bad].all(), res.method
    assert np.max(np.abs(LTS(y, x).fit(random_state=seed).raw_params - beta)) < 0.3
    for params in (sm.OLS(y, x).fit().params, sm.RLM(y, x, M=HuberT()).fit().params):
        assert np.max(np.abs(params - beta)) > 1.0
    assert np.max(np.abs(fit_huber(y, x).params - beta)) > 1.0


def test_large_n_nested_search_and_refine():
    rng = np.random.default_rng(5)
    n, beta = 1500, rng.normal(size=4)
    x = np.column_stack([np.ones(n), rng.normal(size=(n, 3))])
    y = x @ beta + 0.1 * rng.normal(size=n)
    bad = rng.random(n) < 0.4
    y[bad] += rng.normal(30.0, 5.0, bad.sum())
    res = LTS(y, x).fit(n_starts=200, random_state=0)
    assert np.max(np.abs(res.params - beta)) < 0.03
    # robustbase's reweighted scale treats the 40 % rejected rows as Gaussian tails
    # (too large here); the least-squares scale of the inliers does not
    assert res.inlier_scale == pytest.approx(0.1, rel=0.1)
    assert res.scale > 1.5 * res.inlier_scale
    clean = LTS(y[~bad], x[~bad]).fit(n_starts=200, random_state=0)
    assert clean.scale == pytest.approx(0.1, rel=0.1)
    refined = res.refine()
    assert refined.method == "lts+M"
    assert np.max(np.abs(refined.params - beta)) < 0.03
    # the adaptive search (the start's) needs far fewer starts at 40 % outliers here, and
    # finds the same fit: with w = 0.6, p = 4, 0.999 needs N = 50 per subsample
    fast = LTS(y, x).fit(n_starts=500, random_state=0, confidence=0.999)
    np.testing.assert_allclose(fast.params, res.params, atol=1e-8)


def test_lms_objective_and_scale_definitions(stack):
    y, x = stack
    res = LMS(y, x).fit(random_state=0)
    r2 = np.sort((y - x @ res.raw_params) ** 2)
    assert res.objective == pytest.approx(r2[res.h - 1], rel=1e-12)
    assert res.raw_scale == pytest.approx(1.4826 * (1 + 5 / (21 - 4)) * np.sqrt(r2[res.h - 1]))
    # no elemental fit has a smaller h-th ordered squared residual
    for s in combinations(range(21), 4):
        b = np.linalg.lstsq(x[list(s)], y[list(s)], rcond=None)[0]
        assert np.sort((y - x @ b) ** 2)[res.h - 1] >= res.objective * (1 - 1e-9)


@pytest.mark.parametrize("method", ["lts", "lms"])
def test_deterministic_for_a_given_random_state(method):
    y, x, _, _ = _leverage_data(2)
    a = fit_robust(y, x, method, random_state=7, n_starts=50, exhaustive=False)
    b = fit_robust(
        y, x, method, random_state=np.random.default_rng(7), n_starts=50, exhaustive=False
    )
    np.testing.assert_array_equal(a.params, b.params)
    np.testing.assert_array_equal(a.outliers, b.outliers)


def test_nan_rows_are_missing(stack):
    y, x = stack
    y_nan = np.r_[y, np.nan]
    x_nan = np.vstack([x, np.ones(4)])
    res = LTS(y_nan, x_nan).fit(random_state=0)
    ref = LTS(y, x).fit(random_state=0)
    np.testing.assert_allclose(res.params, ref.params, rtol=1e-12)
    assert res.nobs == 21 and np.isnan(res.resid[-1]) and not res.outliers[-1]


def test_regression_validation(stack):
    y, x = stack
    with pytest.raises(ValueError, match="exog must have shape"):
        LTS(y[:-1], x)
    with pytest.raises(ValueError, match="h must be in"):
        LTS(y, x, h=5)
    with pytest.raises(ValueError, match="need more than"):
        LTS(y[:6], x[:6])
    with pytest.raises(ValueError, match="rank deficient"):
        LTS(y, np.column_stack([x, x[:, 1]]))
    with pytest.raises(ValueError, match="n_starts"):
        LTS(y, x).fit(n_starts=0)
    for bad in ("0.9", True, 1.0, np.nan):
        with pytest.raises(ValueError, match="confidence must be None or a number"):
            LTS(y, x).fit(confidence=bad)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 0"):
        LTS(y, x).fit(max_iter=-1)
    full = LTS(y, x, h=y.size).fit(random_state=0, max_iter=10**11)  # nothing trimmed
    np.testing.assert_allclose(full.raw_params, np.linalg.lstsq(x, y, rcond=None)[0])
    with pytest.raises(ValueError, match="method must be one of"):
        fit_robust(y, x, "ols")


def test_arx_regressors_hand_built_example():
    u = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    y = np.array([10.0, 20.0, 30.0, np.nan, 50.0, 60.0])
    phi, target, k = arx_regressors(u, y, 2)
    # rows k = 1..4: [y[k], y[k-1], u[k], u[k-1]] -> y[k+1]; rows touching y[3] = NaN drop
    np.testing.assert_array_equal(k, [1])
    np.testing.assert_array_equal(phi, [[20.0, 10.0, 2.0, 1.0]])
    np.testing.assert_array_equal(target, [30.0])
    y[3] = 40.0
    phi, target, k = arx_regressors(u, y, 2, mask=np.array([0, 0, 0, 0, 1, 0], dtype=bool))
    np.testing.assert_array_equal(k, [1, 2])
    np.testing.assert_array_equal(phi[1], [30.0, 20.0, 3.0, 2.0])
    np.testing.assert_array_equal(target, [30.0, 40.0])


def test_arx_rows_fit_the_difference_equation():
    rng = np.random.default_rng(0)
    u = rng.normal(size=300)
    y = lfilter([0.0, 1.0, 0.5], PLANT_A, u)
    phi, target, _ = arx_regressors(u, y, 3)
    theta = np.linalg.lstsq(phi, target, rcond=None)[0]
    np.testing.assert_allclose(theta, [1.8, -1.3, 0.4, 1.0, 0.5, 0.0], atol=1e-9)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([1.0, 2.0], [1.0, 2.0, 3.0], 1), "same length"),
        (([1.0, 2.0], [1.0, 2.0], 0), "order must be an integer >= 1"),
        (([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 3), "at least order \\+ 1 = 4 samples"),
        (([1.0, 2.0, 3.0], [np.nan] * 3, 1), "y is all NaN"),
        (([1.0, 2.0, 3.0], [1.0, np.nan, 3.0], 1), "no complete regression row"),
    ],
)
def test_arx_validation(args, match):
    with pytest.raises(ValueError, match=match):
        arx_regressors(*args)
    with pytest.raises(TypeError, match="order"):
        arx_regressors([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 1.5)


def _plant_output(seed: int, size: int = 2000):
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, np.sqrt(2.0), size)
    y = 2.0 * lfilter([0.0, 1.0], PLANT_A, u) + rng.normal(0.0, np.sqrt(0.02), size)
    return rng, u, y  # std(y) ~ 10


@pytest.mark.parametrize("seed", [0, 1])
def test_screen_handles_40_percent_one_sided_outliers(seed):
    rng, u, y = _plant_output(seed)
    bad = rng.random(y.size) < 0.4
    flags = screen_outliers(y + 1000.0 * bad)
    assert 8.0 < y.std() < 12.0
    assert flags[bad].mean() > 0.99
    assert flags[~bad].mean() < 0.03
    _, _, k = arx_regressors(u, y + 1000.0 * bad, 3, mask=flags)
    touched = np.any(bad[k[:, None] + np.arange(-2, 2)], axis=1)
    assert k.size > 100 and touched.mean() < 0.5


def test_screen_handles_a_burst_where_short_windows_have_an_outlier_majority():
    # thesis 5.4: 100 consecutive outliers; a single 51-sample rolling median sits on them
    rng, _, y = _plant_output(2, 1000)
    bad = np.zeros(y.size, dtype=bool)
    bad[400:500] = True
    bad |= rng.random(y.size) < 0.05
    flags = screen_outliers(y + 1000.0 * bad, window=51)
    assert flags[bad].all() and flags[~bad].mean() < 0.03
    med, scale, _ = _rolling_median_mad(y + 1000.0 * bad, 51)  # the plain one-pass rule
    assert (np.abs(y + 1000.0 * bad - med) > 3.5 * scale)[bad].mean() < 0.5


def test_screen_constant_stretch_and_nan():
    # a quantised slow signal: windows are mostly constant (MAD 0), the floor keeps the
    # one-level steps unflagged
    y = np.r_[np.round(3.0 * np.sin(np.arange(600) / 50.0)), [np.nan]]
    y[300] += 1e3
    flags = screen_outliers(y)
    np.testing.assert_array_equal(np.flatnonzero(flags), [300])
    with pytest.raises(ValueError, match="window"):
        screen_outliers(y, window=1)
    with pytest.raises(ValueError, match="y is all NaN"):
        screen_outliers([np.nan, np.nan])


# ------------------------------------------------------------------------ thin input
@settings(max_examples=25)
@given(
    lines=st.lists(st.integers(1, 19), min_size=1, max_size=5, unique=True),
    order=st.integers(1, 6),
    offset=st.booleans(),
)
def test_a_sum_of_s_sines_excites_the_orders_up_to_s(lines, order, offset):
    """A multisine of s lines (no DC, none at Nyquist) has lagged rank min(2n, 2s): it is
    fitted with an ExcitationWarning naming that rank and the order s it supports when
    2n > 2s (it raised), and leaves 2n - 2s directions of θ unidentified."""
    s = len(lines)
    k = np.arange(400)
    u = sum(np.cos(2.0 * np.pi * h * k / 40.0 + 0.3 * h) for h in lines)
    rank = min(2 * order, 2 * s) + offset
    assert excitation_ranks(u, order, offset=offset).tolist() == [rank]
    assert unidentified_count(u, order, offset=offset) == max(0, 2 * order - 2 * s)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = check_excitation(u, order, offset=offset)
    assert d == max(0, 2 * order - 2 * s)
    assert len(caught) == (order > s)
    if caught:
        assert caught[0].category is ExcitationWarning
        assert f"rank {rank} < {2 * order + offset}; it supports order {s}" in str(
            caught[0].message)


def test_only_an_input_without_information_is_refused():
    for u, match in [(np.full(50, 2.0), "u is constant"), (np.full(50, np.nan), "no finite")]:
        with pytest.raises(ValueError, match=match):
            check_excitation(u, 2, offset=True)
    with pytest.raises(ValueError, match=r"u\[:, 1\] is constant"):
        check_excitation(np.column_stack([np.arange(50.0) % 7, np.ones(50)]), 1)


def test_the_start_on_a_thin_input_is_a_minimum_norm_2sls_fit():
    """The 2SLS step was skipped (with a warning) whenever the lagged instruments were
    rank deficient, even for an order the input excites; it is now rank-revealing."""
    u, y = periodic_record(2, n_samples=1200)
    for order in (3, 6):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            guess = initial_guess(u, y, order, offset=True, random_state=0)
        kinds = {w.category for w in caught}
        assert kinds == ({ExcitationWarning} if order > 4 else set()), [
            str(w.message) for w in caught]
        assert guess.method == "lts+iv" and np.all(np.isfinite(guess.theta))
        ok = np.isfinite(guess.P0).all() and np.all(np.linalg.eigvalsh(guess.P0) > 0)
        assert ok


# ------------------------------------------------------------------ cheap pieces of identify
@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.floats(-1e6, 1e6), st.just(np.nan), st.just(0.5)),
                min_size=1, max_size=60))
def test_median_is_numpy_median_bit_for_bit(x):
    """The partial-sort median of the robust scales is np.median exactly (NaN included),
    and mad_scale is the MAD of the finite entries computed with np.median."""
    x = np.array(x)
    want = np.median(x)
    got = median(x)
    assert (np.isnan(got) and np.isnan(want)) or got == want
    finite = x[np.isfinite(x)]
    if finite.size:
        assert mad_scale(x) == 1.4826 * np.median(np.abs(finite - np.median(finite)))


def test_best_distinct_keeps_the_first_of_rows_equal_to_ten_decimals():
    """Ordered by the objective (ties: in input order), a row equal to a kept one within
    10 decimals is dropped, and at most k are kept."""
    beta = np.array([[1.0, 2.0], [1.0 + 1e-12, 2.0], [0.0, 1.0], [3.0, 3.0], [-0.0, 1.0]])
    obj = np.array([0.5, 0.1, 0.2, 0.2, 0.0])
    np.testing.assert_array_equal(best_distinct(beta, obj),
                                  [[-0.0, 1.0], [1.0 + 1e-12, 2.0], [3.0, 3.0]])
    np.testing.assert_array_equal(best_distinct(beta, obj, k=2), [[-0.0, 1.0], [1.0 + 1e-12, 2.0]])


def test_excitation_ranks_remembered_by_content():
    """A rank asked for again is the one computed; another input of the same size gets its
    own; the memory keeps a bounded number of inputs."""
    k = np.arange(400)
    rich = np.random.default_rng(0).normal(size=400)
    thin = np.cos(2.0 * np.pi * k / 40.0)
    for _ in range(2):
        assert excitation_ranks(rich, 3, offset=True).tolist() == [7]
        assert excitation_ranks(thin, 3, offset=True).tolist() == [3]
    thin[:] = rich  # the same array, new content: not the remembered rank
    assert excitation_ranks(thin, 3, offset=True).tolist() == [7]
    for shift in range(2 * arx._lagged_rank.kept):
        excitation_ranks(np.roll(rich, shift), 2)
    assert len(arx._lagged_rank.memory) <= arx._lagged_rank.kept
