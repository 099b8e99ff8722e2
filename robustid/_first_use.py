"""What happens the first time robustid's numba kernels are needed.

numba compiles a kernel at its first call and caches the machine code on disk (next to the
source when that directory is writable, else in the user's cache directory), so only the
first call of a new installation (or after a new numba, Python, processor or robustid)
meets the compiler: about twenty CPU seconds for the kernels of one
:func:`robustid.identify` (``benchmarks/cold_start.py``). ``pip install .`` compiles them
at build time (:mod:`robustid._warmup`); where that did not happen, the environment
variable ``ROBUSTID_KERNELS`` says what a first call does:

``auto`` (the default)
    The first call of a kernel that is not compiled yet starts one background process
    that compiles the kernels of a first session into numba's cache and then leaves a
    marker there (:func:`robustid._warmup.compile_kernels`).
    Until the marker is there, calls run the kernels' Python source (:func:`interpreted`:
    the same code, every kernel it calls interpreted too, so the same results; bit for bit
    on the paths the tests check). One line on stderr (:data:`BACKGROUND_NOTICE`) says so.
    A call on more than :data:`INTERPRET_LIMIT` samples waits for the compiled kernels
    instead (interpreted, it alone would take about as long as the compilation). Once
    the marker is there, every kernel runs compiled, loaded from the
    cache. Several processes share one background compilation (a lock file next to the
    marker); where there is no ``fcntl`` (Windows) or the cache directory is not
    writable, ``auto`` is ``compiled``.
``compiled``
    numba's own behaviour: a kernel compiles at its first call, announced by one line on
    stderr (:data:`NOTICE`). The test suite runs so.
``interpreted``
    The kernels never compile (a debugging aid: robustid alone as under
    ``NUMBA_DISABLE_JIT``).

See :ref:`developer-compile-time` in the developer page.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import subprocess
import sys
import threading
import time
import types

import numpy as np
from numba.core import event
from numba.core.caching import FunctionCache

try:
    import fcntl
except ImportError:  # pragma: no cover  (Windows: no background compilation)
    fcntl = None

__all__ = ["NOTICE", "BACKGROUND_NOTICE", "INTERPRET_LIMIT", "MODES", "STATE", "call",
           "interpreted", "wait"]

NOTICE = (
    "robustid: compiling its numba kernels on first use (this takes a while and happens "
    "once: later runs load them from the cache)"
)
BACKGROUND_NOTICE = (
    "robustid: compiling its numba kernels in a background process (this happens once); "
    "until they are ready, calls run the kernels' Python source"
)

#: the values of ``ROBUSTID_KERNELS``
MODES = ("auto", "compiled", "interpreted")

#: a kernel call on longer arrays (more samples) than this waits for the compiled kernels
#: instead of running interpreted: interpreted, the C-steps of the robust start take about
#: 0.3 ms per sample and call, and the PLID pass 0.25 ms, so such a call takes seconds
INTERPRET_LIMIT = 10_000

#: how often a waiting process looks whether the background compilation has ended (s),
#: and how long it waits at most before it compiles what it needs itself
_POLL, _PATIENCE = 0.05, 600.0


class _State:
    """The process's view: ``compiled`` once the compiled kernels are to be called."""

    def __init__(self) -> None:
        self.compiled = False
        self.process: subprocess.Popen | None = None
        self.announced = False
        self.lock = threading.Lock()
        self._paths: tuple[pathlib.Path, pathlib.Path, pathlib.Path] | None = None

    def paths(self) -> tuple[pathlib.Path, pathlib.Path, pathlib.Path]:
        """``(marker, lock, failed)`` in numba's cache directory for this file,
        named by :func:`_digest` (a changed robustid, numba, Python or processor has other
        names, so a stale marker is never read)."""
        if self._paths is None:
            directory = pathlib.Path(FunctionCache(_anchor)._cache_path)
            stem = directory / f"robustid-kernels-{_digest()}"
            self._paths = (stem.with_suffix(".compiled"), stem.with_suffix(".lock"),
                           stem.with_suffix(".failed"))
        return self._paths


#: the state of this process
STATE = _State()


def _anchor() -> None:
    """Never called: numba's cache directory for this file is where the marker and the
    lock live (numba picks the same kind of location, in the package or in the user's
    cache, for every file of the package)."""


def mode() -> str:
    """``ROBUSTID_KERNELS``, checked against :data:`MODES`."""
    value = os.environ.get("ROBUSTID_KERNELS", "auto")
    if value not in MODES:
        raise ValueError(f"ROBUSTID_KERNELS: expected one of {', '.join(MODES)}, got {value!r}")
    return value


def call(dispatcher, args: tuple, kwargs: dict):
    """Run ``dispatcher`` (a :class:`robustid._jit.KernelDispatcher`) on ``args`` as the
    mode and the background compilation allow: compiled, or its Python source."""
    if dispatcher._from_python and _use_compiled(dispatcher, args):
        return dispatcher.call_compiled(*args, **kwargs)
    function = interpreted(dispatcher)
    if dispatcher.targetoptions.get("error_model") == "numpy":
        with np.errstate(all="ignore"):  # numpy's error model: inf / NaN, no warning
            return function(*args, **kwargs)
    return function(*args, **kwargs)


def _use_compiled(dispatcher, args: tuple) -> bool:
    kind = mode()
    if kind == "interpreted":
        return False
    if dispatcher.overloads:  # compiled or loaded in this process already
        return True
    if kind == "compiled" or fcntl is None or _ready():
        STATE.compiled = True
        return True
    if not _compiling():
        STATE.compiled = True  # the background compilation failed or cannot start
        return True
    if _samples(args) > INTERPRET_LIMIT:
        wait()
        return True
    if not STATE.announced:
        STATE.announced = True
        print(BACKGROUND_NOTICE, file=sys.stderr, flush=True)
    return False


