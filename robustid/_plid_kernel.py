"""The compiled robust PLID recursion, specialised to each model order.

The compiled twin of :meth:`robustid.plid.RobustPLID.update` /
:meth:`~robustid.plid.RobustPLID.predict` (ALGORITHMS.md §4, "The whole robust step, split
form"; T 125–138 with §3, T 33–73), one sample at a time over whole sequences.

Two things make it fast:

* ``F_k`` is never formed: its shift block J and the scaled identity blocks z̃ I, u I
  (identity on θ) act as row operations from the left and column operations from the
  right, and only the blocks of ``P`` that change are computed, so ``F̃ P F̃ᵀ`` costs
  O((3n)²) instead of O((3n)³).
* :func:`plid_filter_kernel` compiles one kernel per order ``n``, with ``n`` a compile-time
  constant: the short loops over ``3n`` entries are unrolled and vectorised (about 1.7x
  faster than loops whose length is known only at run time). Each order is compiled on
  first use and cached on disk (numba keys the cache by the closure's ``n``).
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from ._kernels import psd_floor, psi_weight_kernel
from .online import DIVERGED

__all__ = ["plid_filter_kernel"]

_LOG_2PI = math.log(2.0 * math.pi)

# indices into the ``last`` output of the kernel
LAST_S, LAST_SCALE, LAST_NU, LAST_NU_CLEAN, LAST_W, LAST_Z_CLEAN, LAST_LOGLIK, LAST_MAHAL = range(8)
# indices into its ``counts``; COUNT_REASON indexes robustid.divergence.REASONS (0: none)
COUNT_MISSING, COUNT_RESETS, COUNT_SAMPLES, COUNT_REJECTED, COUNT_REASON = range(5)

# The helpers below take the order ``n`` first and are inlined (numba IR) into the
# per-order kernel, where ``n`` is a constant.


@numba.njit(cache=True, error_model="numpy", inline="always")
def _update(n, z, x, P, R, code, params, PHt, last):
    """Measurement update in place (T 125–135); returns True for a missing ``z``."""
    d = 3 * n
    for i in range(d):
        PHt[i] = P[i, n - 1]
    S = max(PHt[n - 1], 0.0) + R
    scale = math.sqrt(S)
    prediction = x[n - 1]
    nu = z - prediction
    r = nu / scale
    missing = not math.isfinite(r)  # NaN / ±inf z, or an overflowing innovation
    if missing:
        nu, nu_clean, w = 0.0, 0.0, 0.0
        last[LAST_LOGLIK] = -0.5 * (_LOG_2PI + math.log(S))
    else:
        psi_r, w = psi_weight_kernel(code, params, r)
        nu_clean = scale * psi_r
        last[LAST_LOGLIK] = -0.5 * (_LOG_2PI + math.log(S) + r * r)
    gain = nu_clean / S
    w_S = w / S
    for i in range(d):  # x + K ν̃, P - w K (P Hᵀ)ᵀ with K = P Hᵀ / S
        x[i] = x[i] + PHt[i] * gain
        c_i = w_S * PHt[i]
        for j in range(d):
            P[i, j] = P[i, j] - c_i * PHt[j]
    psd_floor(P)
    last[LAST_S] = S
    last[LAST_SCALE] = scale
    last[LAST_NU] = nu
    last[LAST_NU_CLEAN] = nu_clean
    last[LAST_W] = w
    last[LAST_Z_CLEAN] = prediction + nu_clean
    last[LAST_MAHAL] = abs(nu) / scale
    return missing


@numba.njit(cache=True, error_model="numpy", inline="always")
def _predict(n, u, x, P, PHt, last, Q, Q_theta, R, R_u, fading, stochastic, correction, work):
    """Time update in place (spec §4 split form); returns the divergence reason code.

    With ``F̃ = F(z̃, u) + corr [θa; 0; 0] H`` and ``T = (F̃ P)[:n]`` (``work[:n]``; row
    ``i`` is ``P[i-1] + z̃ P[n+i] + u P[2n+i] + corr θa_i P[n-1]``), the new prior is
    ``[T F̃ᵀ[:, :n], T[:, n:]; ·, P_θθ]`` plus ``Q_s`` and the terms of ``C`` (spec §4),
    symmetrised pairwise (as the reference symmetrises ``F̃ P F̃ᵀ``, so that a ``P`` set
    by hand need not be symmetric); ``work[n]`` holds ``(F̃ P Hᵀ)[:n]`` and
    ``work[n + 1:2n + 1]`` the blocks ``T F̃ᵀ[:, :n]`` and the symmetrised ``T[:, n:]``.
    ``x`` and ``P`` are advanced; the code is 0 when the new prior is finite and bounded,
    else 1 (non-finite) or 2 (exploding), and the caller re-initialises. The options
    enter as coefficients (``0`` switches a term off exactly).
    """
    d = 3 * n
    S, w, z = last[LAST_S], last[LAST_W], last[LAST_Z_CLEAN]
    rho = w if correction else 1.0
    corr = 1.0 - w if correction else 0.0  # F̃ = F + corr [θa; 0; 0] H
    c_r = -rho * R if stochastic else 0.0  # C = c_r [θa; 0; 0]
    q_a = rho * rho * R if stochastic else 0.0
    q_b = R_u if stochastic else 0.0
    w_S = w / S  # one division per step instead of one per covariance entry
    T, fph, B = work[:n], work[n], work[n + 1 : 2 * n + 1]
    for i in range(n):  # T = (F̃ P)[:n] and (F̃ P Hᵀ)[:n], P Hᵀ from before the update
        c_i = corr * x[n + i]
        for j in range(d):
            v = z * P[n + i, j] + u * P[2 * n + i, j] + c_i * P[n - 1, j]
            T[i, j] = v + P[i - 1, j] if i > 0 else v
        v = z * PHt[n + i] + u * PHt[2 * n + i] + c_i * PHt[n - 1]
        fph[i] = v + PHt[i - 1] if i > 0 else v
    for i in range(n):  # B = T F̃ᵀ[:, :n]: the same operations on the columns of T
        for j in range(n):
            v = z * T[i, n + j] + u * T[i, 2 * n + j] + (corr * x[n + j]) * T[i, n - 1]
            B[i, j] = v + T[i, j - 1] if j > 0 else v
    # the plant block: B + Q_s - (w/S)(F̃PHᵀ Cᵀ + C HPF̃ᵀ + C Cᵀ), reading P_θθ (still old)
    for i in range(n):
        ca_i = c_r * x[n + i]
        for j in range(i, n):
            ca_j = c_r * x[n + j]
            ta = x[n + i] * x[n + j] * q_a + x[2 * n + i] * x[2 * n + j] * q_b
            s_ij = ta + P[n + i, n + j] * q_a + P[2 * n + i, 2 * n + j] * q_b + Q[i, j]
            s_ji = ta + P[n + j, n + i] * q_a + P[2 * n + j, 2 * n + i] * q_b + Q[j, i]
            c = w_S * (fph[i] * ca_j + fph[j] * ca_i + ca_i * ca_j)
            v = 0.5 * ((B[i, j] + s_ij) + (B[j, i] + s_ji)) - c
            P[i, j] = v
            P[j, i] = v
    # the plant–parameter blocks: ½(T[:, n:] + ((P F̃ᵀ)[n:, :n])ᵀ) - (w/S) C (P Hᵀ)ᵀ; the
    # average (which equals T[:, n:] for a symmetric P) is formed in B[:, n:] before any
    # entry of P[n:, :n] is overwritten
    for i in range(n):
        c_i = corr * x[n + i]
        for j in range(n, d):
            v = z * P[j, n + i] + u * P[j, 2 * n + i] + c_i * P[j, n - 1]
            B[i, j] = 0.5 * (T[i, j] + (v + P[j, i - 1] if i > 0 else v))
    for i in range(n):
        ca_i = w_S * (c_r * x[n + i])
        for j in range(n, d):
            v = B[i, j] - PHt[j] * ca_i
            P[i, j] = v
            P[j, i] = v
    # the parameter block: (P_θθ + Q_θ) / λ
    for i in range(n, d):
        for j in range(i, d):
            v = 0.5 * ((P[i, j] + Q_theta[i - n, j - n]) + (P[j, i] + Q_theta[j - n, i - n]))
            if fading != 1.0:
                v /= fading
            P[i, j] = v
            P[j, i] = v
    psd_floor(P)
    # the state: x ← F x + C ν̃ / S with the uncorrected F (backwards: x[i-1] is unchanged)
    gain = last[LAST_NU_CLEAN] / S
    for i in range(n - 1, -1, -1):
        v = z * x[n + i] + u * x[2 * n + i] + (c_r * x[n + i]) * gain
        x[i] = v + x[i - 1] if i > 0 else v
    sane = True  # one comparison per entry: False for NaN, ±inf and |v| >= 1e100
    for i in range(d):
        sane &= abs(x[i]) < DIVERGED
        for j in range(d):
            sane &= abs(P[i, j]) < DIVERGED
    if sane:
        return 0
    for i in range(d):
        if not math.isfinite(x[i]):
            return 1
        for j in range(d):
            if not math.isfinite(P[i, j]):
                return 1
    return 2


@numba.njit(cache=True, inline="always")
def _reinitialise(n, x, P, x0, P0, level):
    """Divergence guard: plant state of ``x0``, ``P0``; ``θ`` kept when finite and bounded.

    Unless ``level`` is NaN (after persistent rejection: the last measurement),
    ``x_n = level``.
    """
    d = 3 * n
    sane = True
    for i in range(n, d):
        sane &= abs(x[i]) < DIVERGED  # False for NaN
    for i in range(d):
        if i < n or not sane:
            x[i] = x0[i]
    if not math.isnan(level):
        x[n - 1] = level
    _copy(d, P, P0)


@numba.njit(cache=True, inline="always")
def _copy(d, dst, src):
    """``dst[:d, :d] = src`` by loops: a slice assignment compiles a costly shape check."""
    for i in range(d):
        for j in range(d):
            dst[i, j] = src[i, j]


@numba.njit(cache=True, inline="always")
def _record(d, means, covs, k, x, P):
    """``means[k] = x``, ``covs[k] = P`` for records with a non-zero first dimension."""
    if means.shape[0] > 0:
        for i in range(d):
            means[k, i] = x[i]
    if covs.shape[0] > 0:
        _copy(d, covs[k], P)


@functools.cache
def plid_filter_kernel(order: int):
    """The compiled robust PLID of order ``order``: ``update(zs[k])`` then ``predict(us[k])``.

    Returns a numba function ``kernel(zs, us, x, P, ...)`` (arguments below) in which the
    order is a compile-time constant; it is compiled on its first call and cached on disk.
    ``x`` (3n,) and ``P`` (3n, 3n) are advanced in place. A record array with a zero first
    dimension is not written, so memory does not grow with ``N`` when none is kept.

    Parameters
    ----------
    order : int
        The model order ``n``; the kernel's arrays have ``3n`` states.

    Returns
    -------
    callable
        ``kernel(zs, us, x, P, x0, P0, Q, Q_theta, R, R_u, fading, stochastic, correction,
        code, params, means, covs, means_p, covs_p, scalars, x_post, P_post, PHt, last,
        counts, max_rejections, start) -> int`` with

        zs, us : ndarray (N,)
            Measurements (non-finite: missing, ``w = 0``) and inputs.
        x, P : ndarray (3n,), (3n, 3n)
            Current prior, overwritten with the final prior.
        x0, P0 : ndarray (3n,), (3n, 3n)
            Divergence guard: the prior is re-initialised from them (plant state, ``P``;
            ``θ`` too when not finite and bounded) when it is non-finite, leaves
            ``|.| < 1e100`` or after ``max_rejections`` consecutive rejections.
        Q, Q_theta : ndarray (n, n), (2n, 2n)
            State and parameter noise covariances.
        R, R_u, fading : float
            Measurement and input noise variances, fading factor λ.
        stochastic, correction : bool
            Hopkins' bias compensation (spec §3); the open-loop correction (spec §4).
        code, params : int, tuple of 4 floats
            The ψ of :func:`robustid._kernels.psi_weight_kernel`.
        means, covs : ndarray (N, 3n), (N, 3n, 3n) or zero-length
            Posteriors ``x[k|k]``, ``P[k|k]``.
        means_p, covs_p : ndarray (N, 3n), (N, 3n, 3n) or zero-length
            Priors ``x[k+1|k]``, ``P[k+1|k]``.
        scalars : ndarray (4, N) or (4, 0)
            Rows ``w_k``, ``scale_k``, ``ν_k``, ``z̃_k``.
        x_post, P_post, PHt : ndarray (3n,), (3n, 3n), (3n,)
            Outputs: last posterior and last prior ``P Hᵀ``.
        last : ndarray (8,)
            Output: last update's ``S, scale, ν, ν̃, w, z̃, log-likelihood, |ν|/scale``.
        counts : ndarray (5,) int64
            ``[n_missing, n_resets, n_samples, current run of rejections, reason]``,
            updated in place; ``reason`` (index into :data:`robustid.divergence.REASONS`) is set
            on a re-initialisation and 0 otherwise.
        max_rejections : int
            Consecutive rejected (``w = 0``) non-missing samples that trigger a
            re-initialisation; 0: never.
        start : int
            First sample to process.

        It returns the next sample to process: ``N`` when done, or the sample after a
        re-initialisation (the kernel stops there, so that the caller can record it).

    Examples
    --------
    >>> import numpy as np
    >>> x, P, Q = np.zeros(3), 10.0 * np.eye(3), np.zeros((1, 1))
    >>> last, counts = np.zeros(8), np.zeros(5, dtype=np.int64)
    >>> none2, none3 = np.zeros((0, 3)), np.zeros((0, 3, 3))
    >>> plid_filter_kernel(1)(np.array([1.0, np.nan]), np.ones(2), x, P, x.copy(), P.copy(),
    ...     Q, np.zeros((2, 2)), 1.0, 0.0, 1.0, True, True, 0, (0.0, 0.0, 0.0, 0.0),
    ...     none2, none3, none2, none3, np.zeros((4, 0)), np.zeros(3), np.zeros((3, 3)),
    ...     np.zeros(3), last, counts, 50, 0)
    2
    >>> int(counts[0])
    1
    """
    n, d = order, 3 * order  # constants of the closure below

    @numba.njit(cache=True, error_model="numpy")
    def kernel(
        zs,
        us,
        x,
        P,
        x0,
        P0,
        Q,
        Q_theta,
        R,
        R_u,
        fading,
        stochastic,
        correction,
        code,
        params,
        means,
        covs,
        means_p,
        covs_p,
        scalars,
        x_post,
        P_post,
        PHt,
        last,
        counts,
        max_rejections,
        start,
    ):
        N = zs.shape[0]
        work = np.empty((2 * n + 1, d))
        counts[COUNT_REASON] = 0
        for k in range(start, N):
            counts[COUNT_SAMPLES] += 1
            if _update(n, zs[k], x, P, R, code, params, PHt, last):
                counts[COUNT_MISSING] += 1
            elif last[LAST_W] == 0.0:
                counts[COUNT_REJECTED] += 1
            else:
                counts[COUNT_REJECTED] = 0
            _record(d, means, covs, k, x, P)
            if scalars.shape[1] > 0:
                scalars[0, k] = last[LAST_W]
                scalars[1, k] = last[LAST_SCALE]
                scalars[2, k] = last[LAST_NU]
                scalars[3, k] = last[LAST_Z_CLEAN]
            if k == N - 1:
                _record(d, x_post.reshape(1, d), P_post.reshape(1, d, d), 0, x, P)
            reason = _predict(
                n, us[k], x, P, PHt, last, Q, Q_theta, R, R_u, fading, stochastic, correction, work
            )
            if reason == 0 and max_rejections > 0 and counts[COUNT_REJECTED] >= max_rejections:
                reason = 3
            if reason != 0:
                _reinitialise(n, x, P, x0, P0, zs[k] if reason == 3 else math.nan)
                counts[COUNT_RESETS] += 1
                counts[COUNT_REJECTED] = 0
                counts[COUNT_REASON] = reason
            _record(d, means_p, covs_p, k, x, P)
            if reason != 0:
                return k + 1
        return N

    return kernel
