"""The compiled kernels of the offline start against numpy / SVD least squares."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.lib.stride_tricks import sliding_window_view

from robustid.robust.offline._kernels import rolling_median_mad, subset_normal_fits

pytestmark = pytest.mark.slow  # compiles the numba kernels


def _numpy_rolling(x, window):
    half = window // 2
    view = sliding_window_view(np.pad(x, half, constant_values=np.nan), 2 * half + 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(view, axis=1)
        scale = 1.4826 * np.nanmedian(np.abs(view - med[:, None]), axis=1)
    return med, scale, np.isfinite(view).sum(axis=1)


values = st.one_of(
    st.floats(-5, 5, allow_nan=False),
    st.sampled_from([np.nan, np.nan, np.inf, -np.inf, 0.0, 1.0]),
)


@settings(max_examples=150, deadline=None)
@given(st.lists(values, min_size=1, max_size=120), st.sampled_from([3, 5, 11, 51]))
def test_rolling_median_mad_equals_nanmedian(x, window):
    x = np.array(x)
    got = rolling_median_mad(x, window, 1.4826)
    for g, w in zip(got, _numpy_rolling(x, window), strict=True):
        np.testing.assert_array_equal(g, w)


def test_subset_normal_fits_match_svd_least_squares():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 5))
    y = x @ rng.normal(size=5) + rng.normal(size=200)
    idx = np.sort(rng.permuted(np.tile(np.arange(200), (20, 1)), axis=1)[:, :60], axis=1)
    beta, good = subset_normal_fits(x, y, idx, 1e-8)
    assert good.all()
    for k in range(20):
        ref = np.linalg.lstsq(x[idx[k]], y[idx[k]], rcond=None)[0]
        np.testing.assert_allclose(beta[k], ref, rtol=1e-10, atol=1e-12)


def test_subset_normal_fits_reject_rank_deficient_subsets():
    x = np.column_stack([np.ones(10), np.ones(10), np.arange(10.0)])
    beta, good = subset_normal_fits(x, np.arange(10.0), np.array([[0, 1, 2, 3]]), 1e-8)
    assert not good.any()


def _lts_problem(seed: int, ties: bool):
    rng = np.random.default_rng(seed)
    x = np.column_stack([np.ones(400), rng.normal(size=(400, 3))])
    y = x @ [1.0, 2.0, -1.0, 0.5] + rng.normal(size=400)
    y[rng.random(400) < 0.3] += 20.0
    if ties:  # many equal squared residuals: the tie rule of the selection
        x, y = np.round(x), np.round(y)
    starts = np.linalg.lstsq(x[:40], y[:40], rcond=None)[0] + rng.normal(size=(60, 4))
    return x, y, starts


def _reference_c_steps(x, y, h, starts, n_steps):
    """The C-steps written plainly: the h smallest squared residuals (ties: the first
    rows), least squares by the normal equations, each start on its own."""
    out = []
    for b in starts:
        subset = np.sort(np.argsort((y - x @ b) ** 2, kind="stable")[:h])
        for _ in range(500 if n_steps is None else n_steps):
            xs = x[subset]
            b = np.linalg.solve(xs.T @ xs, xs.T @ y[subset])
            new = np.sort(np.argsort((y - x @ b) ** 2, kind="stable")[:h])
            done = np.array_equal(new, subset)
            subset = new
            if n_steps is None and done:
                break
        out.append((b, subset))
    return np.array([b for b, _ in out]), np.array([s for _, s in out])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("ties", [False, True])
@pytest.mark.parametrize("n_steps", [2, None])
def test_compiled_c_steps_equal_a_plain_loop(seed, ties, n_steps):
    """The compiled C-steps (a pivot guessed from the previous step, candidates that meet
    an earlier candidate's subset finishing on its path) equal the plain loop."""
    from robustid.robust.offline.lts import c_steps

    x, y, starts = _lts_problem(seed, ties)
    h = 203
    beta, obj, subset = c_steps(x, y, h, starts, n_steps=n_steps)
    ref_beta, ref_subset = _reference_c_steps(x, y, h, starts, n_steps)
    np.testing.assert_array_equal(subset, ref_subset)
    np.testing.assert_allclose(beta, ref_beta, rtol=1e-9, atol=1e-9)
    r2 = (y[None, :] - beta @ x.T) ** 2
    np.testing.assert_allclose(obj, np.take_along_axis(r2, subset, axis=1).sum(axis=1))
    if n_steps is None:  # the 60 starts end on few distinct subsets: paths were shared
        assert len({tuple(s) for s in subset}) < len(starts) / 2


def test_selection_equals_numpy_partition_with_guesses_and_many_ties():
    """The C-steps' selection (a guessed first pivot; the three-way fallback once many
    equal values stall the Lomuto partition) returns numpy's k-th smallest value."""
    from robustid.robust.offline._kernels import _select

    rng = np.random.default_rng(0)
    for trial in range(600):
        n = int(rng.integers(1, 400))
        a = rng.normal(size=n)
        if trial % 3 == 1:
            a = np.round(a * 2.0)  # a few distinct values
        if trial % 3 == 2:
            a[:] = 3.0  # all equal: the fallback
        k = int(rng.integers(0, n))
        guess = float(rng.choice([-1.0, 0.0, abs(rng.normal()), 3.0, np.inf]))
        assert _select(a.copy(), n, k, guess) == np.partition(a, k)[k]
