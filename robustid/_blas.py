"""One BLAS thread for robustid's own linear algebra.

robustid's matrices are tall and thin (thousands of rows, a few dozen columns): a
multi-threaded BLAS splits such a product or SVD across threads that mostly wait for
each other, and on a machine whose other cores are busy the spinning threads cost more
CPU time than the whole fit (measured: ``identify`` on 2000 clean samples took 2.4×
its single-threaded CPU time with OpenBLAS's default threads on 2 loaded cores).
:func:`one_blas_thread` runs a function with the BLAS libraries limited to one thread
(threadpoolctl); the caller's setting is restored afterwards.
"""

from __future__ import annotations

import functools
import threading

_controller = None
_depth = 0  # nested calls inside the limit
_limiter = None


def _enter() -> bool:
    """Set the limit at the outermost call of the main thread; True if this call counts."""
    global _controller, _depth, _limiter
    if threading.current_thread() is not threading.main_thread():
        return False
    if _depth == 0:
        if _controller is None:  # after numpy's and scipy's BLAS are loaded
            import scipy.linalg  # noqa: F401
            from threadpoolctl import ThreadpoolController

            _controller = ThreadpoolController()
        _limiter = _controller.limit(limits=1, user_api="blas")
    _depth += 1
    return True


def _exit() -> None:
    global _depth, _limiter
    _depth -= 1
    if _depth == 0:
        _limiter.restore_original_limits()
        _limiter = None


def one_blas_thread(function):
    """Decorator: ``function`` runs with the loaded BLAS libraries limited to one thread.

    The limit is process-wide (BLAS has one thread setting), so it is set only in the main
    thread, by the outermost call (``identify`` → ``refine`` nest), and the caller's
    setting restored when it returns; calls from other threads (``identify_many`` on a
    thread pool) run with the BLAS threads as they are, since a setting changed and
    restored by concurrent threads can be left behind. Process pools run in each
    worker's main thread.

    Examples
    --------
    >>> import numpy as np
    >>> @one_blas_thread
    ... def gram(x):
    ...     return x.T @ x
    >>> gram(np.ones((500, 2))).tolist()
    [[500.0, 500.0], [500.0, 500.0]]
    """

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        if not _enter():
            return function(*args, **kwargs)
        try:
            return function(*args, **kwargs)
        finally:
            _exit()

    return wrapper
