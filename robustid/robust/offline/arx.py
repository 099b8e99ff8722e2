"""ARX regression rows and a sample-wise gross-outlier screen (:ref:`theory-start`).

An outlier in one output sample spoils up to ``n + 1`` ARX rows, so with heavy
contamination (40 % of the samples) fewer than half of the rows are clean and a
row-wise 50 % estimator (LTS, LMS) breaks down. :func:`screen_outliers` flags gross
outliers sample by sample first; :func:`arx_regressors` then builds rows only from
unflagged samples.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..._checks import as_real_array, as_signal, check_order, check_positive
from ..._memo import by_content
from ...exceptions import RobustIDWarning
from ...model import esr
from .._scale import CLEAN_SIGMAS, GROSS_SIGMAS, MAD_TO_SIGMA, mad_scale
from ._kernels import rolling_median_mad

__all__ = [
    "arx_regressors",
    "screen_outliers",
    "check_excitation",
    "excitation_ranks",
    "unidentified_count",
    "ExcitationWarning",
    "as_inputs",
    "gross_screen",
]



def _as_mask(mask, size: int, name: str = "mask") -> np.ndarray:
    m = np.asarray(mask)
    if m.shape != (size,):
        raise ValueError(f"{name} must be a boolean array of shape ({size},), got {m.shape}")
    if m.dtype != bool:
        raise TypeError(f"{name} must be a boolean array, got dtype {m.dtype}")
    return m


def as_inputs(u, name: str = "u") -> np.ndarray:
    """Inputs as an ``(N, m)`` float array: ``(N,)`` and ``(N, 1)`` give ``m = 1``.

    Examples
    --------
    >>> as_inputs([1.0, 2.0]).shape, as_inputs(np.zeros((5, 2))).shape
    ((2, 1), (5, 2))
    """
    v = as_real_array(u, name, "a numeric array of shape (N,) or (N, m)")
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[1] < 1:
        raise ValueError(f"{name} must have shape (N,) or (N, m), got {v.shape}")
    return v


def arx_regressors(
    u, y, order: int | esr.Structure, *, delay=1, intercept: bool = False, mask=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""ARX regression rows ``phi_k`` and targets ``y[k+1]`` (:ref:`theory-start`,
    :ref:`theory-real-plant`).

    .. math::

        y[k+1] = \varphi_k^T \theta_{arx} + e[k+1], \qquad
        \varphi_k = [y[k] \dots y[k-n+1],\ \tilde u_1[k] \dots \tilde u_1[k-n+1],\
        \dots,\ \tilde u_m[k] \dots \tilde u_m[k-n+1],\ (u_j[k+1] \dots),\ (1)]

    with the delayed inputs :math:`\tilde u_j[k] = u_j[k - nk_j + 1]`
    (:func:`robustid.model.esr.delay_inputs`) and
    :math:`\theta_{arx} = [-a_1 \dots -a_n,\ b_{1,1} \dots b_{1,n},\ \dots,\
    b_{m,1} \dots b_{m,n},\ (b_{0,j} \dots),\ (c)]` (the difference equation of sections
    1 and 8). An input with direct feedthrough (``nk_j = 0``, :ref:`theory-every-plant`) has the
    regressors of ``nk_j = 1`` and adds the column ``u_j[k+1]`` (its ``b0_j``) before the
    intercept. With one input, delay 1 and no intercept this is
    ``[y[k] … y[k-n+1], u[k] … u[k-n+1]]``.

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
        Inputs; NaN marks a missing sample.
    y : array_like, shape (N,)
        Output; NaN marks a missing sample.
    order : int or robustid.model.esr.Structure
        Model order ``n >= 1``, or the whole structure (its ``delay`` and ``offset`` are
        then ``delay`` and ``intercept``; given as well, they must agree with it).
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0``. Rows that would need an input from before the record
        (``k - n + 1 < nk_j - 1``) are left out.
    intercept : bool
        Append a constant column (the offset ``c`` of section 8).
    mask : array_like of bool, shape (N,), optional
        Bad samples (True = bad, e.g. from :func:`screen_outliers`): every row that uses
        one of them (``y[k-n+1 … k+1]``, ``u[k-nk_j-n+2 … k-nk_j+1]``) is dropped.

    Returns
    -------
    phi : ndarray, shape (rows, n (1 + m) + m0 + intercept)
        The regressors (``m0``: the inputs with ``nk_j = 0``).
    target : ndarray, shape (rows,)
    index : ndarray of int, shape (rows,)
        The ``k`` of each row.

    Raises
    ------
    ValueError
        Mismatched lengths, fewer than ``order + 1`` samples, all-NaN data, or no complete
        row left.

    Examples
    --------
    >>> phi, target, k = arx_regressors([1.0, 2.0, 3.0], [10.0, 20.0, 30.0], 1)
    >>> phi
    array([[10.,  1.],
           [20.,  2.]])
    >>> target, k
    (array([20., 30.]), array([0, 1]))
    >>> phi, target, k = arx_regressors([1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], 1,
    ...                                 delay=2, intercept=True)
    >>> phi, k
    (array([[6., 1., 1.],
           [7., 2., 1.]]), array([1, 2]))
    >>> arx_regressors([1.0, 2.0, 3.0], [10.0, 20.0, 30.0], 1, delay=0)[0]
    array([[10.,  1.,  2.],
           [20.,  2.,  3.]])

    The structure whole, in place of the order:

    >>> st = esr.Structure(1, delay=2, offset=True)
    >>> bool(np.array_equal(arx_regressors([1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0], st)[0],
    ...                     phi))
    True
    """
    u = as_inputs(u)
    st = esr.as_structure(order, u.shape[1], delay, intercept,
                          defaults={"delay": 1, "offset": False})
    n, intercept = st.order, st.offset
    y = as_signal(y, "y")
    if u.shape[0] != y.size:
        raise ValueError(f"u and y must have the same length, got {u.shape[0]} and {y.size}")
    size = y.size
    if size < n + 1:
        raise ValueError(f"need at least order + 1 = {n + 1} samples for order {n}, got {size}")
    if np.all(np.isnan(u)):
        raise ValueError("u is all NaN")
    if np.all(np.isnan(y)):
        raise ValueError("y is all NaN")
    ut = esr.delay_inputs(u, st.delay)
    k = np.arange(n - 1 + max(st.lags), size - 1)
    lags = k[:, None] - np.arange(n)
    cols = [y[lags], *(ut[lags, j] for j in range(u.shape[1]))]
    cols += [u[k + 1, j][:, None] for j in st.feedthrough]
    if intercept:
        cols.append(np.ones((k.size, 1)))
    phi = np.hstack(cols)
    target = y[k + 1]
    keep = np.all(np.isfinite(phi), axis=1) & np.isfinite(target)
    if mask is not None:
        bad = _as_mask(mask, size)
        touched = bad[lags].any(axis=1) | bad[k + 1]
        keep &= ~touched
    if not np.any(keep):
        raise ValueError(
            f"no complete regression row: every row of order {n} touches a NaN or masked sample"
        )
    return phi[keep], target[keep], k[keep]


