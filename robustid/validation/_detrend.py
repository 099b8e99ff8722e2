""":func:`detrend` of :mod:`robustid.validation`: records in deviations from their operating
point (MATLAB's and scipy's ``detrend``), column by column, NaN kept as missing."""

from __future__ import annotations

import sys

import numpy as np

from .._checks import as_real_array

#: The trends :func:`detrend` removes.
TRENDS = ("linear", "constant")


def detrend(data, type: str = "linear"):  # noqa: A002  (scipy's and MATLAB's name)
    r"""Remove the mean or the least-squares line from each column of a record.

    What ``scipy.signal.detrend(data, axis=0)`` and MATLAB's ``detrend`` do, for
    the columns of a record: the inputs and the output of an experiment in deviations from
    its operating point, ready for a model without offset or for
    ``Model.compare(..., offset="none")``. Missing samples (NaN) stay missing and are left
    out of the fit. The line is fitted against the sample number, or against the time of
    a pandas time (or numeric) index, so a gap in the index does not bend it.

    Parameters
    ----------
    data : array_like (N,) or (N, m), pandas Series or DataFrame
        Samples in the rows, one signal per column.
    type : {"linear", "constant"}
        ``"linear"`` (default, as scipy and MATLAB): the least-squares line;
        ``"constant"``: the mean.

    Returns
    -------
    ndarray of the shape of ``data``, or a Series / DataFrame with its index and names.

    Raises
    ------
    ValueError
        For another ``type``, or data of more than two dimensions.

    Examples
    --------
    >>> import numpy as np
    >>> detrend([1.0, 2.0, 4.0, 5.0], type="constant")
    array([-2., -1.,  1.,  2.])
    >>> np.round(detrend(np.c_[[1.0, 3.0, 5.0, 7.0], [2.0, 2.0, np.nan, 2.0]]), 12)
    array([[ 0.,  0.],
           [ 0.,  0.],
           [ 0., nan],
           [ 0.,  0.]])
    """
    if not isinstance(type, str) or type not in TRENDS:
        raise ValueError(
            f"type must be one of {', '.join(repr(t) for t in TRENDS)}, got {type!r}"
        )
    pd = sys.modules.get("pandas")  # pandas data come only with pandas imported
    frame = pd is not None and isinstance(data, pd.Series | pd.DataFrame)
    index = data.index if frame else None
    values = as_real_array(data.to_numpy() if frame else data, "data",
                           "a numeric array of shape (N,) or (N, m)")
    if values.ndim not in (1, 2):
        raise ValueError(f"data must have shape (N,) or (N, m), got {values.shape}")
    columns = values.reshape(values.shape[0], -1).copy()
    t = _times(index, columns.shape[0])
    for j in range(columns.shape[1]):
        x = columns[:, j]
        ok = np.isfinite(x)
        if not ok.any():
            continue
        if type == "constant" or ok.sum() < 2:
            x[ok] -= x[ok].mean()
            continue
        tc = t[ok] - t[ok].mean()  # centred: the line's two columns are orthogonal
        slope = (tc @ x[ok]) / (tc @ tc) if tc @ tc > 0 else 0.0
        x[ok] -= x[ok].mean() + slope * tc
    out = columns.reshape(values.shape)
    if index is None:
        return out
    if values.ndim == 1:  # a Series (``type`` is the argument here, not the builtin)
        return data.__class__(out, index=index, name=data.name)
    return data.__class__(out, index=index, columns=data.columns)


def _times(index, N: int) -> np.ndarray:
    """Float times of a pandas time or numeric index (seconds), else ``0 … N − 1``."""
    if index is None:
        return np.arange(N, dtype=float)
    import pandas as pd

    if isinstance(index, pd.DatetimeIndex):
        return (index - index[0]).total_seconds().to_numpy(float)
    if isinstance(index, pd.TimedeltaIndex):
        return index.total_seconds().to_numpy(float)
    if pd.api.types.is_numeric_dtype(index):
        return index.to_numpy(float)
    return np.arange(N, dtype=float)
