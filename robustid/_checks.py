"""Argument checks shared by the public entry points.

Every check raises :class:`TypeError` or :class:`ValueError` with a message that names
the argument and says what was expected, so that bad input never turns into a silent
NaN or a crash deep inside numpy.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "MAX_ORDER",
    "check_order",
    "check_positive",
    "check_nonnegative",
    "check_fraction",
    "as_covariance",
    "as_square",
    "as_vector",
    "as_signal",
    "as_real_array",
    "as_measurement",
    "as_input",
]


#: Largest model order / dimension of the online estimators (P has (3n)² entries).
MAX_ORDER = 1000


def check_order(order, name: str = "order", maximum: int | None = None) -> int:
    """Return ``order`` as an ``int`` >= 1 (and <= ``maximum`` if given) or raise."""
    if isinstance(order, bool) or not isinstance(order, numbers.Integral):
        raise TypeError(f"{name} must be an integer >= 1, got {order!r}")
    if order < 1 or (maximum is not None and order > maximum):
        bound = "" if maximum is None else f" and <= {maximum}"
        raise ValueError(f"{name} must be an integer >= 1{bound}, got {order}")
    return int(order)


def _as_real_scalar(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        arr = np.asarray(value) if not isinstance(value, str) else None
        if arr is None or arr.size != 1 or not np.issubdtype(arr.dtype, np.number):
            raise TypeError(f"{name} must be a real number, got {value!r}")
        if np.iscomplexobj(arr):
            raise TypeError(f"{name} must be a real number, got {value!r}")
        value = arr.reshape(()).item()
    return float(value)


def check_positive(value, name: str) -> float:
    """Return ``value`` as a finite float > 0 or raise."""
    v = _as_real_scalar(value, name)
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_nonnegative(value, name: str) -> float:
    """Return ``value`` as a finite float >= 0 or raise."""
    v = _as_real_scalar(value, name)
    if not np.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def check_fraction(value, name: str, *, low_open: bool = True) -> float:
    """Return ``value`` as a float in (0, 1] (or [0, 1] with ``low_open=False``)."""
    v = _as_real_scalar(value, name)
    ok = (0.0 < v <= 1.0) if low_open else (0.0 <= v <= 1.0)
    if not ok:
        interval = "(0, 1]" if low_open else "[0, 1]"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return v


def as_covariance(value, dim: int, name: str, *, definite: bool = False) -> np.ndarray:
    """Return a symmetric ``(dim, dim)`` covariance from a scalar or a matrix.

    A scalar ``c`` means ``c * I``. The matrix must be finite, symmetric and positive
    semi-definite (positive definite with ``definite=True``).
    """
    if np.ndim(value) == 0:
        c = check_positive(value, name) if definite else check_nonnegative(value, name)
        return c * np.eye(dim)
    m = as_square(value, dim, name, f"a scalar or a ({dim}, {dim}) matrix")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(m, m.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(m).max())):
        raise ValueError(f"{name} must be symmetric")
    m = 0.5 * (m + m.T)
    eig_min = np.linalg.eigvalsh(m).min()
    tol = 1e-12 * max(1.0, np.abs(m).max())
    if definite and eig_min <= 0.0:
        raise ValueError(f"{name} must be positive definite (smallest eigenvalue {eig_min:.3g})")
    if eig_min < -tol:
        raise ValueError(
            f"{name} must be positive semi-definite (smallest eigenvalue {eig_min:.3g})"
        )
    return m


def as_square(value, dim: int, name: str, what: str | None = None) -> np.ndarray:
    """A ``(dim, dim)`` float matrix (a copy), NaN and indefinite ones included."""
    what = what or f"a ({dim}, {dim}) matrix"
    m = np.array(as_real_array(value, name, what), dtype=float)
    if m.shape != (dim, dim):
        raise ValueError(f"{name} must be {what}, got shape {m.shape}")
    return m


def as_vector(value, size: int, name: str) -> np.ndarray:
    """Return a finite float vector of shape ``(size,)`` (a column is accepted)."""
    try:
        v = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a numeric array of shape ({size},)") from None
    if v.size != size or (v.ndim == 2 and 1 not in v.shape) or v.ndim > 2:
        raise ValueError(f"{name} must have shape ({size},), got shape {v.shape}")
    v = v.reshape(size)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite")
    return v


def as_real_array(value, name: str, what: str = "a numeric array") -> np.ndarray:
    """``value`` as a float array, or a TypeError naming ``name``: for a string, for
    complex values (numpy would drop their imaginary part with only a ComplexWarning) and
    for text that merely looks like numbers (``["1", "2"]``)."""
    if isinstance(value, str | bytes):
        raise TypeError(f"{name} must be {what}, got a string")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}") from None
    if arr.dtype.kind == "c":
        raise TypeError(f"{name} must be real, got complex values")
    if arr.dtype.kind in "USV" or (
        arr.dtype.kind == "O" and any(isinstance(v, str | bytes | complex) for v in arr.flat)
    ):
        raise TypeError(f"{name} must be {what} of real numbers, got text or complex values")
    try:
        arr = arr.astype(float, copy=False)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}") from None
    # a read-only array (pandas' copy-on-write views, np.broadcast_to) is another type to
    # the compiled kernels: it would compile each of them a second time
    return arr if arr.flags.writeable else arr.copy()


def as_signal(value, name: str, *, allow_nan: bool = True) -> np.ndarray:
    """Return a 1-D float array (NaN marks a missing sample when ``allow_nan``)."""
    v = as_real_array(value, name, "a 1-D numeric array")
    if v.ndim == 2 and 1 in v.shape:
        v = v.reshape(-1)
    if v.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {v.shape}")
    # min/max propagate NaN and inf without allocating an N-element mask
    if not allow_nan and v.size and not (np.isfinite(v.min()) and np.isfinite(v.max())):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return v


def _as_real(value, name: str, what: str) -> float:
    """A real scalar (a 1-element array is accepted) as float, or TypeError/ValueError."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    if isinstance(value, bool | str | bytes):
        raise TypeError(f"{name} must be {what}, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}, got {type(value).__name__}") from None
    if arr.size != 1:
        raise ValueError(f"{name} must be {what} (a scalar), got shape {arr.shape}")
    return float(arr.reshape(()))


def as_measurement(z, name: str = "z") -> float:
    """A scalar measurement as float; NaN for a missing one (None, NaN, ±inf)."""
    return math.nan if z is None else _as_real(z, name, "a real scalar measurement")


def as_input(u, name: str = "u") -> float:
    """A finite scalar input as float (None means 0, as filterpy's ``predict(u=None)``)."""
    if u is None:
        return 0.0
    value = _as_real(u, name, "a finite real scalar input")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value