#: Eigenvalues of the scaled lagged Gram matrix below this share of the largest count as 0.
EXCITATION_RCOND = 1e-10


class ExcitationWarning(RobustIDWarning, UserWarning):
    """The input is not persistently exciting of order ``2n`` (:ref:`theory-ml-covariance`):
    the model is fitted, but some directions of its parameters are not identified.

    A periodic input with few spectral lines, a staircase or a short-period PRBS gives
    a lagged input matrix of rank ``r`` below ``2n``: the model is still a valid predictor
    on inputs of that spectrum, but the data do not tell every coefficient. The message
    names ``r`` and the order the input supports; the unidentified directions get NaN
    standard errors (:attr:`robustid.MLResult.unidentified`).

    Examples
    --------
    >>> import warnings
    >>> u = np.sin(0.3 * np.arange(200))          # one line: supports order 1
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = check_excitation(u, 3)
    >>> caught[0].category.__name__, "supports order 1" in str(caught[0].message)
    ('ExcitationWarning', True)
    """


# one identify asks for the same input's rank five times (its own check, the start's and
# each likelihood fit's)
@by_content(kept=8)
def _lagged_rank(v: np.ndarray, L: int, offset: bool) -> int:
    """Rank of the ``L``-lag (Hankel) matrix of the finite samples ``v`` (plus a constant
    column with ``offset``), columns scaled to a unit maximum (no dependence on units);
    from the Gram matrix: eigenvalues above ``EXCITATION_RCOND`` of the largest.
    Remembered for the last 8 inputs (:func:`robustid._memo.by_content`)."""
    L = min(L, v.size)
    if L == 0:
        return 0
    H = np.lib.stride_tricks.sliding_window_view(v, L)
    if offset:
        H = np.column_stack([H, np.ones(H.shape[0])])
    scale = np.max(np.abs(H), axis=0)
    scale[scale == 0] = 1.0
    Hs = H / scale
    ev = np.linalg.eigvalsh(Hs.T @ Hs)
    return int(np.sum(ev > EXCITATION_RCOND * ev[-1])) if ev[-1] > 0 else 0


