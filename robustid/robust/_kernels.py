"""Compiled pieces shared by the recursive estimators: the built-in ψ and the PSD floor.

numba, compiled lazily on first call and cached; the PLID recursion itself is in
:mod:`robustid.online._plid_kernel`, the RLS one in :mod:`robustid.online._rls_kernel`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import helper, kernel

# --- psi ---
# Scalar ψ of the built-in family, the compiled twin of robustid.robust.psi (theory page, "The ψ
# functions", T 136–138).  One generic function: the code is a run-time integer, declared
# by each norm's registration in robustid.robust.psi (``register(..., code=PSI_HUBER)``), and
# ``params`` come from robustid.robust.psi.as_kernel_spec:
PSI_IDENTITY = 0  # least squares, params unused
PSI_HUBER = 1  # (b, -, -, -)
PSI_HAMPEL_TANH = 2  # (p, r, c, d), ψ = c tanh(d (r - |x|)) on p <= |x| <= r
PSI_HARD_REJECTION = 3  # (b, -, -, -)
PSI_IMQ = 4  # (c, -, -, -), ψ = c x / hypot(c, x)


@kernel(error_model="python")  # Python's error model: ψ(r) / r at r = 0 raises
def psi_weight_kernel(code, params, r):
    """``(ψ(r), w)`` with ``w = ψ(r) / r`` (1 at ``r = 0``) for the built-in ψ ``code``.

    Parameters
    ----------
    code : int
        0 identity, 1 Huber, 2 HampelTanh, 3 hard rejection, 4 IMQ.
    params : tuple of 4 floats
        As returned by :func:`robustid.robust.psi.as_kernel_spec`.
    r : float
        Normalised innovation; NaN gives ``(nan, nan)``.

    Returns
    -------
    (float, float)

    Examples
    --------
    >>> psi_weight_kernel(1, (1.4, 0.0, 0.0, 0.0), 2.8)
    (1.4, 0.5)
    """
    if math.isnan(r):
        return math.nan, math.nan
    a = abs(r)
    if code == PSI_IDENTITY:
        return r, 1.0
    if code == PSI_HUBER:
        if a <= params[0]:
            return r, 1.0
        psi = math.copysign(params[0], r)
    elif code == PSI_HAMPEL_TANH:
        if a < params[0]:
            return r, 1.0
        # min(..., p): ψ decreases from ψ(p) = p on this branch (keeps w <= 1 exactly)
        psi = math.copysign(
            min(params[2] * math.tanh(params[3] * max(params[1] - a, 0.0)), params[0]), r
        )
    elif code == PSI_HARD_REJECTION:
        if a <= params[0]:
            return r, 1.0
        psi = 0.0
    elif code == PSI_IMQ:
        if a == 0.0:
            return r, 1.0
        # the same operations as robustid.robust.psi.IMQ.psi: |ψ| <= min(|r|, c) exactly
        c = params[0]
        psi = c if math.isinf(a) else min(c * (a / math.hypot(c, a)), a)
        psi = math.copysign(psi, r)
    else:
        raise ValueError("psi_weight_kernel: unknown psi code (expected 0, 1, 2, 3 or 4)")
    return psi, psi / r


# --- covariance ---
# P is kept symmetric positive semi-definite by both the Python path and the kernels.


@helper()
def _jacobi_eigh(A, V):
    """Cyclic Jacobi eigen-decomposition of a symmetric ``A`` in place.

    On return ``A`` is diagonal (the eigenvalues) and ``A_in = V diag(A) Vᵀ``. Plain loops
    compile in a fraction of the time of LAPACK's ``eigh`` binding, and ``P`` is small.
    """
    d = A.shape[0]
    for i in range(d):
        for j in range(d):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(100):
        off, total = 0.0, 0.0
        for p in range(d):
            for q in range(d):
                total += A[p, q] * A[p, q]
                if p != q:
                    off += A[p, q] * A[p, q]
        if off <= 1e-32 * total:
            return
        for p in range(d - 1):
            for q in range(p + 1, d):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(d):  # A ← A J
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(d):  # A ← Jᵀ A
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(d):  # V ← V J
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq


@kernel(inline="always", error_model="python")
def psd_floor(P):
    """Project ``P`` in place onto the PSD cone when a diagonal entry is negative.

    ``P`` (finite, symmetric) is replaced by ``V max(Λ, 0) Vᵀ`` from its eigen-decomposition
    only if some ``P[i, i] < 0`` (a certain sign of lost definiteness, cheap to test); the
    rebuilt diagonal is a sum of non-negative terms, so it is ``>= 0`` exactly. Returns
    True when ``P`` was changed. Used by both the Python path and the kernel.

    Examples
    --------
    >>> import numpy as np
    >>> P = np.array([[1.0, 0.0], [0.0, -1e-12]])
    >>> bool(psd_floor(P)), float(P[1, 1])
    (True, 0.0)
    """
    bad = False
    for i in range(P.shape[0]):
        bad |= P[i, i] < 0.0
    return _project_psd(P) if bad else False  # the common case: d comparisons per call


@helper()
def _project_psd(P):
    """The projection of :func:`psd_floor`; False (``P`` unchanged) when not finite."""
    d = P.shape[0]
    for i in range(d):
        for j in range(d):
            if not math.isfinite(P[i, j]):
                return False
    A, V = np.empty((d, d)), np.empty((d, d))
    for i in range(d):
        for j in range(d):
            A[i, j] = 0.5 * (P[i, j] + P[j, i])
    _jacobi_eigh(A, V)
    for i in range(d):
        for j in range(i, d):
            v = 0.0
            for k in range(d):
                if A[k, k] > 0.0:
                    v += (V[i, k] * A[k, k]) * V[j, k]
            P[i, j] = v
            P[j, i] = v
    return True
