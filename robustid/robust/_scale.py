"""The robust scale every stage uses, the normal-consistent MAD, and the cutoffs in its units.

One home: every module takes ``MAD_TO_SIGMA``, :func:`mad_scale` and the cutoffs
``CLEAN_SIGMAS`` / ``GROSS_SIGMAS`` from here.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MAD_TO_SIGMA", "CLEAN_SIGMAS", "GROSS_SIGMAS", "mad_scale", "median"]

#: ``1 / Φ⁻¹(3/4)``: makes the MAD a consistent estimate of a normal standard deviation.
MAD_TO_SIGMA = 1.4826
#: Within this many robust standard deviations a residual counts as clean (the screens'
#: ``CLEAN_CUTOFF``, the 2SLS start's ``IV_CUTOFF``, the Hampel filter's threshold).
CLEAN_SIGMAS = 3.5
#: Beyond this many robust standard deviations a sample is a gross error (the gross
#: pre-screen, the flags of ``identify``, its hard-rejection pass).
GROSS_SIGMAS = 4.0


def median(x) -> float:
    """``np.median`` of the non-empty 1-D ``x`` (NaN if it holds one), equal to it bit for
    bit, by one partial sort: a fifth of its time on 2000 samples, and every stage of
    :func:`robustid.identify` takes several robust scales.

    Examples
    --------
    >>> median([3.0, 1.0, 2.0]), median([4.0, 1.0, 3.0, 2.0]), median([1.0, np.nan])
    (2.0, 2.5, nan)
    """
    v = np.array(x, dtype=float)  # a copy: partitioned in place
    if np.isnan(v).any():
        return math.nan
    return _partitioned_median(v)


def _partitioned_median(v: np.ndarray) -> float:
    """The median of the non-empty 1-D float array ``v`` without NaN, which it reorders
    (partitions in place): its value depends on the values only, not on their order."""
    half = v.size // 2
    if v.size % 2:
        v.partition(half)
        return float(v[half])
    v.partition((half - 1, half))
    return float((v[half - 1] + v[half]) / 2)


def mad_scale(x, empty: float = float("nan"), *, center: bool = True) -> float:
    """``1.4826 · median |x − median x|`` over the finite entries (``empty`` if none).

    ``center=False``: the uncentred ``1.4826 · median |x|``, for residuals whose centre is
    0 by construction (innovations of a fitted model).

    Examples
    --------
    >>> mad_scale([1.0, 2.0, np.nan, 4.0])
    1.4826
    >>> mad_scale([1.0, 2.0, np.nan, 4.0], center=False)
    2.9652
    >>> mad_scale([np.nan], empty=0.0)
    0.0
    """
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]  # a copy, without NaN: its medians may reorder it
    if v.size == 0:
        return empty
    return float(MAD_TO_SIGMA * _partitioned_median(
        np.abs(v - _partitioned_median(v) if center else v)))
