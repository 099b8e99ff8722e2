"""Compiled kernels of the offline start (numba, compiled lazily on first call, cached).

:func:`rolling_median_mad` is the centred rolling median / MAD of
:func:`robustid.robust.offline.screen_outliers` (:ref:`theory-start`): a sorted window with
insertion and deletion, O(N w) instead of a sort per window. It reproduces
``numpy.nanmedian`` exactly: the median of ``c`` values is ``(s[l] + s[h]) / 2`` with
``l = h = c // 2`` for odd ``c`` and ``l = c // 2 - 1`` for even ``c`` (the formula of
``numpy.ma.median``), and the MAD is the same median of ``|s_i - m|``.

:func:`subset_normal_fits` is the least-squares step of the FAST-LTS C-steps
(:mod:`robustid.robust.offline.lts`): the normal equations of many row subsets, without
gathering the rows; :func:`concentrate` runs the C-steps themselves, one candidate at a
time (residuals, the ``h`` smallest by a partial sort, the normal equations on those
rows, until the subset repeats); :func:`independent_subsets` draws elemental subsets that are
nonsingular by construction (for designs where almost every random subset is singular).

:func:`sequential_clean` is the model-based outlier cleaner of
:func:`robustid.robust.offline.initial_guess`: a forward pass of one-step ARX predictions from
the cleaned past.
"""

from __future__ import annotations

import math

import numpy as np

from ..._jit import helper, kernel
from ..._linalg import cholesky_lower, inverse_from_cholesky, norm1

__all__ = [
    "rolling_median_mad",
    "subset_normal_fits",
    "concentrate",
    "independent_subsets",
    "raw_errors",
    "sequential_clean",
]


# The small helpers of the sorted window (and _select_three_way) are inlined into their
# callers: compiled on their own, each was compiled twice on a first call, for the literal
# 0 that starts a count and again for int64 (about 0.9 s of the cold first identify:
# rolling_median_mad 2.9 -> 2.5 s, concentrate 7.3 -> 6.8 s, run time unchanged). So are the
# two tests of sequential_clean's rare frozen-run branch (4.4 -> 3.7 s: two libraries fewer,
# each optimised and turned into machine code on its own and again inside its caller).
# Inlining larger or hot helpers (the PLID update and time update, the likelihood's
# companion products, _subset_hashes) compiled slower, not faster.
@helper(inline="always", error_model="python")
def _insert(buf, c, v):
    """Insert ``v`` into the sorted ``buf[:c]`` (returns the new count)."""
    i = c
    while i > 0 and buf[i - 1] > v:
        buf[i] = buf[i - 1]
        i -= 1
    buf[i] = v
    return c + 1