def _order_offset(order, offset) -> tuple[int, bool]:
    """``(n, offset)`` of an order and an offset, or of a structure (``offset`` agreeing)."""
    if not isinstance(order, esr.Structure):
        return check_order(order), offset
    return order.order, esr.as_structure(order, None, offset=offset,
                                         defaults={"delay": 1, "offset": False}).offset


def excitation_ranks(u, order: int | esr.Structure, *, offset: bool = False) -> np.ndarray:
    r"""Rank of each input's lagged matrix :math:`[\tilde u_j[k], \dots, \tilde u_j[k-2n+1]]`
    (plus a constant column with ``offset``), full at ``2n + offset``.

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
        Inputs; NaN samples are left out.
    order : int or robustid.model.esr.Structure
        Model order ``n``, or the whole structure (its ``offset``; given as well,
        ``offset`` must agree with it).
    offset : bool

    Returns
    -------
    ndarray of int, shape (m,)

    Examples
    --------
    >>> t = np.arange(300)
    >>> excitation_ranks(np.sin(0.2 * t) + np.sin(0.7 * t), 3, offset=True)
    array([5])
    >>> excitation_ranks(np.sin(0.2 * t) + np.sin(0.7 * t), esr.Structure(3, offset=True))
    array([5])
    """
    n, offset = _order_offset(order, offset)
    u = as_inputs(u)
    return np.array(
        [_lagged_rank(u[np.isfinite(u[:, j]), j], 2 * n, offset) for j in range(u.shape[1])]
    )


def unidentified_count(u, order: int | esr.Structure, *, offset: bool = False) -> int:
    r"""How many directions of ``θ = [a, b_1, …, b_m, (c)]`` the inputs leave unidentified.

    Input ``j`` tells the transfer function ``B_j / A`` through at most
    :math:`e_j = \min(r_j - c, 2n)` numbers (``r_j`` its :func:`excitation_ranks`, ``c``
    the offset's column; ``2 s`` for a sum of ``s`` sines), so of the ``n (1 + m)``
    coefficients of ``A`` and the ``B_j`` at most :math:`\sum_j e_j` are identified:
    :math:`d = \max(0,\ n (1 + m) - \sum_j e_j)`. One input: ``2n + c - r``; a rich input
    beside a thin one: ``n - e_thin`` (the rich one tells ``A``).

    Examples
    --------
    >>> t = np.arange(300)
    >>> u = np.sin(0.2 * t) + np.sin(0.7 * t)          # 2 lines: 4 numbers of B / A
    >>> unidentified_count(u, 2), unidentified_count(u, 4, offset=True)
    (0, 4)
    """
    n, offset = _order_offset(order, offset)
    ranks = excitation_ranks(u, n, offset=offset)
    told = np.minimum(ranks - int(bool(offset)), 2 * n).clip(0)
    return int(max(0, n * (1 + ranks.size) - int(told.sum())))


def check_excitation(
    u, order: int | esr.Structure, *, offset: bool = False, stacklevel: int = 2
) -> int:
    r"""Refuse an input that carries nothing; warn when it is not persistently exciting
    of order ``2n`` (:ref:`theory-ml-covariance`).

    The lagged (Hankel) matrix of input ``j``, rows
    :math:`[\tilde u_j[k], \dots, \tilde u_j[k-2n+1]]` (plus a constant column with an
    offset, where a constant input carries no information), has full column rank
    ``2n`` (``2n + 1``) for an input that identifies every coefficient of a model of
    order ``n``. A thinner input (a few sines, a staircase) still fits a model that
    predicts well on inputs of its spectrum: an :class:`ExcitationWarning` names the
    rank ``r`` and the order it supports, ``⌊(r - offset) / 2⌋``. Only an input without a
    finite sample or a constant one is refused.

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
    order : int or robustid.model.esr.Structure
        As in :func:`excitation_ranks`.
    offset : bool
    stacklevel : int
        Of the warning (2: the caller of this function).

    Returns
    -------
    int
        :func:`unidentified_count`: 0 for a persistently exciting input.

    Raises
    ------
    ValueError
        ``"u has no finite sample"``, or ``"u is constant …: not persistently exciting of
        order 2n (order n = …)"``.

    Warns
    -----
    ExcitationWarning
        ``"u is not persistently exciting of order 2n (order n = …): … rank r < 2n; it
        supports order k …"``.

    Examples
    --------
    >>> check_excitation(np.r_[np.zeros(20), np.ones(20)], 2)
    0
    >>> check_excitation(np.ones(40), 2)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: u is constant: not persistently exciting of order 4 (order n = 2) ...
    """
    count, message = excitation(u, order, offset=offset)
    if message is not None:
        warnings.warn(message, ExcitationWarning, stacklevel=stacklevel)
    return count


