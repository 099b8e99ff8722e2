"""The robust input-delay estimate (MATLAB's ``delayest``, made robust) of
:mod:`robustid.validation`.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

from .._checks import as_real_array, as_signal, check_order
from ..model import esr

#: A leading numerator coefficient below this many standard errors counts as zero.
LEAD_T = 2.0


# --------------------------------------------------------------------------------------
# delay estimate


def _delay_loss(u, y, structure: esr.Structure, rows, method, random_state):
    """Robust residual scale of the ARX fit of ``structure`` on ``rows``, and the
    ``|b_j1| / se`` of each input's leading numerator coefficient. Input ``j`` has ``n``
    coefficients from ``u_j[k + 1 − nk_j]`` on (``nk_j = 0`` too: no separate ``b0``)."""
    from ..robust.offline import fit_robust

    n, delays = structure.order, structure.delay
    k = rows
    cols = [y[k[:, None] - np.arange(n)]]
    for j, d in enumerate(delays):
        # y[k+1] uses u_j[k+1-d-(i-1)], i = 1 … n
        cols.append(u[(k[:, None] + 1 - d) - np.arange(n), j])
    if structure.offset:
        cols.append(np.ones((k.size, 1)))
    phi = np.hstack(cols)
    target = y[k + 1]
    try:
        res = fit_robust(target, phi, method, random_state=random_state)
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError):
        return math.nan, None  # e.g. no non-singular elemental subset for a staircase input
    lead = n + n * np.arange(len(delays))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.abs(res.params[lead]) / np.asarray(res.bse)[lead]
    return float(res.scale), t


def _screened_rows(y: np.ndarray, rows: np.ndarray, n: int, need: int):
    """The ARX rows of :func:`estimate_delay` and the output they use.

    Rows touching a gross outlier or a missing sample (the screen of the robust start) are
    left out while at least ``need`` remain. Heavy contamination leaves few runs of
    ``n + 1`` clean samples (30 % spikes: 8 % of the rows of order 6), so then the rows of
    clean targets are kept with the flagged samples interpolated in their regressors (the
    robust fit copes with what interpolation misses), and failing that every row.
    """
    from ..robust.offline.arx import gross_screen
    from ..robust.offline.start import _interpolated

    gross = gross_screen(y) | ~np.isfinite(y)
    lags = rows[:, None] - np.arange(n)
    strict = rows[~gross[rows + 1] & ~np.any(gross[lags], axis=1)]
    if strict.size >= need:
        return strict, y
    filled = _interpolated(y, gross)
    clean_target = rows[~gross[rows + 1]]
    return (clean_target if clean_target.size >= need else rows), filled


class DelayScan(NamedTuple):
    """Result of :func:`scan_delays`: the chosen delay and the loss of every delay tried.

    Examples
    --------
    >>> import numpy as np
    >>> scan = DelayScan(2, np.array([3.0, 1.5, 0.2, 0.9]))
    >>> scan.delay, int(np.argmin(scan.loss))
    (2, 2)
    """

    #: The chosen delay: an int, or a tuple of m ints with several inputs.
    delay: int | tuple[int, ...]
    #: The robust residual scale of the ARX fit per delay, entry ``d`` for delay ``d``:
    #: ``(max_delay + 1,)``, or ``(m, max_delay + 1)`` with several inputs (each row with
    #: the other inputs at their chosen delays); NaN where the fit failed.
    loss: np.ndarray


def estimate_delay(
    u,
    y,
    *,
    max_delay: int = 10,
    order: int = 2,
    method: str = "lts",
    offset: bool = True,
    random_state=0,
    return_loss: bool = False,
):
    r"""Input delay ``nk`` by robust ARX fits (MATLAB's ``delayest``, made robust).

    ``scan_delays(...).delay``: see :func:`scan_delays` for the method and the
    parameters. The deprecated ``return_loss=True`` (a :class:`FutureWarning`; removed in
    0.3) returns ``(delay, loss)`` as before; :func:`scan_delays` returns both always.

    Returns
    -------
    int, or tuple of m ints with several inputs

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr, validation
    >>> rng = np.random.default_rng(0)
    >>> u = np.sign(rng.normal(size=400))
    >>> y = validation.simulate(esr.Structure(2, delay=3), [-1.2, 0.5, 1.0, 0.4], u)
    >>> y += 0.05 * rng.normal(size=400)
    >>> y[rng.choice(400, 40, replace=False)] += 20.0           # 10 % outliers
    >>> estimate_delay(u, y, max_delay=6)
    3
    """
    scan, notes = _scan_delays(u, y, max_delay=max_delay, order=order, method=method,
                               offset=offset, random_state=random_state)
    _warn(notes)
    if return_loss:
        warnings.warn(
            "estimate_delay(return_loss=True) is deprecated and will be removed in 0.3: "
            "scan_delays(...) returns the delay and the losses (.delay, .loss)",
            FutureWarning, stacklevel=2,
        )
        return scan.delay, scan.loss
    return scan.delay


def scan_delays(
    u,
    y,
    *,
    max_delay: int = 10,
    order: int = 2,
    method: str = "lts",
    offset: bool = True,
    random_state=0,
) -> DelayScan:
    r"""Robust ARX fits at every input delay ``0 … max_delay``: the chosen delay (as
    :func:`estimate_delay`) and the loss of each.

    For each delay ``d = 0 … max_delay`` (0: direct feedthrough, :ref:`theory-every-plant`)
    an ARX model of ``order`` (``na = nb = order``,
    an intercept column for the operating point with ``offset``) is fitted on the same
    rows — those free of gross outliers (the gross screen of the robust start; under heavy
    contamination those of clean targets, :func:`_screened_rows`) — with a
    robust regression (:func:`robustid.robust.offline.fit_robust`, LTS by default; on a
    staircase input, whose few informative rows LTS may trim, ``method="huber"`` tells
    the delays apart better when no moderate outliers remain), and the delay with the
    smallest robust residual scale wins, so outliers cannot pick it. A model of delay
    ``d`` covers the lags ``d … d + n − 1``, so it fits the delays up to ``n − 1`` longer
    exactly (with leading coefficients 0): while the leading numerator coefficient of the
    best delay is not significant (``|b_1| < 2`` standard errors), the next delay is
    taken, at most ``n − 1`` times. A delay whose fit fails (a singular regression) gets
    a NaN loss. With several inputs the delays are chosen input by input, cyclically,
    until they no longer change.

    Parameters
    ----------
    u : array_like (N,) or (N, m)
    y : array_like (N,)
        NaN marks a missing sample (its rows are dropped).
    max_delay : int
        Largest delay tried.
    order : int
        ARX order of the fits.
    method : {"lts", "lms", "mm", "huber"}
        Regression of :func:`~robustid.robust.offline.fit_robust`.
    offset : bool
        Intercept column (raw data with an operating point).
    random_state : None, int or Generator
        Seed of the LTS / LMS search.

    Returns
    -------
    DelayScan
        ``delay`` (int, or a tuple of m ints with several inputs) and ``loss``, the robust
        residual scale per delay (entry ``d`` for delay ``d``): ``(max_delay + 1,)``, or
        ``(m, max_delay + 1)`` with several inputs (each row with the other inputs at
        their chosen delays).

    Warns
    -----
    UserWarning
        Once per message: a trial fit's LTS or LMS reweighting on rank-deficient rows
        (its parameters are not unique).

    See Also
    --------
    robustid.select_structure : The likelihood-based choice of order and delay, slower
        but sharper where ARX fits are blunt (a staircase input, output-error noise);
        ``identify(delay="auto")`` uses it for one input.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr, validation
    >>> rng = np.random.default_rng(0)
    >>> u = np.sign(rng.normal(size=400))
    >>> y = validation.simulate(esr.Structure(2, delay=3), [-1.2, 0.5, 1.0, 0.4], u)
    >>> y += 0.05 * rng.normal(size=400)
    >>> y[rng.choice(400, 40, replace=False)] += 20.0           # 10 % outliers
    >>> scan = scan_delays(u, y, max_delay=6)
    >>> scan.delay, int(np.nanargmin(scan.loss))
    (3, 3)
    """
    scan, notes = _scan_delays(u, y, max_delay=max_delay, order=order, method=method,
                               offset=offset, random_state=random_state)
    _warn(notes)
    return scan


def _warn(notes: tuple[str, ...]) -> None:
    """The ``UserWarning`` of each of ``notes`` (:func:`_scan_delays`), pointing at the
    caller of the public function that calls this."""
    for message in notes:
        warnings.warn(message, UserWarning, stacklevel=3)  # _warn, the public function


def _scan_delays(u, y, *, max_delay: int = 10, order: int = 2, method: str = "lts",
                 offset: bool = True, random_state=0) -> tuple[DelayScan, tuple[str, ...]]:
    """:func:`scan_delays` without warnings: the scan and the ``UserWarning`` messages of
    its trial fits, each once in the order they arose (the rank-deficient reweightings of
    LTS and LMS, :func:`~robustid.robust.offline._results.reweighting_notes`), for the
    caller to report. A third-party regression's own warnings (statsmodels', for
    ``"mm"`` and ``"huber"``) are not robustid's and pass through."""
    from ..robust.offline._results import reweighting_notes

    with reweighting_notes() as notes:
        scan = _scan(u, y, max_delay, order, method, offset, random_state)
    return scan, tuple(dict.fromkeys(notes))


