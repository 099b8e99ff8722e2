"""A line on stderr when robustid's numba kernels are being compiled (first use only).

numba compiles a kernel on its first call and caches the machine code on disk (next to the
source when that directory is writable, else in the user's cache directory), so only the
first call of a new installation waits. That wait is announced: a listener of numba's
``numba:compile`` event starts a timer when a robustid kernel starts compiling, and if
compilation is still under way after :data:`NOTICE_AFTER` seconds, one line goes to
stderr (once per process). Loading a kernel from the cache triggers no compile event and
prints nothing.
"""

from __future__ import annotations

import sys
import threading

from numba.core import event

__all__ = ["NOTICE", "NOTICE_AFTER"]

#: seconds of compilation after which the notice is printed
NOTICE_AFTER = 0.3
NOTICE = (
    "robustid: compiling its numba kernels on first use; this happens once, later runs "
    "load them from the cache"
)


class _CompileNotice(event.Listener):
    """Counts the robustid kernels being compiled and prints :data:`NOTICE` once."""

    def __init__(self) -> None:
        self.active = 0  # robustid compilations under way (nested ones included)
        self.timer: threading.Timer | None = None
        self.printed = False
        self.lock = threading.Lock()

    @staticmethod
    def _ours(ev: event.Event) -> bool:
        py_func = getattr(ev.data.get("dispatcher"), "py_func", None)
        return getattr(py_func, "__module__", "").startswith("robustid.")

    def on_start(self, ev: event.Event) -> None:
        if self.printed or not self._ours(ev):
            return
        with self.lock:
            self.active += 1
            if self.timer is None:
                self.timer = threading.Timer(NOTICE_AFTER, self._fire)
                self.timer.daemon = True
                self.timer.start()

    def on_end(self, ev: event.Event) -> None:
        if self.printed or not self._ours(ev):
            return
        with self.lock:
            self.active -= 1

    def _fire(self) -> None:
        with self.lock:
            self.timer = None  # a later compilation re-arms it
            if self.active > 0 and not self.printed:
                self.printed = True
                print(NOTICE, file=sys.stderr, flush=True)


_LISTENER = _CompileNotice()
event.register("numba:compile", _LISTENER)
