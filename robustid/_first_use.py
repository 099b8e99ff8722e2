"""A line on stderr when robustid's numba kernels are being compiled (first use only).

numba compiles a kernel on its first call and caches the machine code on disk (next to the
source when that directory is writable, else in the user's cache directory), so only the
first call of a new installation waits, for several seconds. That wait is announced: a
listener of numba's ``numba:compile`` event prints one line to stderr when a robustid
kernel starts compiling (the first time in a process; at once, since a thread woken
later may not run soon on a busy machine). Loading a kernel from the cache triggers no
compile event and prints nothing.
"""

from __future__ import annotations

import sys

from numba.core import event

__all__ = ["NOTICE"]

NOTICE = (
    "robustid: compiling its numba kernels on first use (this takes a while and happens "
    "once: later runs load them from the cache)"
)


class _CompileNotice(event.Listener):
    """Prints :data:`NOTICE` when the first robustid kernel starts compiling."""

    def __init__(self) -> None:
        self.printed = False

    def on_start(self, ev: event.Event) -> None:
        if self.printed:
            return
        py_func = getattr(ev.data.get("dispatcher"), "py_func", None)
        if getattr(py_func, "__module__", "").startswith("robustid."):
            self.printed = True
            print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


_LISTENER = _CompileNotice()
event.register("numba:compile", _LISTENER)
