"""Ordered, chunked mapping over independent work items on any executor.

Used by :func:`robustid.identify_many` and :mod:`robustid.study`: the items are run
serially, on a process pool over all cores (the default for many items), or through
any :class:`concurrent.futures.Executor` —
a ``ProcessPoolExecutor``, a ``ThreadPoolExecutor`` or dask's
``Client.get_executor()`` — in chunks, so that many small tasks do not drown in
scheduling overhead. Results always come back in the order of the items, so the same
items give the same results on every executor.
"""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from tqdm.auto import tqdm

__all__ = ["map_ordered", "default_workers"]


def _run_chunk(fn: Callable[[Any], Any], chunk: Sequence[Any]) -> list[Any]:
    return [fn(item) for item in chunk]


def default_workers() -> int:
    """Number of worker processes to use by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def _resolve(executor, n_items: int, min_parallel: int):
    """(executor to use, whether this call owns it and must shut it down)."""
    if executor == "serial":
        return None, False
    if executor is None:
        workers = default_workers()
        if workers > 1 and n_items >= min_parallel:
            return concurrent.futures.ProcessPoolExecutor(workers), True
        return None, False
    if not isinstance(executor, concurrent.futures.Executor):
        raise TypeError(
            "executor must be None (automatic), 'serial' or a concurrent.futures.Executor, "
            f"got {type(executor).__name__}"
        )
    return executor, False


def map_ordered(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    executor: concurrent.futures.Executor | str | None = None,
    progress: bool = False,
    desc: str | None = None,
    chunks_per_worker: int = 16,
    min_parallel: int = 32,
) -> list[Any]:
    """``[fn(item) for item in items]``, optionally on an executor, with a progress bar.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function of one item when a process or dask
        executor is used.
    items : iterable
    executor : concurrent.futures.Executor, "serial" or None
        Where to run: an executor (processes, threads, dask's ``Client.get_executor()``),
        ``"serial"`` for this process, or None (automatic): a process pool over all
        cores for ``min_parallel`` items or more, else serial.
    progress : bool
        Show a tqdm progress bar (items done).
    desc : str, optional
        Label of the progress bar.
    chunks_per_worker : int
        Items are sent in about ``chunks_per_worker * workers`` chunks: enough that the
        workers finish together (1000 items on 2 workers: 32 chunks of 32 items),
        few enough that their scheduling is negligible.
    min_parallel : int
        Fewest items for which ``executor=None`` starts a process pool.

    Returns
    -------
    list
        The results in the order of ``items``; the same on every executor.

    Examples
    --------
    >>> map_ordered(abs, [-1, 2, -3])
    [1, 2, 3]
    """
    items = list(items)
    executor, owned = _resolve(executor, len(items), min_parallel)
    bar = tqdm(total=len(items), desc=desc, disable=not progress, leave=False)
    try:
        if executor is None:
            results = []
            for item in items:
                results.append(fn(item))
                bar.update(1)
            return results
        workers = getattr(executor, "_max_workers", None) or default_workers()
        size = max(1, -(-len(items) // (chunks_per_worker * workers)))
        chunks = [items[i : i + size] for i in range(0, len(items), size)]
        futures = {executor.submit(_run_chunk, fn, chunk): i for i, chunk in enumerate(chunks)}
        done: list[list[Any] | None] = [None] * len(chunks)
        for future in concurrent.futures.as_completed(futures):
            done[futures[future]] = future.result()
            bar.update(len(done[futures[future]]))
        return [result for chunk in done for result in chunk]
    finally:
        bar.close()
        if owned:
            executor.shutdown()