def excitation(u, order: int | esr.Structure, *, offset: bool = False
               ) -> tuple[int, str | None]:
    """:func:`check_excitation` without its warning: the :func:`unidentified_count` (0 for
    a persistently exciting input) and the :class:`ExcitationWarning`'s message (None for
    a persistently exciting input); the same ``ValueError`` for an input without a finite
    sample or a constant one.

    Examples
    --------
    >>> t = np.arange(300)
    >>> count, message = excitation(np.sin(0.2 * t), 2)
    >>> count, message.split(":")[0]
    (2, 'u is not persistently exciting of order 4 (order n = 2)')
    """
    n, offset = _order_offset(order, offset)
    u = as_inputs(u)
    L = 2 * n
    ranks = excitation_ranks(u, n, offset=offset)
    thin = []
    for j in range(u.shape[1]):
        v = u[:, j]
        v = v[np.isfinite(v)]
        name = "u" if u.shape[1] == 1 else f"u[:, {j}]"
        if v.size == 0:
            raise ValueError(f"{name} has no finite sample: it cannot identify a model")
        if np.ptp(v) == 0.0:
            raise ValueError(
                f"{name} is constant: not persistently exciting of order {L} (order n = {n}) "
                "or of any order; it cannot identify the model"
            )
        need = L + int(bool(offset))
        if ranks[j] < need:
            supported = max((int(ranks[j]) - int(bool(offset))) // 2, 0)
            thin.append(
                f"{name} is not persistently exciting of order {L} (order n = {n}): the "
                f"lagged matrix of its {v.size} samples has rank {ranks[j]} < {need}; it "
                f"supports order {supported}"
            )
    if not thin:
        return 0, None
    return unidentified_count(u, n, offset=offset), (
        "; ".join(thin) + ". The model is fitted, but some directions of its "
        "parameters are not identified by these data (NaN standard errors); it "
        "predicts well only for inputs of the same spectrum"
    )


def _rolling_median_mad(x: np.ndarray, window: int):
    """Centred rolling median, MAD-scale and count of the finite values (NaN-padded edges).

    Compiled (:func:`._kernels.rolling_median_mad`); equal to ``numpy.nanmedian`` over a
    ``sliding_window_view`` of the NaN-padded samples.
    """
    return rolling_median_mad(x, 2 * (window // 2) + 1, MAD_TO_SIGMA)


def screen_outliers(
    y, *, window: int = 51, threshold: float = CLEAN_SIGMAS, min_scale: float | None = None
) -> np.ndarray:
    """Sample-wise gross-outlier screen: centred rolling median / MAD in two passes.

    The screen judges a sample by the *level* of its neighbours, not by what the model
    predicts, so with a small ``min_scale`` it also flags fast dynamics (step responses,
    transients). :func:`initial_guess` therefore uses it only as a *gross* pre-screen
    (:func:`gross_screen`: the floor at the record's robust spread, so that a transient
    within the range of ``y`` is never flagged) and judges every sample afterwards by
    its one-step prediction from the fitted model.

    A sample is flagged when ``|y[k] - m_k| > threshold * max(s_k, floor)``, ``m_k`` the
    median and ``s_k = 1.4826 MAD`` over a centred window.

    Why two passes: with 40 % one-sided outliers a window's median stays among the clean
    values only while the window holds fewer than half outliers, and it is shifted towards
    the outliers' side; the MAD grows likewise and blows up once outliers are a local
    majority, which happens often in short windows (21 samples at 40 %: about one window
    in six) and always inside a burst. So

    1. a wide window (``5 * window``, where local majorities are rare) flags the gross
       outliers;
    2. the statistics are recomputed over the unflagged samples only, in the local
       ``window`` (tracking drift), falling back to the wide window where fewer than
       ``window // 4`` clean samples remain (bursts), and every sample is judged again.

    The floor (``min_scale``, default 25 % of the global MAD-scale of the samples left after
    the first pass) keeps constant or quantised stretches, whose MAD is 0, from flagging
    every sample that differs from the median.

    Parameters
    ----------
    y : array_like, shape (N,)
        Samples; NaN are missing (never flagged).
    window : int
        Local window length (odd; an even value is rounded up), >= 3.
    threshold : float
        Cut-off in robust standard deviations.
    min_scale : float, optional
        Absolute floor on the scale.

    Returns
    -------
    ndarray of bool, shape (N,)
        True = gross outlier.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.sin(np.arange(200) / 10.0)
    >>> y[::3] += 1000.0
    >>> flags = screen_outliers(y)
    >>> bool(flags[::3].all()), int(flags.sum())
    (True, 67)
    """
    y = as_signal(y, "y")
    window = check_order(window, "window")
    if window < 3:
        raise ValueError(f"window must be an integer >= 3, got {window}")
    threshold = check_positive(threshold, "threshold")
    if np.all(np.isnan(y)):
        raise ValueError("y is all NaN")
    wide = 5 * window
    m1, s1, _ = _rolling_median_mad(y, wide)
    flag = np.abs(y - m1) > threshold * np.maximum(s1, _floor(y, min_scale))
    clean = np.where(flag, np.nan, y)
    floor = _floor(clean, min_scale)
    mw, sw, _ = _rolling_median_mad(clean, wide)
    ml, sl, count = _rolling_median_mad(clean, window)
    local = count >= max(3, window // 4)
    med = np.where(local, ml, np.where(np.isnan(mw), m1, mw))
    scale = np.where(local, sl, np.where(np.isnan(sw), s1, sw))
    with np.errstate(invalid="ignore"):
        return np.abs(y - med) > threshold * np.maximum(scale, floor)


def _floor(y: np.ndarray, min_scale: float | None, spread: float | None = None) -> float:
    """``min_scale``, else a quarter of the robust spread of ``y`` (``spread`` when the
    caller has it: ``mad_scale`` of the finite ``y``), at least ``y``'s rounding."""
    if min_scale is not None:
        return check_positive(min_scale, "min_scale")
    finite = y[np.isfinite(y)]
    if finite.size == 0:
        return np.finfo(float).tiny
    spread = mad_scale(finite) if spread is None else spread
    return max(0.25 * spread, 1e-12 * max(1.0, float(np.max(np.abs(finite)))))


#: Cut-off of :func:`gross_screen` in units of ``max(local scale, record spread)``.
GROSS_THRESHOLD = GROSS_SIGMAS


def gross_screen(y, window: int = 51, threshold: float = GROSS_THRESHOLD) -> np.ndarray:
    r"""The gross pre-screen of :func:`initial_guess`: samples absurd for the whole record.

    :func:`screen_outliers` with the scale floored at the robust spread of the record,
    :math:`S = 1.4826\,\mathrm{MAD}(y)`: a sample is flagged when

    .. math:: |y[k] - m_k| > \kappa \max(s_k, S),

    ``m_k``, ``s_k`` the (two-pass) rolling median and MAD-scale. A step transient moves
    ``y`` by at most its range, about ``3 S`` for a square-wave response and less for a
    staircase, so with ``κ = 4`` dynamics are never flagged, while spikes of ``10`` standard
    deviations of ``y`` (or the thesis' outliers of 1000) are. Shift- and scale-equivariant.

    Parameters
    ----------
    y : array_like, shape (N,)
    window : int
        Local window of :func:`screen_outliers`.
    threshold : float
        ``κ``.

    Returns
    -------
    ndarray of bool, shape (N,)

    Examples
    --------
    >>> y = np.repeat([0.0, 1.0, 0.0, 1.0], 50)   # steps are dynamics, not outliers
    >>> y[120] = 30.0
    >>> np.flatnonzero(gross_screen(y)), np.flatnonzero(screen_outliers(y))[:3]
    (array([120]), array([50, 51, 52]))
    """
    y = as_signal(y, "y")
    finite = y[np.isfinite(y)]
    if finite.size == 0:
        raise ValueError("y is all NaN")
    spread = mad_scale(finite)
    floor = max(spread, _floor(y, None, spread))
    return screen_outliers(y, window=window, threshold=threshold, min_scale=floor)
