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
cache on disk; importing this module registers the first-use notice
(:mod:`robustid._first_use`).

Examples
--------
>>> from robustid.likelihood._kernel import _a_times, filter_pass
>>> filter_pass.targetoptions["no_cfunc_wrapper"], "no_cpython_wrapper" in filter_pass.targetoptions
(True, False)
>>> _a_times.targetoptions["no_cpython_wrapper"]
True
"""

from __future__ import annotations

import numba

from . import _first_use  # noqa: F401  (announces the first compilation)

__all__ = ["kernel", "helper"]


def kernel(**options):
    """``numba.njit(cache=True, error_model="numpy", **options)`` without the C-callback
    wrapper."""
    return numba.njit(cache=True, no_cfunc_wrapper=True, **{"error_model": "numpy", **options})


def helper(**options):
    """:func:`kernel` without the CPython wrapper either: callable from kernels only."""
    return kernel(no_cpython_wrapper=True, **options)
