""":func:`identify_many`: :func:`~robustid.identify` on many independent streams, serially
or through any ``concurrent.futures`` executor, with per-stream seeds so that the results
do not depend on the executor or the order of completion.
"""

from __future__ import annotations

from concurrent.futures import Executor

import numpy as np

from .._checks import check_order
from .._parallel import map_ordered
from . import Identification, identify

__all__ = ["identify_many"]

#: Chunks per worker of :func:`identify_many` (:func:`robustid._parallel.map_ordered`).
STREAM_CHUNKS = 128


def _one(args) -> Identification:
    u, y, order, seed, options = args
    return identify(u, y, order, random_state=seed, **options)


def identify_many(
    us,
    ys=None,
    order=None,
    *,
    executor: Executor | str | None = None,
    progress: bool = True,
    random_state=None,
    **identify_options,
):
    """:func:`identify` on many independent streams, serially or through an executor.

    Stream ``i`` is identified with the seed ``SeedSequence(random_state).spawn(B)[i]``,
    so the results do not depend on the executor or the order of completion.

    Parameters
    ----------
    us, ys : sequences of B arrays, arrays (B, N), or dicts / DataFrames keyed by name
        Inputs (each ``(N,)`` or ``(N, m)``) and outputs of the streams; lengths may
        differ. With dicts (or DataFrames, one column per stream) the results are a
        dict with the same keys. A dict of DataFrames with ``ys=None`` passes each
        DataFrame to :func:`identify` (give ``u=`` and ``y=`` column names).
    order : int or "auto"
        Model order.
    executor : concurrent.futures.Executor, "serial" or None
        E.g. ``ProcessPoolExecutor(max_workers=2)`` or dask's ``Client.get_executor()``;
        ``"serial"`` runs in this process; None (default) uses a process pool over all
        cores for 32 streams or more, else serial.
    progress : bool
        Show a tqdm progress bar.
    random_state : None, int or SeedSequence
        Root seed of the per-stream seeds.
    **identify_options
        Passed to :func:`identify` (``delay``, ``offset``, …).

    Returns
    -------
    list of Identification, or dict of Identification (keyed like the input)

    Examples
    --------
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> runs = [simulate(thesis_plant(), 500, random_state=s) for s in range(2)]
    >>> res = identify_many([r.u for r in runs], [r.z for r in runs], 3, progress=False)
    >>> len(res)
    2
    """
    if order is None:
        raise TypeError("identify_many() needs the model order")
    if order != "auto":
        check_order(order)
    keys = None
    if ys is None:
        if not isinstance(us, dict):
            raise TypeError("ys may be left out only with a dict of DataFrames")
        keys = list(us)
        frames = [us[k] for k in keys]
        us, ys = frames, [identify_options.pop("y", None)] * len(frames)
        u_col = identify_options.pop("u", None)
        identify_options["u"] = u_col
    elif isinstance(us, dict) or hasattr(us, "columns"):
        keys = list(us.keys()) if isinstance(us, dict) else list(us.columns)
        other = list(ys.keys()) if isinstance(ys, dict) else list(getattr(ys, "columns", []))
        if sorted(map(str, other)) != sorted(map(str, keys)):
            raise ValueError(f"us and ys must have the same keys, got {keys} and {other}")
        us = [us[k] for k in keys]  # Series keep their time index: dt and gaps
        ys = [ys[k] for k in keys]
    else:
        us, ys = list(us), list(ys)
    if len(us) != len(ys):
        raise ValueError(
            f"us and ys must hold the same number of streams, got {len(us)}, {len(ys)}"
        )
    root = (
        random_state
        if isinstance(random_state, np.random.SeedSequence)
        else np.random.SeedSequence(random_state)
    )
    jobs = [
        (u, y, order, seed, identify_options)
        for u, y, seed in zip(us, ys, root.spawn(len(us)), strict=True)
    ]
    # small chunks (1000 streams on 2 workers: 250 chunks of 4, about 0.2 s each): the
    # workers finish within a chunk of each other (chunks of 32 left one idle for up to
    # 1.3 s at the end), and a chunk's scheduling (below a millisecond) stays negligible
    results = map_ordered(_one, jobs, executor=executor, progress=progress, desc="identify",
                          chunks_per_worker=STREAM_CHUNKS)
    return results if keys is None else dict(zip(keys, results, strict=True))

