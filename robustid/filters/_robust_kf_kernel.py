"""The compiled Masreliez–Martin update of :class:`~robustid.RobustKalmanFilter`, one
measurement at a time (:mod:`robustid.filters.robust_kf`'s module docstring gives the
arithmetic; ``RobustKalmanFilter._robust_step`` / ``_wolf_step`` are its readable form).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .._linalg import cholesky_lower, inverse_from_cholesky
from ..robust._kernels import psi_weight_kernel


@kernel(error_model="python")
def _robust_update_kernel(x, P, z, H, R, code, params, wolf):
    """The Masreliez–Martin update of the module docstring, compiled, for one measurement.

    With ``L`` the lower Cholesky factor of ``S = H P Hᵀ + R``, ``G = L⁻¹ H P`` and
    ``r = L⁻¹ y``: ``SI = L⁻ᵀ L⁻¹``, ``K = P Hᵀ SI``, ``K L = Gᵀ``, so
    ``x⁺ = x + Gᵀ ψ(r)`` and ``P⁺ = sym(P) − Gᵀ W G``, symmetric by construction.
    ``wolf``: WoLF-IMQ's update instead (``params[0] = c``, :meth:`RobustKalmanFilter._wolf_step`).

    Returns ``(status, x, P, y, S, SI, K, w)``; status 1: the innovation is not finite
    (a missing measurement), 2: ``S`` (or WoLF's ``R``) is not positive definite or its
    inverse not finite (left to numpy).
    """
    n, m = x.shape[0], z.shape[0]
    y = np.empty(m)
    for i in range(m):
        acc = z[i]
        for j in range(n):
            acc -= H[i, j] * x[j]
        y[i] = acc
    PHT = np.empty((n, m))
    for a in range(n):
        for i in range(m):
            acc = 0.0
            for j in range(n):
                acc += P[a, j] * H[i, j]
            PHT[a, i] = acc
    HPH, S = np.empty((m, m)), np.empty((m, m))
    for i in range(m):
        for k in range(m):
            acc = 0.0
            for j in range(n):
                acc += H[i, j] * PHT[j, k]
            HPH[i, k] = acc
            S[i, k] = acc + R[i, k]
    dummy = (np.empty(n), np.empty((n, n)), np.empty((m, m)), np.empty((n, m)), np.empty(m))
    for i in range(m):
        if not math.isfinite(y[i]):
            return 1, dummy[0], dummy[1], y, S, dummy[2], dummy[3], dummy[4]
    L, Li, SI = np.zeros((m, m)), np.zeros((m, m)), np.empty((m, m))  # Li = L⁻¹, lower
    if not (cholesky_lower(S, L) and inverse_from_cholesky(L, Li, SI)):
        return 2, dummy[0], dummy[1], y, S, dummy[2], dummy[3], dummy[4]
    K = np.empty((n, m))
    for a in range(n):
        for k in range(m):
            acc = 0.0
            for i in range(m):
                acc += PHT[a, i] * SI[i, k]
            K[a, k] = acc
    if wolf:
        status, x_new, P_new, w = _wolf_kernel_update(x, P, y, PHT, HPH, R, params[0])
        if status:
            return 2, dummy[0], dummy[1], y, S, dummy[2], dummy[3], dummy[4]
        return 0, x_new, P_new, y, S, SI, K, w
    G = np.empty((m, n))  # L⁻¹ H P = (P Hᵀ L⁻ᵀ)ᵀ
    for i in range(m):
        for a in range(n):
            acc = 0.0
            for k in range(i + 1):
                acc += Li[i, k] * PHT[a, k]
            G[i, a] = acc
    psi_r = np.empty(m)
    w = np.empty(m)
    for i in range(m):
        r = 0.0
        for k in range(i + 1):
            r += Li[i, k] * y[k]
        p, wi = psi_weight_kernel(code, params, r)
        if not math.isfinite(p):
            p, wi = 0.0, 0.0
        psi_r[i] = p
        w[i] = min(wi, 1.0) if wi > 0.0 else 0.0  # no -0.0 from ψ(r) = 0 at r < 0
    x_new = np.empty(n)
    for a in range(n):
        acc = x[a]
        for i in range(m):
            acc += G[i, a] * psi_r[i]
        x_new[a] = acc
    P_new = np.empty((n, n))
    for a in range(n):
        for b in range(a, n):
            acc = 0.0
            for i in range(m):
                acc += w[i] * G[i, a] * G[i, b]
            v = 0.5 * (P[a, b] + P[b, a]) - acc
            P_new[a, b] = v
            P_new[b, a] = v
    return 0, x_new, P_new, y, S, SI, K, w


@kernel(error_model="python")
def _wolf_kernel_update(x, P, y, PHT, HPH, R, c):
    """WoLF-IMQ's ``(status, x⁺, P⁺, w)`` from the innovation moments (see ``_wolf_step``).

    ``w² = c² / (c² + |L_R⁻¹ y|²)``, ``K_w = w² P Hᵀ (w² H P Hᵀ + R)⁻¹``,
    ``x⁺ = x + K_w y``, ``P⁺ = sym(P) − K_w H P`` (symmetrised); status 1 when ``R`` or
    ``w² H P Hᵀ + R`` is not positive definite.
    """
    n, m = x.shape[0], y.shape[0]
    fail = (1, np.empty(n), np.empty((n, n)), np.empty(m))
    LR = np.zeros((m, m))
    if not cholesky_lower(R, LR):
        return fail
    r, d2 = np.empty(m), 0.0
    for i in range(m):
        acc = y[i]
        for k in range(i):
            acc -= LR[i, k] * r[k]
        r[i] = acc / LR[i, i]
        d2 += r[i] * r[i]
    w2 = c * c / (c * c + d2) if math.isfinite(d2) else 0.0
    Sw = np.empty((m, m))
    for i in range(m):
        for k in range(m):
            Sw[i, k] = w2 * HPH[i, k] + R[i, k]
    L, Li, Swi = np.zeros((m, m)), np.zeros((m, m)), np.empty((m, m))
    if not (cholesky_lower(Sw, L) and inverse_from_cholesky(L, Li, Swi)):
        return fail
    Kw = np.empty((n, m))
    for a in range(n):
        for k in range(m):
            acc = 0.0
            for i in range(m):
                acc += PHT[a, i] * Swi[i, k]
            Kw[a, k] = w2 * acc
    x_new = np.empty(n)
    for a in range(n):
        acc = x[a]
        for i in range(m):
            acc += Kw[a, i] * y[i]
        x_new[a] = acc
    P_new = np.empty((n, n))
    for a in range(n):
        for b in range(a, n):
            acc = 0.0
            for i in range(m):
                acc += Kw[a, i] * PHT[b, i]
            v = 0.5 * (P[a, b] + P[b, a]) - acc
            P_new[a, b] = v
            P_new[b, a] = v
    return 0, x_new, P_new, np.full(m, w2)