@helper(inline="always", error_model="python")
def _delete(buf, c, v):
    """Remove one copy of ``v`` from the sorted ``buf[:c]`` (returns the new count)."""
    lo, hi = 0, c  # first index with buf[i] >= v (a binary search; compiles faster than
    while lo < hi:  # np.searchsorted)
        mid = (lo + hi) // 2
        if buf[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    for i in range(lo, c - 1):
        buf[i] = buf[i + 1]
    return c - 1


@helper(inline="always", error_model="python")
def _mid(lo, hi):
    return (lo + hi) / 2.0


@helper(inline="always", error_model="python")
def _sorted_median(s, c):
    h = c // 2
    return _mid(s[h - 1 + c % 2], s[h])


@helper()
def _mad(s, c, med):
    """Median of ``|s_i - med|`` over the sorted ``s[:c]`` (NaN deviations skipped)."""
    if not (math.isfinite(med) and math.isfinite(s[0]) and math.isfinite(s[c - 1])):
        # ±inf in the window (rare): sort the deviations by insertion, O(c²)
        dev = np.empty(c)
        m = 0
        for i in range(c):
            d = abs(s[i] - med)
            if not math.isnan(d):
                m = _insert(dev, m, d)
        return _sorted_median(dev, m) if m else math.nan
    # the deviations of the two halves increase away from the median: select from them
    k_lo, k_hi = (c - 1) // 2, c // 2
    return _mid(_kth_deviation(s, c, med, k_lo), _kth_deviation(s, c, med, k_hi))


@helper()
def _kth_deviation(s, c, med, k):
    """``k``-th smallest ``|s_i - med|`` (0-based) over the sorted ``s[:c]``, O(log c).

    The deviations form two sorted runs, ``A_i = |s[c//2 - 1 - i] - med|`` (left half)
    and ``B_j = |s[c//2 + j] - med|``; binary search for the number ``a`` of the ``k + 1``
    smallest taken from ``A``.
    """
    left, right = c // 2 - 1, c // 2
    n_a, n_b = left + 1, c - right
    lo, hi = max(0, k + 1 - n_b), min(k + 1, n_a)
    while lo < hi:
        a = (lo + hi) // 2
        if abs(s[left - a] - med) < abs(s[right + k - a] - med):
            lo = a + 1
        else:
            hi = a
    best = -math.inf
    if lo > 0:
        best = abs(s[left - lo + 1] - med)
    if k + 1 - lo > 0:
        best = max(best, abs(s[right + k - lo] - med))
    return best


@kernel()
def rolling_median_mad(x, window, mad_to_sigma):
    """Centred rolling median, ``mad_to_sigma * MAD`` and count of the finite values.

    Parameters
    ----------
    x : ndarray, shape (N,)
        Samples; NaN are missing (left out), ``±inf`` are values.
    window : int
        Odd window length ``2 h + 1``; windows are cut at the edges (NaN padding).
    mad_to_sigma : float
        Factor of the MAD (1.4826 for a normal scale).

    Returns
    -------
    median, scale : ndarray, shape (N,)
        NaN where a window holds no value.
    count : ndarray of int, shape (N,)
        Finite values in each window.

    Examples
    --------
    >>> med, scale, count = rolling_median_mad(np.array([1.0, 5.0, 2.0, np.nan]), 3, 1.0)
    >>> med.tolist(), scale.tolist(), count.tolist()
    ([3.0, 2.0, 3.5, 2.0], [2.0, 1.0, 1.5, 0.0], [2, 3, 2, 1])
    """
    n = x.size
    half = window // 2
    buf = np.empty(min(window, n) + 1)
    med = np.empty(n)
    scale = np.empty(n)
    count = np.empty(n, np.int64)
    c = 0
    finite = 0
    for j in range(min(half, n)):
        if not math.isnan(x[j]):
            c = _insert(buf, c, x[j])
            finite += math.isfinite(x[j])
    for k in range(n):
        j = k + half
        if j < n and not math.isnan(x[j]):
            c = _insert(buf, c, x[j])
            finite += math.isfinite(x[j])
        j = k - half - 1
        if j >= 0 and not math.isnan(x[j]):
            c = _delete(buf, c, x[j])
            finite -= math.isfinite(x[j])
        count[k] = finite
        if c == 0:
            med[k] = scale[k] = math.nan
            continue
        med[k] = _sorted_median(buf, c)
        scale[k] = mad_to_sigma * _mad(buf, c, med[k])
    return med, scale, count


@kernel()
def subset_normal_fits(x, y, idx, rcond):
    """Least squares on each row subset by Cholesky of its ``p × p`` Gram matrix.

    For subset ``S = idx[k]``: ``G = X_Sᵀ X_S``, ``β = G⁻¹ X_Sᵀ y_S``, accepted when the
    Cholesky factorisation succeeds and ``1 / (‖G‖₁ ‖G⁻¹‖₁) > rcond`` (the 1-norm
    condition number bounds the 2-norm one within a factor ``p``).

    Parameters
    ----------
    x : ndarray, shape (n, p)
    y : ndarray, shape (n,)
    idx : ndarray of int, shape (K, m)
    rcond : float
        Smallest accepted reciprocal condition number.

    Returns
    -------
    beta : ndarray, shape (K, p)
        Coefficients (undefined where ``good`` is False).
    good : ndarray of bool, shape (K,)

    Examples
    --------
    >>> x = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 2.0]])
    >>> y = x @ np.array([1.0, 2.0])
    >>> beta, good = subset_normal_fits(x, y, np.array([[0, 1, 2], [2, 3, 3]]), 1e-8)
    >>> np.round(beta[0], 12).tolist(), good.tolist()
    ([1.0, 2.0], [True, False])
    """
    n_sub, m = idx.shape
    p = x.shape[1]
    beta = np.zeros((n_sub, p))
    good = np.zeros(n_sub, dtype=np.bool_)
    gram = np.empty((p, p))
    low = np.empty((p, p))
    li = np.zeros((p, p))
    inv = np.empty((p, p))
    rhs = np.empty(p)
    for k in range(n_sub):
        gram[:] = 0.0
        rhs[:] = 0.0
        for t in range(m):
            row = idx[k, t]
            yr = y[row]
            for i in range(p):
                xi = x[row, i]
                rhs[i] += xi * yr
                for j in range(p):
                    gram[i, j] += xi * x[row, j]
        if cholesky_lower(gram, low) and inverse_from_cholesky(low, li, inv):
            if norm1(gram) * norm1(inv) * rcond < 1.0:
                good[k] = True
                for i in range(p):
                    for j in range(p):
                        beta[k, i] += inv[i, j] * rhs[j]
    return beta, good


@kernel()
def _select(a, n, k, guess):
    """The ``k``-th smallest of ``a[:n]`` (0-based; ``a`` reordered; no NaN).

    Quickselect with a median-of-three pivot and a branch-free Lomuto partition (the
    comparisons of residuals are unpredictable, a branch per element costs more than
    the work); :func:`_select_three_way` after too many rounds (many equal values). A ``guess``
    >= 0 of the value (the previous C-step's) is the first pivot: one pass splits the
    values at it, and the search goes on in the side that holds the answer (small when
    the guess is just above the answer, as it is late in the C-steps).
    """
    lo, hi = 0, n - 1
    if guess >= 0.0:
        store = 0
        for i in range(n):
            v = a[i]
            a[i] = a[store]
            a[store] = v
            store += 1 if v < guess else 0
        if store > k:
            hi = store - 1
        else:
            lo = store
    rounds = 0
    while lo < hi:
        rounds += 1
        if rounds > 64:  # many equal values: Lomuto peels them off one by one
            return _select_three_way(a, lo, hi, k)
        mid = (lo + hi) // 2
        if a[mid] < a[lo]:
            a[mid], a[lo] = a[lo], a[mid]
        if a[hi] < a[lo]:
            a[hi], a[lo] = a[lo], a[hi]
        if a[mid] < a[hi]:  # the median of the three to a[hi]
            a[hi], a[mid] = a[mid], a[hi]
        pivot = a[hi]
        store = lo
        for i in range(lo, hi):
            v = a[i]
            a[i] = a[store]
            a[store] = v
            store += 1 if v < pivot else 0
        a[hi] = a[store]
        a[store] = pivot
        if k == store:
            return pivot
        if k < store:
            hi = store - 1
        else:
            lo = store + 1
    return a[k]


@helper(inline="always", error_model="python")
def _select_three_way(a, lo, hi, k):
    """The ``k``-th smallest of ``a[lo:hi + 1]``: quickselect with a three-way partition
    (``<``, ``==``, ``>`` the pivot), linear however many values are equal."""
    while lo < hi:
        pivot = a[(lo + hi) // 2]
        lt, i, gt = lo, lo, hi
        while i <= gt:
            v = a[i]
            if v < pivot:
                a[i] = a[lt]
                a[lt] = v
                lt += 1
                i += 1
            elif v > pivot:
                a[i] = a[gt]
                a[gt] = v
                gt -= 1
            else:
                i += 1
        if k < lt:
            hi = lt - 1
        elif k > gt:
            lo = gt + 1
        else:
            return pivot
    return a[k]


@helper()
def _trim(x, y, b, h, r2, buf, sel, guess):
    """Squared residuals of ``b`` into ``r2``; ``sel`` the rows of the ``h`` smallest in
    increasing order (ties at the ``h``-th value: the first rows); returns their sum in
    row order and the ``h``-th smallest (``guess``: of :func:`_select`). Branch-free loops
    (the comparisons are unpredictable)."""
    n, p = x.shape
    for i in range(n):
        acc = y[i]
        for j in range(p):
            acc -= x[i, j] * b[j]
        r2[i] = acc * acc
        buf[i] = r2[i]
    t = _select(buf, n, h - 1, guess)
    c = 0
    obj = 0.0
    for i in range(n):
        v = r2[i]
        take = v <= t
        sel[c] = i
        c += 1 if take else 0
        obj += v if take else 0.0
    if c != h:  # values equal to the h-th one beyond it: the first rows of them
        c = 0
        obj = 0.0
        ties = h
        for i in range(n):
            if r2[i] < t:
                ties -= 1
        for i in range(n):
            v = r2[i]
            if v < t or (v == t and ties > 0):
                if not v < t:
                    ties -= 1
                sel[c] = i
                c += 1
                obj += v
    return obj, t


@_trim.python_form
def _trim_numpy(x, y, b, h, r2, buf, sel, guess):
    """:func:`_trim` with numpy, one column at a time: the residuals subtract the same
    products in the same order, the ``h``-th smallest is the same value, the sum runs in
    row order (a cumulative sum), so the same bits."""
    n, p = x.shape
    acc = y[:n].astype(np.float64)
    for j in range(p):
        acc -= x[:, j] * b[j]
    r2[:n] = acc * acc
    t = np.partition(r2[:n], h - 1)[h - 1]
    take = r2[:n] <= t
    if np.count_nonzero(take) != h:  # values equal to the h-th one: the first rows of them
        take = r2[:n] < t
        take[np.flatnonzero(r2[:n] == t)[: h - np.count_nonzero(take)]] = True
    rows = np.flatnonzero(take)
    sel[:h] = rows
    return np.cumsum(np.concatenate(([0.0], r2[rows])))[-1], t


@helper()
def _normal_equations(x, y, sel, h, gram, rhs):
    """``XᵀX`` and ``Xᵀy`` of the rows ``sel[:h]`` into ``gram`` and ``rhs``, summed in
    the order of ``sel``."""
    p = x.shape[1]
    gram[:] = 0.0
    rhs[:] = 0.0
    for t in range(h):
        row = sel[t]
        yr = y[row]
        for i in range(p):
            xi = x[row, i]
            rhs[i] += xi * yr
            for j in range(i + 1):
                gram[i, j] += xi * x[row, j]
    for i in range(p):
        for j in range(i):
            gram[j, i] = gram[i, j]


@_normal_equations.python_form
def _normal_equations_numpy(x, y, sel, h, gram, rhs):
    """:func:`_normal_equations` with numpy: the same products summed in the same order
    from 0 (a cumulative sum), so the same bits."""
    xs, ys = x[sel[:h]], y[sel[:h]]
    p = xs.shape[1]
    rhs[:] = np.cumsum(np.concatenate((np.zeros((1, p)), xs * ys[:, None])), axis=0)[-1]
    products = xs[:, :, None] * xs[:, None, :]
    gram[:] = np.cumsum(np.concatenate((np.zeros((1, p, p)), products)), axis=0)[-1]


#: Subsets :func:`concentrate` remembers when iterating to convergence.
SEEN_CAP = 100_000


@helper()
def _subset_hashes(sel, h):
    """Two polynomial hashes (mod 2⁶⁴) of the sorted subset ``sel[:h]``."""
    h1 = np.uint64(1469598103934665603)
    h2 = np.uint64(7)
    m1 = np.uint64(1099511628211)
    m2 = np.uint64(6364136223846793005)
    for t in range(h):
        v = np.uint64(sel[t] + 1)
        h1 = h1 * m1 + v
        h2 = (h2 ^ v) * m2
    return h1, h2


@kernel()
def concentrate(x, y, h, beta0, n_steps, max_iter, rcond):
    """C-steps of FAST-LTS from each start (the compiled
    :func:`robustid.robust.offline.lts.c_steps`).

    Each step refits least squares (normal equations, accepted as in
    :func:`subset_normal_fits`) on the ``h`` rows with the smallest squared residuals,
    summed in row order; ``n_steps >= 0`` steps, or (``n_steps < 0``) until the subset
    repeats, at most ``max_iter`` steps. A candidate stops where the subset repeats: its
    later steps would refit the same rows, so the result equals iterating all together.
    To convergence, a candidate whose subset is one an earlier candidate met on its way
    to convergence (within the step budget) finishes on that candidate's path: it
    would repeat its steps (the subsets are compared by two 64-bit hashes; the first
    ``SEEN_CAP`` subsets met are remembered).

    Returns
    -------
    beta : ndarray, shape (K, p)
    objective : ndarray, shape (K,)
        Sum of the ``h`` smallest squared residuals of each returned fit.
    subset : ndarray of int, shape (K, h)
        Sorted ``h``-subset of each fit.
    good : ndarray of bool, shape (K,)
        False where a Gram matrix was too ill-conditioned (finish those otherwise).
    """
    n, p = x.shape
    n_sub = beta0.shape[0]
    steps = n_steps if n_steps >= 0 else max_iter
    beta = np.empty((n_sub, p))
    objective = np.empty(n_sub)
    subset = np.zeros((n_sub, h), np.int64)
    good = np.ones(n_sub, np.bool_)
    r2 = np.empty(n)
    buf = np.empty(n)
    sel = np.zeros(n + 1, np.int64)
    new = np.zeros(n + 1, np.int64)
    b = np.empty(p)
    gram = np.empty((p, p))
    low = np.empty((p, p))
    li = np.zeros((p, p))
    inv = np.empty((p, p))
    rhs = np.empty(p)
    guess = -1.0  # the h-th smallest squared residual of the last step (none yet)
    # to convergence: the subsets met by earlier candidates (two 64-bit hashes, the
    # candidate, the step); a candidate that meets one follows that candidate's path
    size = min(n_sub * (steps + 1), SEEN_CAP) if n_steps < 0 else 1
    seen1 = np.empty(size, np.uint64)
    seen2 = np.empty(size, np.uint64)
    seen_k = np.empty(size, np.int64)
    seen_t = np.empty(size, np.int64)
    n_seen = 0
    n_steps_done = np.zeros(n_sub, np.int64)
    converged = np.zeros(n_sub, np.bool_)
    for k in range(n_sub):
        for j in range(p):
            b[j] = beta0[k, j]
        obj, guess = _trim(x, y, b, h, r2, buf, sel, guess)
        first_seen = n_seen
        follow, rest = -1, 0
        for step in range(steps + 1):
            if n_steps < 0:
                h1, h2 = _subset_hashes(sel, h)
                for e in range(first_seen):  # earlier candidates' subsets
                    j = seen_k[e]
                    if (seen1[e] == h1 and seen2[e] == h2 and converged[j]
                            and step + n_steps_done[j] - seen_t[e] <= steps):
                        follow, rest = j, n_steps_done[j] - seen_t[e]
                        break
                if follow >= 0:
                    break
                if n_seen < size:  # beyond the cap: not recorded, only less shared
                    seen1[n_seen], seen2[n_seen] = h1, h2
                    seen_k[n_seen], seen_t[n_seen] = k, step
                    n_seen += 1
            if step == steps:
                break
            _normal_equations(x, y, sel, h, gram, rhs)
            if not (cholesky_lower(gram, low) and inverse_from_cholesky(low, li, inv)
                    and norm1(gram) * norm1(inv) * rcond < 1.0):
                good[k] = False
                break
            for i in range(p):
                acc = 0.0
                for j in range(p):
                    acc += inv[i, j] * rhs[j]
                b[i] = acc
            obj, guess = _trim(x, y, b, h, r2, buf, new, guess)
            same = True
            for t in range(h):
                if new[t] != sel[t]:
                    same = False
                sel[t] = new[t]
            n_steps_done[k] = step + 1
            if n_steps < 0 and same:
                converged[k] = True
                break
        if follow >= 0:  # the rest of the path is candidate follow's
            for j in range(p):
                beta[k, j] = beta[follow, j]
            objective[k] = objective[follow]
            for t in range(h):
                subset[k, t] = subset[follow, t]
            converged[k] = True
            n_steps_done[k] = step + rest
            continue
        for j in range(p):
            beta[k, j] = b[j]
        objective[k] = obj
        for t in range(h):
            subset[k, t] = sel[t]
    return beta, objective, subset, good


@kernel()
def independent_subsets(x, order, tol):
    """Elemental subsets of linearly independent rows, one per row ordering.

    For each ordering ``order[k]`` (a permutation of the rows) the rows are scanned in
    that order and a row is kept when its component orthogonal to the rows kept so far
    (Gram-Schmidt, re-orthogonalised once) exceeds ``tol`` times its norm, until ``p``
    rows are kept: a random nonsingular subset even when almost every random ``p``-subset
    is singular (a staircase input, where only the rows around the steps vary).

    Parameters
    ----------
    x : ndarray, shape (n, p)
        Rows (scale the columns comparably first).
    order : ndarray of int, shape (K, n)
    tol : float
        Relative threshold in (0, 1).

    Returns
    -------
    idx : ndarray of int, shape (K, p)
    found : ndarray of bool, shape (K,)
        False where the scan ended with fewer than ``p`` independent rows.

    Examples
    --------
    >>> x = np.array([[1.0, 0.0], [2.0, 0.0], [1.0, 1.0]])
    >>> idx, found = independent_subsets(x, np.array([[0, 1, 2], [1, 0, 2]]), 1e-6)
    >>> idx.tolist(), found.tolist()
    ([[0, 2], [1, 2]], [True, True])
    """
    n, p = x.shape
    n_sub = order.shape[0]
    idx = np.zeros((n_sub, p), np.int64)
    found = np.zeros(n_sub, np.bool_)
    basis = np.empty((p, p))
    r = np.empty(p)
    for k in range(n_sub):
        m = 0
        for t in range(order.shape[1]):
            row = order[k, t]
            norm0 = 0.0
            for i in range(p):
                r[i] = x[row, i]
                norm0 += r[i] * r[i]
            if not norm0 > 0.0 or not math.isfinite(norm0):
                continue
            for _ in range(2):
                for q in range(m):
                    dot = 0.0
                    for i in range(p):
                        dot += basis[q, i] * r[i]
                    for i in range(p):
                        r[i] -= dot * basis[q, i]
            norm = 0.0
            for i in range(p):
                norm += r[i] * r[i]
            if norm > tol * tol * norm0:
                norm = math.sqrt(norm)
                for i in range(p):
                    basis[m, i] = r[i] / norm
                idx[k, m] = row
                m += 1
                if m == p:
                    break
        found[k] = m == p
    return idx, found


@kernel()
def raw_errors(y, ut, gross, alpha, beta, c0, lo, hi):
    """One-step ARX errors of ``y[lo..hi]`` predicted from the measured (not the cleaned)
    past; NaN where ``y`` or a lag is missing or a lag is ``gross``."""
    n = alpha.size
    m = ut.shape[1]
    out = np.full(max(hi + 1 - lo, 0), np.nan)
    for s in range(max(lo, n), hi + 1):
        if not math.isfinite(y[s]):
            continue
        pred = c0
        usable = True
        for i in range(n):
            v = y[s - 1 - i]
            if gross[s - 1 - i] or not math.isfinite(v):
                usable = False
                break
            pred += alpha[i] * v
            for j in range(m):
                pred += beta[j, i] * ut[s - 1 - i, j]
        if usable:
            out[s - lo] = y[s] - pred
    return out


@helper(inline="always", error_model="python")
def _follows_model(y, ut, gross, alpha, beta, c0, lo, hi, center, bound):
    """Whether at least half of the testable ``y[lo..hi]`` have a one-step error from the
    measured past (:func:`raw_errors`) within ``bound`` of ``center`` (True if none is)."""
    e = raw_errors(y, ut, gross, alpha, beta, c0, lo, hi)
    tested = 0
    near = 0
    for v in e:
        if math.isfinite(v):
            tested += 1
            if abs(v - center) <= bound:
                near += 1
    return tested == 0 or 2 * near >= tested


@helper(inline="always", error_model="python")
def _frozen_off_model(y, ut, gross, alpha, beta, c0, lo, hi, follow, cutoff):
    """Whether ``y[lo..hi]`` is a frozen reading (a sensor dropout to a constant): its
    finite values are all equal, and the model does not follow it from the measured past
    (:func:`_follows_model` with the centre and ``cutoff`` times the scale of
    ``follow``)."""
    lowest = math.inf
    highest = -math.inf
    for s in range(lo, hi + 1):
        if math.isfinite(y[s]):
            lowest = min(lowest, y[s])
            highest = max(highest, y[s])
    if highest != lowest:
        return False
    return not _follows_model(y, ut, gross, alpha, beta, c0, lo, hi, follow[0],
                              cutoff * follow[1])


@kernel()
def sequential_clean(y, ut, gross, alpha, beta, c0, first, sigma, cutoff, max_run,
                     follow):
    """Forward one-step-prediction cleaner of the ARX model (:eq:`model-screen`).

    For ``t = first + 1, …, N - 1`` predict from the cleaned past

        ŷ[t] = Σ_i α_i ỹ[t-1-i] + Σ_j Σ_i β_ji ũ_j[t-1-i] + c0

    and flag ``y[t]`` when ``|y[t] - ŷ[t]| > cutoff · σ · sqrt(1 + αᵀ C α)``; a flagged
    (or missing) value is replaced by ``ŷ[t]`` in ``ỹ``, so an outlier spoils one
    prediction, not ``n + 1``. ``C`` (in units of ``σ²``) is the covariance of the errors
    of the replaced values among the ``n`` lags, propagated exactly: a replaced value
    carries the prediction-error variance ``1 + αᵀ C α`` and the covariance ``C α``
    with the older lags, an accepted one none; so after ``j`` replacements in a row the
    threshold has grown like the ``j``-step prediction error. When ``max_run`` samples
    that are not ``gross`` are flagged in a row, the model has lost track of the state
    (an unmodelled transient, not outliers): the pass rewinds to the start of the run and
    accepts the samples that are not ``gross`` up to ``n`` past its end (re-anchoring on
    the data) — unless the run is a frozen reading (:func:`_frozen_off_model`: a
    sensor dropout to a constant; all its values are equal and fewer
    than half of its one-step errors from the *measured* past (:func:`raw_errors`) lie
    within ``cutoff`` scales of the typical one, ``follow`` being their median and scale
    on the whole record, so that a model that misfits everywhere still re-anchors). A
    frozen run stays flagged, however long.
    Samples up to ``first`` (no prediction yet) and samples without a prediction (a
    missing regressor) keep their ``gross`` flag.

    Parameters
    ----------
    y : ndarray, shape (N,)
    ut : ndarray, shape (N, m)
        Delayed inputs.
    gross : ndarray of bool, shape (N,)
        Pre-screen flags (their values are not trusted).
    alpha : ndarray, shape (n,)
        Coefficients of ``y[t-1] … y[t-n]`` (``-a``).
    beta : ndarray, shape (m, n)
        Coefficients of ``ũ_j[t-1] … ũ_j[t-n]``.
    c0 : float
        Intercept.
    first : int
        Last index without a prediction (``n - 1 + max delay - 1``).
    sigma : float
        Scale of the one-step errors.
    cutoff : float
    max_run : int
    follow : tuple of 2 floats
        Centre and scale of the one-step errors from the measured past (the scale at
        least ``sigma``).

    Returns
    -------
    flags : ndarray of bool, shape (N,)
    y_clean : ndarray, shape (N,)
        ``y`` with flagged and missing values replaced by their predictions (NaN where
        there is none).
    err : ndarray, shape (N,)
        Standardised one-step errors ``(y[t] - ŷ[t]) / sqrt(1 + αᵀ C α)`` (NaN where
        there is no prediction or no measurement).

    Examples
    --------
    >>> y = np.array([0.0, 1.0, 1.5, 9.0, 1.9, 1.95])  # y[t] = 0.5 y[t-1] + u[t-1]
    >>> u = np.ones((6, 1))
    >>> f, yc, e = sequential_clean(y, u, np.zeros(6, np.bool_), np.array([0.5]),
    ...                             np.ones((1, 1)), 0.0, 0, 0.01, 3.5, 10, (0.0, 0.01))
    >>> f.tolist(), float(yc[3])
    ([False, False, False, True, False, False], 1.75)
    """
    N = y.size
    n = alpha.size
    m = ut.shape[1]
    flags = np.zeros(N, np.bool_)
    y_clean = np.full(N, np.nan)
    err = np.full(N, np.nan)
    C = np.zeros((n, n))
    Cn = np.zeros((n, n))
    Ca = np.zeros(n)
    run = 0
    run_start = 0
    accept_until = -1
    for t in range(min(first + 1, N)):
        flags[t] = gross[t]
        if math.isfinite(y[t]) and not gross[t]:
            y_clean[t] = y[t]
    t = first + 1
    while t < N:
        pred = c0
        for i in range(n):
            pred += alpha[i] * y_clean[t - 1 - i]
            for j in range(m):
                pred += beta[j, i] * ut[t - 1 - i, j]
        for i in range(n):
            acc = 0.0
            for q in range(n):
                acc += C[i, q] * alpha[q]
            Ca[i] = acc
        var = 1.0
        for i in range(n):
            var += alpha[i] * Ca[i]
        replaced = False
        if not math.isfinite(pred):
            flags[t] = gross[t]
            y_clean[t] = y[t] if math.isfinite(y[t]) and not gross[t] else math.nan
            run = 0
        elif not math.isfinite(y[t]):
            y_clean[t] = pred
            flags[t] = False
            replaced = True
        else:
            r = y[t] - pred
            err[t] = r / math.sqrt(var)
            big = abs(r) > cutoff * sigma * math.sqrt(var)
            if big and (gross[t] or t > accept_until):
                flags[t] = True
                y_clean[t] = pred
                replaced = True
                if not gross[t]:
                    if run == 0:
                        run_start = t
                    run += 1
            else:
                flags[t] = False
                y_clean[t] = y[t]
                run = 0
        if run >= max_run:
            if _frozen_off_model(y, ut, gross, alpha, beta, c0, run_start, t, follow, cutoff):
                run = 0  # a frozen reading: its flags stay, the next run is judged afresh
            else:
                # the model has lost track (an unmodelled transient, not outliers):
                # withdraw the run's flags and accept the samples that are not gross
                # until n past it
                accept_until = t + n
                t = run_start
                run = 0
                C[:, :] = 0.0
                continue
        # shift the lag-error covariance: the new lag 0 is this sample
        for i in range(n - 1, 0, -1):
            for q in range(n - 1, 0, -1):
                Cn[i, q] = C[i - 1, q - 1]
        if replaced:
            Cn[0, 0] = var
            for q in range(1, n):
                Cn[0, q] = Cn[q, 0] = Ca[q - 1]
        else:
            for q in range(n):
                Cn[0, q] = Cn[q, 0] = 0.0
        for i in range(n):
            for q in range(n):
                C[i, q] = Cn[i, q]
        t += 1
    return flags, y_clean, err
