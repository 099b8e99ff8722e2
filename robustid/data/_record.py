"""Input/output records from arrays, pandas Series or a DataFrame, with their sample time.

:func:`as_record` is the one place where :func:`robustid.identify` (and the CLI) turn what a
user passes into plain arrays: ``u`` of shape ``(N,)`` or ``(N, m)``, ``y`` of shape
``(N,)``, the sample time, and the input names. The index of pandas data gives the time
of each row:

* a ``DatetimeIndex`` / ``TimedeltaIndex``, or a float index: times (in seconds);
* an integer index: times in seconds, or, when ``dt`` is given, sample numbers (row ``k`` at
  time ``k dt``, what a counter column of a logger holds);
* a ``RangeIndex`` (pandas' default row numbers): no time, silently;
* any other index (strings, say: dates that were not parsed): no time, and
  :attr:`Record.note` says so (:func:`robustid.identify` warns when it then assumes
  ``dt = 1``).

The rows are put on their regular grid: gaps (rows dropped from a regular grid) become
missing samples (NaN), and an irregular or unsorted time index is an error.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._checks import as_real_array

#: Largest magnitude of data that least squares can square without overflow (1e308).
MAX_MAGNITUDE = 1e150

__all__ = ["Record", "as_record", "hold_inputs", "regular_grid", "time_axis"]


class Record(NamedTuple):
    """Arrays of one record: ``u`` (N,) or (N, m), ``y`` (N,), ``dt`` (None: unknown).

    ``start`` is the time of the first row (a ``pandas.Timestamp`` for a ``DatetimeIndex``,
    else seconds; None without a time index); ``note`` a sentence for the user when the
    data hold a time that gave no sample time, or one that disagrees with a given ``dt``.
    """

    u: np.ndarray
    y: np.ndarray
    dt: float | None
    u_names: tuple[str, ...]
    y_name: str
    index: object  # the pandas index of the data, or None
    start: object = None
    note: str | None = None


def _is_pandas(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "pandas"


def _index_kind(index) -> str:
    """``"time"`` (datetimes, timedeltas, floats: seconds), ``"count"`` (integers that are
    not pandas' default ``RangeIndex``), ``"none"`` (no index, a ``RangeIndex``) or
    ``"other"`` (an index that holds no time)."""
    import pandas as pd

    if index is None or isinstance(index, pd.RangeIndex):
        return "none"
    if isinstance(index, pd.DatetimeIndex | pd.TimedeltaIndex):
        return "time"
    dtype = getattr(index, "dtype", None)
    if pd.api.types.is_float_dtype(dtype):
        return "time"
    if pd.api.types.is_integer_dtype(dtype):
        return "count"
    return "other"


def regular_grid(index) -> tuple[float | None, np.ndarray | None]:
    """Step of a time index and the positions of its rows on the regular grid.

    Parameters
    ----------
    index : pandas.Index
        A ``DatetimeIndex`` / ``TimedeltaIndex`` (step in seconds), a float or an integer
        index (step in its units: the smallest step of floats, the greatest common divisor
        of the steps of integers), or any other index (then ``(None, None)``: no time
        information; a ``RangeIndex`` too).

    Returns
    -------
    step : float or None
        The step of the grid.
    positions : ndarray of int or None
        Grid position of each row (``0 … M-1``); rows missing from the grid are gaps.

    Raises
    ------
    ValueError
        An unsorted, duplicated or irregular time index (steps that are not whole
        multiples of the smallest one), or one with NaN.

    Examples
    --------
    >>> import pandas as pd
    >>> idx = pd.to_datetime(["2026-01-01 00:00:00", "2026-01-01 00:00:01",
    ...                       "2026-01-01 00:00:03"])
    >>> regular_grid(idx)
    (1.0, array([0, 1, 3]))
    >>> regular_grid(pd.Index([0.0, 2.0, 4.0, 8.0]))
    (2.0, array([0, 1, 2, 4]))
    """
    import pandas as pd

    kind = _index_kind(index)
    if kind not in ("time", "count"):
        return None, None
    if index.size < 2:
        raise ValueError("a time index needs at least two rows to give the sample time")
    if isinstance(index, pd.DatetimeIndex | pd.TimedeltaIndex):
        ns = index.as_unit("ns") if hasattr(index, "as_unit") else index
        t, unit, scale = np.asarray(ns.asi8, dtype=np.int64), " s", 1e-9
    else:
        t, unit, scale = index.to_numpy(), "" if kind == "count" else " s", 1.0
    steps = np.diff(t)
    if not np.all(steps > 0):  # also NaN
        raise ValueError(
            "the time index must be strictly increasing (sorted, no duplicates, no NaN)"
        )
    base = np.gcd.reduce(steps) if kind == "count" else steps.min()
    ratio = steps / base
    if not np.allclose(ratio, np.round(ratio), rtol=0.0, atol=1e-6):
        bad = int(np.flatnonzero(~np.isclose(ratio, np.round(ratio), atol=1e-6))[0])
        raise ValueError(
            f"irregular time index: the step after row {bad} ({steps[bad] * scale:g}{unit}) "
            f"is not a whole multiple of the sample time {base * scale:g}{unit}; resample "
            "the data first"
        )
    positions = np.concatenate([[0], np.cumsum(np.round(ratio).astype(np.int64))])
    if t.dtype.kind == "f":
        return float(t[-1] - t[0]) / int(positions[-1]), positions  # round-off averaged
    return float(base) * scale, positions


def _timing(data, index, dt):
    """``(dt, start, note, positions)`` of a record from its index (module docstring) and
    ``dt``: :attr:`Record.dt`, :attr:`Record.start`, :attr:`Record.note` and the grid
    positions of :func:`regular_grid`."""
    import pandas as pd

    kind = _index_kind(index)
    step, positions = regular_grid(index)
    start = None
    if kind in ("time", "count"):
        first = index[0]
        if isinstance(first, pd.Timedelta):
            first = first.total_seconds()
        start = first if isinstance(first, pd.Timestamp) else float(first)
    note = None
    if dt is not None:
        if kind == "count":  # sample numbers: row k at time k dt
            start, dt = start * dt, step * dt
        elif kind == "time" and not math.isclose(step, dt, rel_tol=1e-6):
            note = (f"dt = {dt:g} s is given, the time index steps by {step:g} s: "
                    f"dt = {dt:g} s is used")
        return dt, start, note, positions
    if step is not None:
        return step, start, None, positions
    if kind == "other":
        note = (f"the index (dtype {index.dtype}) holds no time: parse it (pandas.to_datetime) "
                "or pass dt=")
    columns = getattr(data, "columns", ())
    timed = [c for c in columns if pd.api.types.is_datetime64_any_dtype(data[c])
             or pd.api.types.is_timedelta64_dtype(data[c])]
    if timed:
        note = (f"the column {timed[0]!r} holds times but is not the index: "
                f"data.set_index({timed[0]!r}) gives the sample time, or pass dt=")
    return None, start, note, positions


def _column(data, name, what: str):
    try:
        return data[name]
    except KeyError:
        raise ValueError(
            f"{what} column {name!r} is not in the data; columns: {list(data.columns)}"
        ) from None


def _numeric(values, name: str) -> np.ndarray:
    return as_real_array(values, name, "numeric data (an array, Series or column)")


def as_record(data=None, u=None, y=None, dt: float | None = None) -> Record:
    """Arrays, Series or DataFrame columns as a :class:`Record`.

    Parameters
    ----------
    data : pandas.DataFrame, optional
        With ``u`` (a column name or a list of them) and ``y`` (a column name).
    u, y : array_like or pandas.Series
        Without ``data``: the input(s) ``(N,)`` / ``(N, m)`` and the output ``(N,)``.
    dt : float, optional
        Sample time in seconds; default: from a time index (module docstring), else None.
        With an integer index: the time of one sample number.

    Returns
    -------
    Record
        Gaps of a regular time index are filled with NaN rows (missing samples).

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"u": [1.0, 2.0, 3.0], "y": [0.0, 1.0, 2.0]},
    ...                   index=pd.to_timedelta([0, 50, 150], unit="ms"))
    >>> rec = as_record(df, u="u", y="y")
    >>> rec.dt, rec.y.tolist()
    (0.05, [0.0, 1.0, nan, 2.0])
    """
    index = None
    if data is not None:
        if not (_is_pandas(data) and hasattr(data, "columns")):
            raise TypeError(f"data must be a pandas DataFrame, got {type(data).__name__}")
        if u is None or y is None:
            raise ValueError("with data, give the column names: u='…' (or a list) and y='…'")
        u_names = (u,) if isinstance(u, str) else tuple(u)
        if not u_names:
            raise ValueError("u must name at least one input column")
        y_name = y
        if not isinstance(y_name, str):
            raise TypeError(f"y must be one column name with data, got {y!r}")
        for name in u_names:
            _column(data, name, "input")
        u_arr = _numeric(data[list(u_names)].to_numpy(), "u")
        y_arr = _numeric(_column(data, y_name, "output").to_numpy(), "y")
        index = data.index
    else:
        if u is None or y is None:
            raise TypeError("give u and y (arrays or Series), or data with column names")
        u_names = _names(u, "u")
        y_name = getattr(y, "name", None) or _names(y, "y")[0]
        indexes = [obj.index for obj in (u, y) if _is_pandas(obj)]
        if len(indexes) == 2 and not indexes[0].equals(indexes[1]):
            raise ValueError(
                "u and y are pandas objects with different indexes: align them first "
                "(e.g. pandas.concat([u, y], axis=1, join='inner')) or pass .to_numpy()"
            )
        index = indexes[0] if indexes else None
        u_arr, y_arr = _numeric(u, "u"), _numeric(y, "y")
    if u_arr.ndim == 2 and u_arr.shape[1] == 1:
        u_arr = u_arr[:, 0]
    if y_arr.ndim == 2 and y_arr.shape[1] == 1:  # a column vector, df[["y"]]
        y_arr = y_arr[:, 0]
    if u_arr.ndim not in (1, 2) or y_arr.ndim != 1:
        raise ValueError(
            f"u must have shape (N,) or (N, m) and y shape (N,) or (N, 1) (one output), "
            f"got {u_arr.shape} and {y_arr.shape}"
        )
    if u_arr.shape[0] != y_arr.shape[0]:
        raise ValueError(
            f"u and y must have the same number of samples, got u {u_arr.shape} and y "
            f"{y_arr.shape}"
        )
    if y_arr.size == 0:
        raise ValueError("u and y hold no samples")
    for arr, name in ((u_arr, "u"), (y_arr, "y")):
        top = float(np.nanmax(np.abs(arr), initial=0.0))
        if math.isfinite(top) and top > MAX_MAGNITUDE:
            raise ValueError(
                f"{name} reaches {top:.3g}: its squares overflow (above {MAX_MAGNITUDE:g}); "
                "rescale the data (engineering units)"
            )
    dt, start, note, positions = _timing(data, index, dt)
    if positions is not None and positions[-1] + 1 != positions.size:
        size = int(positions[-1]) + 1
        full_u = np.full((size, *u_arr.shape[1:]), np.nan)
        full_y = np.full(size, np.nan)
        full_u[positions], full_y[positions] = u_arr, y_arr
        u_arr, y_arr = full_u, full_y
    return Record(u_arr, y_arr, dt, u_names, str(y_name), index, start, note)


def time_axis(start, size: int, dt: float, known: bool = True):
    """Times of the ``size`` samples of a record (its plots' x axis) and the axis label.

    Parameters
    ----------
    start : pandas.Timestamp, float or None
        :attr:`Record.start` (None: 0).
    size : int
    dt : float
        Sample time.
    known : bool
        Whether ``dt`` is in seconds (else the axis counts samples).

    Returns
    -------
    times : ndarray (size,) or pandas.DatetimeIndex
    label : str

    Examples
    --------
    >>> t, label = time_axis(10.0, 3, 2.0)
    >>> t.tolist(), label
    ([10.0, 12.0, 14.0], 'time (s)')
    >>> time_axis(None, 3, 1.0, known=False)[1]
    'sample'
    """
    steps = np.arange(size) * dt
    if _is_pandas(start):
        import pandas as pd

        return start + pd.to_timedelta(steps, unit="s"), "time"
    return (0.0 if start is None else start) + steps, "time (s)" if known else "sample"


def _names(u, default: str) -> tuple[str, ...]:
    if _is_pandas(u) and hasattr(u, "columns"):
        return tuple(str(c) for c in u.columns)
    name = getattr(u, "name", None)
    if name is not None:
        return (str(name),)
    arr = np.asarray(u) if not isinstance(u, str | bytes) else np.zeros(0)
    m = arr.shape[1] if arr.ndim == 2 else 1
    return (default,) if m == 1 else tuple(f"{default}{j + 1}" for j in range(m))


def hold_inputs(u: np.ndarray) -> np.ndarray:
    """Missing inputs ``(N, m)`` replaced by the last finite one; before the first finite
    one by that one (the plant at rest at its first input, as :func:`esr.delay_inputs`
    assumes before the record); 0 for an input with no finite value.

    Examples
    --------
    >>> hold_inputs(np.array([[np.nan], [1.0], [np.nan], [3.0]]))[:, 0].tolist()
    [1.0, 1.0, 1.0, 3.0]
    """
    finite = np.isfinite(u)
    if finite.all():
        return u
    out = np.empty_like(u)
    for j in range(u.shape[1]):
        idx = np.where(finite[:, j], np.arange(u.shape[0]), -1)
        np.maximum.accumulate(idx, out=idx)
        first = np.flatnonzero(finite[:, j])
        before = u[first[0], j] if first.size else 0.0
        out[:, j] = np.where(idx >= 0, u[np.maximum(idx, 0), j], before)
    return out
