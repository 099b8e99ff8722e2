r"""The divergence guard of :class:`robustid.RobustPLID` (both the Python and compiled paths).

After every predict the prior is checked; it is re-initialised when ``ŝ`` or ``P`` is
non-finite (``"non-finite"``) or has an entry >= 1e100 (``"exploding"``), or when the
last ``max_rejections`` non-missing samples were all rejected (``w = 0``,
``"rejecting"``: the filter may have lost the signal; this check is off by default, see
below). Re-initialisation keeps the parameters ``θ̂`` when they are finite and below
1e100 (else takes those of ``x0``), sets the plant state to that of ``x0`` and ``P`` to
``P0``, so that learning restarts from the last sane parameters; after persistent
rejection the predicted output ``x_n`` is also set to the last (rejected) measurement, so
that a filter that lost track (a level shift, or wrong parameters) accepts the next
samples again.

The price of the rejection check: a burst of outliers longer than ``max_rejections``
looks the same, and after the reset the burst is learnt, so on long records with bursts
the check costs accuracy (the figures, and how sensitive they are, are in
``benchmarks/README.md``). Bursts are an ordinary failure of the sensors this package is
for, so the rejection check is off by default (``max_rejections=None``); switch it on
where a lost track is likelier than a long burst: on the thesis' study it lifts the
Hampel PLID at 10 % and 40 % symmetric outliers clearly (``benchmarks/README.md``,
:ref:`theory-study`). (Keeping ``θ̂``'s
covariance block at a reset, instead of ``P0``, protects against bursts, but then the
reset no longer helps a filter that has lost track.)

Each event is counted in ``n_resets``, recorded as ``(sample index, reason)`` in
``divergence_events`` and warned about (:class:`DivergenceWarning`, a RuntimeWarning).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._checks import check_order
from ..exceptions import RobustIDWarning

__all__ = [
    "DIVERGED",
    "NONE",
    "NON_FINITE",
    "EXPLODING",
    "REJECTING",
    "REASONS",
    "DivergenceWarning",
]

DIVERGED = 1e100  #: entries at or beyond this magnitude are treated as divergence

#: Reason codes of a re-initialisation (the compiled kernels use the same ints);
#: :data:`REASONS` maps each code to the text recorded in ``divergence_events``.
NONE, NON_FINITE, EXPLODING, REJECTING = 0, 1, 2, 3
REASONS = ("", "non-finite", "exploding", "rejecting")


def bounded(a: np.ndarray) -> bool:
    """True when every entry of ``a`` is finite and below :data:`DIVERGED` in magnitude."""
    return bool(np.abs(a).max(initial=0.0) < DIVERGED)  # False for NaN as well


class DivergenceWarning(RobustIDWarning, RuntimeWarning):
    """Warned when an estimator re-initialises itself (a RuntimeWarning and a
    :class:`~robustid.RobustIDWarning`).

    Filter it without silencing numpy's other RuntimeWarnings.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", DivergenceWarning)
    ...     _warn("RobustPLID", [(7, "exploding")], 1)  # silent
    """


def _diagnose(x: np.ndarray, P: np.ndarray) -> int:
    """:data:`NON_FINITE`, :data:`EXPLODING` (an entry >= 1e100) or :data:`NONE` (0).

    Examples
    --------
    >>> import numpy as np
    >>> _diagnose(np.zeros(3), np.eye(3)), REASONS[_diagnose(np.full(3, 1e200), np.eye(3))]
    (0, 'exploding')
    """
    if not (np.isfinite(x).all() and np.isfinite(P).all()):
        return NON_FINITE
    if not (bounded(x) and bounded(P)):
        return EXPLODING
    return NONE


def _check_max_rejections(value) -> int | None:
    """``max_rejections`` as an int in ``[1, 2**63 - 1]`` (the compiled path's int64), or
    None (the rejection check is off).

    Examples
    --------
    >>> _check_max_rejections(50), _check_max_rejections(None)
    (50, None)
    """
    return None if value is None else check_order(value, "max_rejections", maximum=2**63 - 1)


def _restart(x0: np.ndarray, x: np.ndarray, order: int, level: float | None) -> np.ndarray:
    """The re-initialised state: plant state of ``x0``, ``θ̂`` of ``x`` when sane.

    Parameters
    ----------
    x0, x : ndarray (dim_x,)
        Initial state and the diverged prior (plant state first, then ``θ``).
    order : int
        ``n``.
    level : float or None
        After persistent rejection, the last measurement: the new ``x_n`` (None or NaN:
        keep that of ``x0``, as the compiled path does).

    Examples
    --------
    >>> import numpy as np
    >>> _restart(np.zeros(3), np.array([5.0, -0.8, 0.6]), 1, None).tolist()
    [0.0, -0.8, 0.6]
    """
    n = order
    s = x0.copy()
    if np.isfinite(x[n:]).all() and bounded(x[n:]):
        s[n:] = x[n:]
    if level is not None and not math.isnan(level):
        s[n - 1] = level
    return s


def _warn(name: str, events: list[tuple[int, str]], stacklevel: int) -> None:
    """One :class:`DivergenceWarning` for the ``(sample, reason)`` events of one call.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _warn("RobustPLID", [(7, "exploding")], 1)
    >>> str(caught[0].message).split(";")[0]
    'RobustPLID diverged 1 time(s), at sample 7 (exploding)'
    """
    where = ", ".join(f"{k} ({reason})" for k, reason in events[:5])
    warnings.warn(
        f"{name} diverged {len(events)} time(s), at sample {where}"
        f"{' …' if len(events) > 5 else ''}; re-initialised: P = P0, last sane parameters kept",
        DivergenceWarning,
        stacklevel=stacklevel + 1,
    )
