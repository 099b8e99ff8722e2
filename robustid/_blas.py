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

_controller = None


def one_blas_thread(function):
    """Decorator: ``function`` runs with the loaded BLAS libraries limited to one thread.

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
        global _controller
        if _controller is None:  # after numpy's and scipy's BLAS are loaded
            import scipy.linalg  # noqa: F401
            from threadpoolctl import ThreadpoolController

            _controller = ThreadpoolController()
        with _controller.limit(limits=1, user_api="blas"):
            return function(*args, **kwargs)

    return wrapper
