"""Real measured records: a reader and a downloader for DaISy ``.dat`` files.

DaISy, the Database for the Identification of Systems (KU Leuven ESAT/STADIUS), keeps
measured input/output records of real processes as whitespace-separated columns of
numbers, one sample a line. Cite it as

    B.L.R. De Moor (ed.), *DaISy: Database for the Identification of Systems*,
    Department of Electrical Engineering, ESAT/STADIUS, KU Leuven, Belgium,
    https://homes.esat.kuleuven.be/~smc/daisy/daisydata.html

robustid does not ship the data (no licence comes with it; DaISy asks for the citation
above). :func:`fetch_daisy` downloads a record from the DaISy file server,
``https://ftp.esat.kuleuven.be/pub/SISTA/data/<category>/<file>.dat.gz``, and caches it
(decompressed) in ``data_home``: the argument, else ``$ROBUSTID_DATA``, else
``~/robustid_data``. :func:`load_daisy` reads a cached record by name, or any DaISy-format
file by path.

Known records (:data:`RECORDS`):

``"dryer"`` (DaISy 96-006)
    Feedback PT326 "hair dryer": air through a tube heated by a resistor. Columns: heater
    voltage ``u`` (binary, 3.41 / 6.41 V), outlet air temperature ``y`` (thermocouple
    voltage). 1000 samples; DaISy gives no sample time, the usual value is 0.08 s. Three
    samples of dead time.
``"heating_system"`` (DaISy 99-001)
    A 300 W halogen lamp heating a thin steel plate. Columns: time (s), lamp drive
    voltage ``u``, plate temperature ``y`` (°C). 801 samples, 2 s; the input is a
    staircase of only five steps. About two samples of dead time.

``"ballbeam"`` (DaISy 96-004)
    The ESAT-SISTA ball-and-beam practicum: beam angle ``u``, ball position ``y``. 1000
    samples, 0.1 s; open-loop unstable.
``"CD_player_arm"`` (DaISy 96-007)
    The arm of a CD player: actuator forces ``u1, u2``, tracking outputs ``y1, y2``
    (two outputs). 2048 samples, no sample time given (1); closed-loop data converted to
    open-loop-equivalent data, highly coloured inputs.
``"thermic_res_wall"`` (DaISy 96-011)
    Heat flow density through a two-layer wall: internal and external wall temperatures
    ``u1, u2``, heat flow density ``y``. 1680 samples, no sample time given (1); the heat
    flow responds within the sample (direct feedthrough).

The dryer and the heating system carry an operating point (``y`` around 4.8 V and
130 °C): they are raw, not mean-removed.
"""

from __future__ import annotations

import gzip
import hashlib
import os
import warnings
from pathlib import Path
from urllib.error import URLError
from urllib.request import urlopen

import numpy as np

from ._catalogue import DAISY_INDEX, RECORDS
from ._catalogue import DAISY_URL as DAISY_URL
from ._daisy_record import DaisyRecord

__all__ = ["load_daisy", "fetch_daisy", "get_data_home", "DaisyRecord", "RECORDS"]


def get_data_home(data_home=None) -> Path:
    """The cache directory: ``data_home``, else ``$ROBUSTID_DATA``, else ``~/robustid_data``.

    It is not created here (:func:`fetch_daisy` creates it when it writes).

    Examples
    --------
    >>> get_data_home("/tmp/somewhere")
    PosixPath('/tmp/somewhere')
    """
    if data_home is None:
        data_home = os.environ.get("ROBUSTID_DATA") or Path("~") / "robustid_data"
    return Path(data_home).expanduser()


def _parse(text: str, source: str) -> np.ndarray:
    """Whitespace- (or comma-) separated numbers, one sample a line; ``%``/``#`` comments."""
    rows = []
    width = None
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("%", 1)[0].split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        try:
            row = [float(tok) for tok in line.split()]
        except ValueError:
            raise ValueError(
                f"{source}, line {lineno}: not a row of numbers: {line[:60]!r}"
            ) from None
        if width is None:
            width = len(row)
        elif len(row) != width:
            raise ValueError(
                f"{source}, line {lineno}: {len(row)} columns, the first row has {width}"
            )
        rows.append(row)
    if not rows:
        raise ValueError(f"{source}: no data")
    return np.array(rows, dtype=float)