def _ready() -> bool:
    try:
        return STATE.paths()[0].exists()
    except (AttributeError, OSError):  # no cache directory numba could write to
        return True


def _compiling() -> bool:
    """Whether a background compilation runs (started here if none ran yet)."""
    marker, lock, failed = STATE.paths()
    with STATE.lock:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return True  # another process compiles
        try:
            if STATE.process is not None or failed.exists() or marker.exists():
                return False  # ran (or failed) already: load the kernels, or compile them here
            STATE.process = _start(fd, failed)
            return STATE.process is not None
        finally:
            os.close(fd)  # the background process holds the lock from here


def _start(fd: int, failed: pathlib.Path) -> subprocess.Popen | None:
    """The background process: it inherits the locked ``fd`` and keeps it until it ends.

    The process started here forks at once and ends: the compiling process is its child,
    adopted by init when it ends, so this process has nothing to wait for (no zombie, no
    "subprocess still running" at exit) and the compilation outlives it if it ends first.
    """
    root = str(pathlib.Path(__file__).resolve().parent.parent)
    code = (f"import os, sys; os.fork() and os._exit(0); sys.path.insert(0, {root!r}); "
            f"from robustid._warmup import background; background({fd})")
    env = {**os.environ, "ROBUSTID_KERNELS": "compiled"}
    try:
        with open(failed.with_suffix(".log"), "wb") as log:
            process = subprocess.Popen([sys.executable, "-c", code], pass_fds=(fd,), env=env,
                                       stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                       start_new_session=True)
        process.wait(timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return process if process.returncode == 0 else None


def wait() -> None:
    """Wait until the compiled kernels are ready (the marker) or no background
    compilation runs (at most ``_PATIENCE`` seconds); the compiled kernels are called from
    then on (loaded from the cache, or compiled here if the compilation failed)."""
    marker, lock, _ = STATE.paths()
    if fcntl is not None and lock.exists():
        with open(lock, "rb") as handle:
            deadline = time.monotonic() + _PATIENCE
            while time.monotonic() < deadline and not marker.exists():
                try:  # free once the compiling process has ended
                    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    time.sleep(_POLL)
    STATE.compiled = True


def _samples(args: tuple) -> int:
    """The longest first dimension of the arrays in ``args`` (and in the tuples among
    them): the number of samples a kernel runs over."""
    longest = 0
    for value in args:
        if isinstance(value, np.ndarray) and value.ndim:
            longest = max(longest, value.shape[0])
        elif isinstance(value, tuple):
            longest = max(longest, _samples(value))
    return longest


_INTERPRETED: dict[int, types.FunctionType] = {}
_NAMESPACES: dict[int, dict] = {}


def interpreted(function) -> types.FunctionType:
    """The Python source of a kernel (its numpy form if it has one,
    :meth:`robustid._jit.KernelDispatcher.python_form`, else its numba source) with every
    numba dispatcher it reads from its module's globals replaced by that dispatcher's
    interpreted form, so that it runs without compiling anything.

    Examples
    --------
    >>> from robustid._linalg import cholesky_lower
    >>> import numpy as np
    >>> low = np.zeros((2, 2))
    >>> bool(interpreted(cholesky_lower)(np.array([[4.0, 2.0], [2.0, 5.0]]), low))
    True
    >>> low.tolist()
    [[2.0, 0.0], [1.0, 2.0]]
    """
    source = (getattr(function, "python_source", None) or getattr(function, "py_func", None)
              or function)
    found = _INTERPRETED.get(id(source))
    if found is None:
        found = types.FunctionType(source.__code__, _namespace(source.__globals__),
                                   source.__name__, source.__defaults__, source.__closure__)
        found.__kwdefaults__ = source.__kwdefaults__
        _INTERPRETED[id(source)] = found
    return found


def _namespace(globals_: dict) -> dict:
    from numba.core.dispatcher import Dispatcher

    namespace = _NAMESPACES.get(id(globals_))
    if namespace is None:
        namespace = _NAMESPACES[id(globals_)] = dict(globals_)
        for name, value in globals_.items():
            if isinstance(value, Dispatcher):
                namespace[name] = interpreted(value)
    return namespace


def _digest() -> str:
    """The source of every module of the package, numba's and Python's versions and the
    processor numba compiles for."""
    import numba
    from numba.core.registry import cpu_target

    hasher = hashlib.sha1()
    machine = repr(cpu_target.target_context.codegen().magic_tuple())
    for part in (numba.__version__, sys.version, machine):
        hasher.update(part.encode())
    package = pathlib.Path(__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        hasher.update(str(path.relative_to(package)).encode())
        hasher.update(path.read_bytes())
    return hasher.hexdigest()[:16]


class _CompileNotice(event.Listener):
    """Prints :data:`NOTICE` when the first robustid kernel starts compiling in this
    process (at once: a thread woken later may not run soon on a busy machine); loading
    a kernel from the cache triggers no compile event and prints nothing."""

    def __init__(self) -> None:
        self.printed = False

    def on_start(self, ev: event.Event) -> None:
        if self.printed or (mode() != "compiled" and not STATE.compiled):
            return
        py_func = getattr(ev.data.get("dispatcher"), "py_func", None)
        if getattr(py_func, "__module__", "").startswith("robustid."):
            self.printed = True
            print(NOTICE, file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        pass


_LISTENER = _CompileNotice()
event.register("numba:compile", _LISTENER)
