"""A measured input/output record, :class:`DaisyRecord`, as :func:`~robustid.load_daisy`
returns it (the inputs, the output, the sample time; split and to_frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["DaisyRecord"]


class DaisyRecord:
    """One measured record: inputs, outputs, sample time and description.

    Attributes
    ----------
    u : ndarray (N,) or (N, m)
        Inputs (1-D for one input).
    y : ndarray (N,) or (N, p)
        Outputs (1-D for one output).
    time : ndarray (N,) or None
        The time column, if the file has one.
    dt : float
        Sample time.
    name, description : str
    delay : int or None
        Known input delay in samples (MATLAB's ``nk``), if any.
    daisy_id : str or None
        DaISy's identifier (e.g. ``"96-006"``).
    data : ndarray (N, columns)
        The file's numbers as read.
    source : pathlib.Path or None
        The file read.

    Examples
    --------
    >>> import numpy as np
    >>> rec = DaisyRecord(u=np.arange(6.0), y=np.arange(6.0) ** 2, dt=0.5, name="toy")
    >>> len(rec), rec.dt
    (6, 0.5)
    >>> est, val = rec.split(2 / 3)
    >>> est.y, val.u
    (array([0., 1., 4., 9.]), array([4., 5.]))
    >>> list(rec.to_frame().columns)
    ['u', 'y']
    """

    def __init__(
        self,
        u,
        y,
        dt: float = 1.0,
        name: str = "",
        description: str = "",
        time=None,
        delay: int | None = None,
        daisy_id: str | None = None,
        data=None,
        source=None,
    ):
        self.u = np.asarray(u, dtype=float)
        self.y = np.asarray(y, dtype=float)
        if self.u.shape[0] != self.y.shape[0]:
            raise ValueError(
                f"u and y must have the same number of samples, got {self.u.shape[0]} "
                f"and {self.y.shape[0]}"
            )
        self.time = None if time is None else np.asarray(time, dtype=float)
        self.dt = float(dt)
        self.name = name
        self.description = description
        self.delay = delay
        self.daisy_id = daisy_id
        self.data = None if data is None else np.asarray(data, dtype=float)
        self.source = None if source is None else Path(source)

    def __len__(self) -> int:
        return int(self.y.shape[0])

    def __repr__(self) -> str:
        m = 1 if self.u.ndim == 1 else self.u.shape[1]
        p = 1 if self.y.ndim == 1 else self.y.shape[1]
        return (
            f"DaisyRecord(name={self.name!r}, N={len(self)}, inputs={m}, outputs={p}, "
            f"dt={self.dt:g}, delay={self.delay})"
        )

    def _part(self, sl: slice, suffix: str) -> DaisyRecord:
        return DaisyRecord(
            self.u[sl],
            self.y[sl],
            self.dt,
            f"{self.name}{suffix}",
            self.description,
            None if self.time is None else self.time[sl],
            self.delay,
            self.daisy_id,
            None if self.data is None else self.data[sl],
            self.source,
        )

    def split(self, fraction: float = 2 / 3) -> tuple[DaisyRecord, DaisyRecord]:
        """The first ``fraction`` of the samples (estimation) and the rest (validation).

        The split index is ``round(fraction * N)``.

        Examples
        --------
        >>> import numpy as np
        >>> est, val = DaisyRecord(np.zeros(9), np.zeros(9)).split()
        >>> len(est), len(val)
        (6, 3)
        """
        if not 0.0 < float(fraction) < 1.0:
            raise ValueError(f"fraction must be in (0, 1), got {fraction!r}")
        cut = int(round(float(fraction) * len(self)))
        return self._part(slice(0, cut), "[estimation]"), self._part(
            slice(cut, None), "[validation]"
        )

    def to_frame(self):
        """A pandas ``DataFrame`` with columns ``time`` (if any), ``u`` (``u1 …``), ``y``
        (``y1 …``), indexed by sample.

        Examples
        --------
        >>> import numpy as np
        >>> DaisyRecord(np.zeros((2, 2)), [1.0, 2.0]).to_frame().columns.tolist()
        ['u1', 'u2', 'y']
        """
        import pandas as pd

        cols = {}
        if self.time is not None:
            cols["time"] = self.time
        for prefix, v in (("u", self.u), ("y", self.y)):
            if v.ndim == 1:
                cols[prefix] = v
            else:
                for j in range(v.shape[1]):
                    cols[f"{prefix}{j + 1}"] = v[:, j]
        return pd.DataFrame(cols)