def _scan(u, y, max_delay, order, method, offset, random_state) -> DelayScan:
    """The scan of :func:`scan_delays` (its docstring)."""
    from ..robust.offline import METHODS

    D = check_order(max_delay, "max_delay")
    n = check_order(order)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    uu = as_real_array(u, "u", "a numeric array of shape (N,) or (N, m)")
    siso = uu.ndim == 1
    if siso:
        uu = uu[:, None]
    if uu.ndim != 2:
        raise ValueError(f"u must have shape (N,) or (N, m), got {uu.shape}")
    yy = as_signal(y, "y")
    if yy.size != uu.shape[0]:
        raise ValueError(f"y must have shape ({uu.shape[0]},) like u, got {yy.size} samples")
    N, m = uu.shape
    k0 = max(n - 1, D + n - 2)
    rows = np.arange(k0, N - 1)
    need = 3 * (n * (1 + m) + int(offset))
    if rows.size < need:
        raise ValueError(
            f"need at least {k0 + 1 + need} samples for max_delay {D} and order {n}, got {N}"
        )
    rows, yy = _screened_rows(yy, rows, n, need)
    cache: dict[tuple[int, ...], tuple] = {}

    def fit(delays):
        if delays not in cache:
            structure = esr.Structure(n, m, delays, bool(offset))
            cache[delays] = _delay_loss(uu, yy, structure, rows, method, random_state)
        return cache[delays]

    def loss(delays) -> float:
        return fit(delays)[0]

    def leads(delays):
        return fit(delays)[1]

    delays = [1] * m
    losses = np.empty((m, D + 1))
    for _sweep in range(5):
        changed = False
        for j in range(m):
            for d in range(D + 1):
                trial = tuple(delays[:j] + [d] + delays[j + 1 :])
                losses[j, d] = loss(trial)
            if np.all(np.isnan(losses[j])):
                raise ValueError(
                    f"estimate_delay: the {method!r} fit failed for every delay of input "
                    f"{j + 1} (singular regression: is the input exciting enough for "
                    f"order {n}?)"
                )
            # a model of delay d covers the lags d … d + n - 1, so it fits the delays up
            # to n - 1 longer with leading coefficients 0: while the best delay's leading
            # coefficient is not significant (|b_1| < LEAD_T se), the next delay is taken
            best = int(np.nanargmin(losses[j]))
            for _ in range(n - 1):
                trial = tuple(delays[:j] + [best] + delays[j + 1 :])
                t = leads(trial)
                if best >= D or t is None or not t[j] < LEAD_T:
                    break
                best += 1
            changed |= best != delays[j]
            delays[j] = best
        if not changed or m == 1:
            break
    for j in range(m):  # the reported losses: the other inputs at their final delays
        for d in range(D + 1):
            losses[j, d] = loss(tuple(delays[:j] + [d] + delays[j + 1 :]))
    if siso:
        return DelayScan(delays[0], losses[0])
    return DelayScan(tuple(delays), losses)