def _read(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return _parse(raw.decode("latin-1"), str(path))


def _as_columns(columns, width: int, source: str) -> dict:
    if columns is None:
        if width == 2:
            return {"u": 0, "y": 1}
        raise ValueError(
            f"{source} has {width} columns: pass columns={{'u': ..., 'y': ..., "
            "'time': ...}} (0-based column indices) to say which is which"
        )
    if not isinstance(columns, dict) or not {"u", "y"} <= set(columns):
        raise TypeError(
            "columns must be a dict with keys 'u' and 'y' (and optionally 'time') mapping "
            f"to 0-based column indices, got {columns!r}"
        )
    unknown = set(columns) - {"u", "y", "time"}
    if unknown:
        raise ValueError(f"columns has unknown keys {sorted(unknown)}; use 'u', 'y', 'time'")
    for key, idx in columns.items():
        if idx is None and key == "time":
            continue
        for i in np.atleast_1d(idx):
            if (
                isinstance(i, bool)
                or not isinstance(i, int | np.integer)
                or not -width <= i < width
            ):
                raise ValueError(
                    f"columns[{key!r}] must be column indices in 0 … {width - 1}, got {idx!r}"
                )
    return columns


def load_daisy(
    path_or_name,
    *,
    columns=None,
    dt: float | None = None,
    data_home=None,
    download: bool = False,
) -> DaisyRecord:
    """Read a DaISy ``.dat`` record: a known name (from the cache) or a file path.

    Parameters
    ----------
    path_or_name : str or os.PathLike
        A name of :data:`RECORDS` (``"dryer"``, ``"heating_system"``), looked up in the
        cache ``data_home``; or the path of a DaISy-format file (whitespace-separated
        numbers, one sample a line; ``.gz`` accepted). A file whose name is a known
        record's (``dryer.dat``) gets that record's metadata.
    columns : dict, optional
        0-based column indices ``{"u": int or list, "y": int or list, "time": int}``.
        Default: the known record's, or ``u, y`` for a two-column file.
    dt : float, optional
        Sample time. Default: the known record's, else the median step of the time
        column, else 1.
    data_home : str or os.PathLike, optional
        Cache directory (:func:`get_data_home`).
    download : bool
        Download a known record that is not cached yet (:func:`fetch_daisy`).

    Returns
    -------
    DaisyRecord

    Raises
    ------
    FileNotFoundError
        No such file, or a known record that is not cached (``download=False``).
    ValueError
        A line that is not a row of numbers, ragged rows, bad ``columns``.

    References
    ----------
    .. [1] B. L. R. De Moor (ed.), *DaISy: Database for the Identification of Systems*, Department
       of Electrical Engineering, ESAT/STADIUS, KU Leuven, Belgium.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "toy.dat"
    >>> _ = path.write_text("0.0 1.0 10.0\\n0.5 2.0 11.0\\n1.0 3.0 12.5\\n")
    >>> rec = load_daisy(path, columns={"time": 0, "u": 1, "y": 2})
    >>> rec.u, rec.y, rec.dt
    (array([1., 2., 3.]), array([10. , 11. , 12.5]), 0.5)
    """
    if isinstance(path_or_name, bytes):
        path_or_name = os.fsdecode(path_or_name)
    if not isinstance(path_or_name, str | os.PathLike):
        raise TypeError(
            f"path_or_name must be a record name or a path, got {type(path_or_name).__name__}"
        )
    meta = None
    text = os.fspath(path_or_name)
    if text in RECORDS and not Path(text).is_file():
        meta = RECORDS[text]
        name = text
        path = get_data_home(data_home) / meta.file
        if not path.is_file():
            if not download:
                raise FileNotFoundError(
                    f"DaISy record {name!r} is not in the cache {path.parent}: "
                    f"robustid.fetch_daisy({name!r}) downloads it from {meta.url} "
                    "(or load_daisy(..., download=True), or pass the path of a local copy)"
                )
            path = fetch_daisy(name, data_home=data_home)
    else:
        path = Path(text).expanduser()
        if not path.is_file():
            known = ", ".join(repr(k) for k in RECORDS)
            raise FileNotFoundError(f"no file {path} (and not a known record name: {known})")
        stem = path.name.removesuffix(".gz").removesuffix(".dat")
        meta = RECORDS.get(stem)
        name = stem
    data = _read(path)
    if columns is None and meta is not None:
        columns = meta.columns
    cols = _as_columns(columns, data.shape[1], str(path))
    u = data[:, cols["u"]]
    y = data[:, cols["y"]]
    t_idx = cols.get("time")
    time = None if t_idx is None else data[:, t_idx]
    if dt is None:
        if meta is not None:
            dt = meta.dt
        elif time is not None and time.size > 1:
            dt = float(np.median(np.diff(time)))
        else:
            dt = 1.0
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
    return DaisyRecord(
        u,
        y,
        dt=dt,
        name=name,
        description="" if meta is None else meta.description,
        time=time,
        delay=None if meta is None else meta.delay,
        daisy_id=None if meta is None else meta.daisy_id,
        data=data,
        source=path,
    )


def fetch_daisy(name: str, *, data_home=None, force: bool = False, timeout: float = 30.0) -> Path:
    """Download a known DaISy record into the cache; return the path of its ``.dat``.

    The file comes from ``https://ftp.esat.kuleuven.be/pub/SISTA/data/<category>/<file>.dat.gz``
    (DaISy, De Moor (ed.), KU Leuven; :data:`DAISY_INDEX` describes every record), is
    decompressed, checked against the MD5 of the copy robustid was tested with (a
    warning if it differs) and written to ``data_home`` (argument, ``$ROBUSTID_DATA`` or
    ``~/robustid_data``). A cached file is not downloaded again unless ``force``.

    Parameters
    ----------
    name : str
        A key of :data:`RECORDS`.
    data_home : str or os.PathLike, optional
    force : bool
        Download even if cached.
    timeout : float
        Seconds.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        Unknown name.
    ConnectionError
        The download failed (offline?); the message says where to put a copy by hand.

    References
    ----------
    .. [1] B. L. R. De Moor (ed.), *DaISy: Database for the Identification of Systems*, Department
       of Electrical Engineering, ESAT/STADIUS, KU Leuven, Belgium.

    Examples
    --------
    >>> path = fetch_daisy("dryer")            # doctest: +SKIP
    >>> load_daisy("dryer").u.shape            # doctest: +SKIP
    (1000,)
    """
    if name not in RECORDS:
        raise ValueError(f"name must be one of {sorted(RECORDS)}, got {name!r}")
    meta = RECORDS[name]
    home = get_data_home(data_home)
    path = home / meta.file
    if path.is_file() and not force:
        return path
    try:
        with urlopen(meta.url, timeout=timeout) as response:
            raw = response.read()
    except (URLError, OSError, ValueError) as err:
        raise ConnectionError(
            f"could not download DaISy record {name!r} from {meta.url} ({err}); offline? "
            f"Download it by hand (see {DAISY_INDEX}), decompress it and put it at {path} "
            "or pass its path to load_daisy"
        ) from err
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as err:
            raise ConnectionError(f"the download of {meta.url} is not a valid gzip file") from err
    data = _parse(raw.decode("latin-1"), meta.url)  # refuse to cache garbage
    if hashlib.md5(raw).hexdigest() != meta.md5:
        warnings.warn(
            f"{meta.url}: the MD5 differs from the copy robustid was tested with "
            f"({data.shape[0]} rows, {meta.n_samples} expected)",
            stacklevel=2,
        )
    home.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".part")
    with open(tmp, "wb") as fh:
        fh.write(raw)
    tmp.replace(path)
    return path
