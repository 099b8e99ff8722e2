"""Compiled copies of a kernel with its sizes fixed: the fast paths of common sizes.

robustid's kernels take their sizes (order, inputs) at run time, so one compilation
serves every structure. For a few common sizes a copy of the same Python function is
compiled with the sizes as compile-time constants (a module global the kernel reads,
``()`` in the generic kernel) and its small helpers inlined, so that the compiler
unrolls the loops over the state; the arithmetic is the same, in the same order, so
the results are bit for bit those of the generic kernel. Each copy is compiled once per
machine and cached on disk like the generic kernel (``robustid._warmup`` compiles it at
install), never per structure.
"""

from __future__ import annotations

import types

import numba

__all__ = ["fixed_sizes"]


def fixed_sizes(kernel, name: str, sizes: dict, inline: tuple[str, ...] = (), **options):
    """A compiled copy of the dispatcher ``kernel`` with the globals ``sizes`` replaced.

    Parameters
    ----------
    kernel : numba dispatcher
        The generic kernel; its Python function is copied (same code, new globals).
    name : str
        Name of the copy (also the name of its cache file).
    sizes : dict
        Globals of the kernel to replace, ``{"_SIZES": (3, 1)}``.
    inline : tuple of str
        Names of compiled helpers the kernel calls that the copy inlines.
    **options
        Options of ``numba.njit`` (``cache=True`` unless given).

    Returns
    -------
    numba dispatcher

    Examples
    --------
    >>> import numba
    >>> _N = 0
    >>> @numba.njit
    ... def total(x):
    ...     n = _N if _N else x.shape[0]
    ...     s = 0.0
    ...     for i in range(n):
    ...         s += x[i]
    ...     return s
    >>> import numpy as np
    >>> first_two = fixed_sizes(total, "total_2", {"_N": 2}, cache=False)
    >>> float(total(np.arange(5.0))), float(first_two(np.arange(5.0)))
    (10.0, 1.0)
    """
    function = kernel.py_func
    scope = {**function.__globals__, **sizes}
    for helper in inline:
        scope[helper] = numba.njit(inline="always")(scope[helper].py_func)
    copy = types.FunctionType(function.__code__, scope, name, function.__defaults__)
    copy.__qualname__ = name
    copy.__doc__ = function.__doc__
    return numba.njit(**{"cache": True, **options})(copy)
