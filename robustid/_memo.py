"""Small memories of functions of a record, keyed by the record's content.

One :func:`robustid.identify` asks several of its stages for the same property of the
same record (the lagged rank of an input, the scale floor of the output); a function
decorated with :func:`by_content` computes it once and returns the value remembered for
an array of the same bytes.
"""

from __future__ import annotations

import functools
import hashlib
import threading
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

__all__ = ["by_content"]


def by_content(kept: int) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Decorator: ``function(v, *extra)`` remembered for the last ``kept`` keys
    ``(digest of v's bytes, v.shape, *extra)``, ``v`` passed on as a contiguous float array
    and ``extra`` hashable. Equal bytes are equal floats, so a remembered value is the one
    the function would return; the memory is shared by threads (``identify_many`` may run
    in a thread pool). The wrapper's ``memory`` is the dict of remembered values.

    Examples
    --------
    >>> @by_content(kept=2)
    ... def total(v, scale):
    ...     return scale * float(v.sum())
    >>> total([1.0, 2.0], 10), total(np.array([1.0, 2.0]), 10), len(total.memory)
    (30.0, 30.0, 1)
    """

    def decorate(function):
        memory: dict[Hashable, Any] = {}
        lock = threading.Lock()

        @functools.wraps(function)
        def wrapper(v, *extra):
            v = np.ascontiguousarray(v, dtype=float)
            key = (hashlib.blake2b(v.tobytes(), digest_size=16).digest(), v.shape, *extra)
            with lock:
                if key in memory:
                    return memory[key]
            value = function(v, *extra)
            with lock:
                if len(memory) >= kept:
                    memory.pop(next(iter(memory)))
                memory[key] = value
            return value

        wrapper.memory = memory
        wrapper.kept = kept
        return wrapper

    return decorate
