"""The numba decorators of robustid's compiled kernels.

numba builds two wrappers around every function it compiles: one that CPython calls
(unboxing the arguments, boxing the result) and one for C callbacks (``cfunc``). Each is
optimised and turned into machine code with its function, and again inside every kernel
that links it. robustid never takes a kernel's address, so :func:`kernel` (called from
Python) builds the CPython wrapper only, and :func:`helper` (called from other kernels
only) neither: less code on the first call (:mod:`benchmarks.cold_start`), the same
machine code for the function itself. Both use numpy's error model unless told otherwise:
a division by zero gives ``inf`` / NaN instead of raising ``ZeroDivisionError``, so no
test and exception path is compiled into every division (the kernels divide only by
quantities they have checked, or by constants; the results are the same bits). Both
cache on disk.

Both return a :class:`KernelDispatcher`: numba's dispatcher (kernels call each other
compiled, as before), whose call from Python asks :mod:`robustid._first_use` whether the
compiled form is ready; until it is (a new installation, while the kernels compile in a
background process), the call runs the kernel's Python source instead
(:meth:`KernelDispatcher.python_form`: a numpy form of the same operations where the
scalar loops would be slow in Python).

Examples
--------
>>> from robustid.likelihood._kernel import _a_times, filter_pass
>>> filter_pass.targetoptions["no_cfunc_wrapper"], "no_cpython_wrapper" in filter_pass.targetoptions
(True, False)
>>> _a_times.targetoptions["no_cpython_wrapper"]
True
>>> isinstance(filter_pass, KernelDispatcher)
True
"""

from __future__ import annotations

from numba.core.registry import CPUDispatcher

from . import _first_use

__all__ = ["KernelDispatcher", "kernel", "helper"]


class KernelDispatcher(CPUDispatcher):
    """numba's CPU dispatcher with a call from Python that may run the Python source.

    Kernels calling it are compiled against it as against any numba dispatcher; only its
    call from Python differs: compiled once :data:`robustid._first_use.STATE` says the
    compiled kernels are ready, else as :func:`robustid._first_use.call` decides (the
    Python source while they compile in the background). A helper (no CPython wrapper)
    called from Python always runs its Python source.
    """

    def __call__(self, *args, **kwargs):
        if _first_use.STATE.compiled and self._from_python:
            return CPUDispatcher.__call__(self, *args, **kwargs)
        return _first_use.call(self, args, kwargs)

    @property
    def _from_python(self) -> bool:
        """Whether numba built the CPython wrapper (callable compiled from Python)."""
        return not self.targetoptions.get("no_cpython_wrapper", False)

    #: what runs instead of the numba source while the kernel is not compiled (``None``:
    #: the numba source itself, interpreted); set by :meth:`python_form`
    python_source = None

    def python_form(self, function):
        """Decorator: ``function`` (numpy, the same operations in the same order, so the
        same bits; ``tests/test_first_use.py`` compares them) runs instead of the numba
        source while the kernel is not compiled, where the source's scalar loops would be
        slow in Python."""
        self.python_source = function
        return function

    def call_compiled(self, *args, **kwargs):
        """The compiled call (numba's), compiling first if nothing is cached."""
        return CPUDispatcher.__call__(self, *args, **kwargs)


def kernel(**options):
    """``numba.njit(cache=True, error_model="numpy", **options)`` without the C-callback
    wrapper, as a :class:`KernelDispatcher`."""
    targetoptions = {"nopython": True, "boundscheck": None, "no_cfunc_wrapper": True,
                     "error_model": "numpy", **options}

    def decorate(function):
        dispatcher = KernelDispatcher(py_func=function, locals={}, targetoptions=targetoptions)
        dispatcher.enable_caching()
        return dispatcher

    return decorate


def helper(**options):
    """:func:`kernel` without the CPython wrapper either: callable from kernels only."""
    return kernel(no_cpython_wrapper=True, **options)
