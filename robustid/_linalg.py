"""One home for the linear-algebra helpers and tolerances shared by several modules.

``GRAM_RCOND`` is the reciprocal condition number below which a Gram matrix is not solved
by its normal equations (the FAST-LTS subsets of :mod:`robustid.robust.offline.lts`, the 2SLS
of :mod:`robustid.robust.offline.start`); :func:`cholesky_lower` and
:func:`inverse_from_cholesky` are the compiled Cholesky factorisation and inverse of a
small symmetric positive definite matrix (the LTS kernels, the compiled update of
:class:`robustid.RobustKalmanFilter`), plain loops that compile fast and match LAPACK's
up to rounding.
"""

from __future__ import annotations

import math

from ._jit import helper, kernel

__all__ = ["GRAM_RCOND", "cholesky_lower", "inverse_from_cholesky", "norm1"]

#: Gram matrices of condition number above ``1 / GRAM_RCOND`` (their factors above 10⁴)
#: are not solved by the normal equations but by SVD-based least squares.
GRAM_RCOND = 1e-8


@kernel()
def cholesky_lower(a, low):
    """Lower Cholesky factor of ``a`` into ``low``; False if a pivot is not positive.

    Only the lower triangle of ``low`` is written (start from zeros for a full ``L``).

    Examples
    --------
    >>> import numpy as np
    >>> low = np.zeros((2, 2))
    >>> bool(cholesky_lower(np.array([[4.0, 2.0], [2.0, 5.0]]), low)), low.tolist()
    (True, [[2.0, 0.0], [1.0, 2.0]])
    """
    p = a.shape[0]
    for j in range(p):
        for i in range(j, p):
            acc = a[i, j]
            for t in range(j):
                acc -= low[i, t] * low[j, t]
            if i == j:
                if not acc > 0.0:
                    return False
                low[j, j] = math.sqrt(acc)
            else:
                low[i, j] = acc / low[j, j]
    return True


@helper()
def inverse_from_cholesky(low, li, inv):
    """``(L Lᵀ)⁻¹ = L⁻ᵀ L⁻¹`` into ``inv`` (``L⁻¹`` into ``li``); False if not finite."""
    p = low.shape[0]
    for j in range(p):
        li[j, j] = 1.0 / low[j, j]
        for i in range(j + 1, p):
            acc = 0.0
            for t in range(j, i):
                acc -= low[i, t] * li[t, j]
            li[i, j] = acc / low[i, i]
    for i in range(p):
        for j in range(i + 1):
            acc = 0.0
            for t in range(i, p):
                acc += li[t, i] * li[t, j]
            inv[i, j] = inv[j, i] = acc
    return math.isfinite(norm1(inv))


@helper()
def norm1(a):
    """Largest absolute column sum of a symmetric ``a`` (NaN propagates)."""
    best = 0.0
    for j in range(a.shape[0]):
        col = 0.0
        for i in range(a.shape[0]):
            col += abs(a[i, j])
        if not col <= best:
            best = col
    return best
