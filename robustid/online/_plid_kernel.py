"""The compiled robust PLID recursion, one kernel for every model structure.

The compiled twin of :meth:`robustid.online.plid.RobustPLID.update` /
:meth:`~robustid.online.plid.RobustPLID.predict` (:ref:`theory-robust-step`, "The whole
robust step, split form"; T 125–138 with §3, T 33–73; the general model of §8), one sample
at a time over whole sequences.

The kernel is a function of records, not of a filter object::

    kernel(config: KernelConfig, state: KernelState, data: KernelData,
           records: KernelRecords) -> KernelState

:class:`KernelConfig` holds what does not change while the filter runs, :class:`KernelState`
everything that does (its arrays are advanced in place, its scalars come back in the
returned record), :class:`KernelData` the measurements and inputs, :class:`KernelRecords`
the optional per-sample output (arrays with a zero first dimension are not written).
:meth:`robustid.RobustPLID._kernel_state` and ``_load_kernel_state`` are the only places
that translate between a filter and these records.

``F_k`` is never formed: its shift block J and the scaled identity blocks z̃ I, ũ_j I
(identity on θ, and the offset column ``e_1``) act as row operations from the left and
column operations from the right, and only the blocks of ``P`` that change are computed,
so ``F̃ P F̃ᵀ`` costs O(dim_x²) instead of O(dim_x³).

The structure is run-time data: the order ``n`` is the size of ``KernelConfig.Q``, the
number of inputs ``m`` the width of ``KernelData.us``, the input delays are
``KernelConfig.lags``, the direct feedthroughs (``nk_j = 0``, :ref:`theory-every-plant`)
``KernelConfig.feed_pos`` / ``feed_in`` (the constant ``b0_j`` at ``x[feed_pos]``; the
time-varying ``H_k = e_n + Σ u_j[k] e_(feed_pos)``, empty arrays for none), and the offset
the one entry of ``x`` beyond ``n (2 + m) + m0``. :func:`plid_kernel`
is therefore compiled once (on its first call, then loaded from numba's disk cache) and a
new order, number of inputs, delay, feedthrough or offset costs no compilation. The loops
over the blocks of the state are written with block offsets computed at run time
(``(2 + q) n`` for input ``q``, ``feed_pos`` for the ``b0_j``), not with a fixed layout, so
that further blocks (more outputs) extend them without making the kernel per-structure
again. Without a feedthrough its loops run zero times and ``H_k = e_n``: the rows
``H P`` and ``P Hᵀ`` are the copies of row and column ``n - 1`` that the step read before.
"""

from __future__ import annotations

import hashlib
import math
import pathlib
import types
from typing import NamedTuple

import numpy as np

from .._jit import helper, kernel
from ..model import esr
from ..robust import _kernels
from ..robust._kernels import psd_floor, psi_weight_kernel
from .divergence import DIVERGED, EXPLODING, NON_FINITE, REJECTING

#: numba checks a cached kernel against its own source file only, but the ψ and the PSD
#: floor it calls come from ``_kernels.py``: their digest is part of the kernel's name, so
#: that a changed ``_kernels.py`` compiles afresh instead of loading a stale copy
KERNELS_DIGEST = hashlib.sha1(pathlib.Path(_kernels.__file__).read_bytes()).hexdigest()[:12]

__all__ = ["KernelConfig", "KernelState", "KernelData", "KernelRecords", "plid_kernel"]

_LOG_2PI = math.log(2.0 * math.pi)


class KernelConfig(NamedTuple):
    """The constant inputs of the kernel (``d = dim_x``, ``nt = n_theta``); ``Q`` sets ``n``."""

    x0: np.ndarray  #: (d,) divergence guard: the plant state (and θ if not sane) of a reset
    P0: np.ndarray  #: (d, d) the covariance of a reset
    Q: np.ndarray  #: (n, n) state noise
    Q_theta: np.ndarray  #: (nt, nt) parameter random walk
    R: float  #: measurement noise variance
    R_u: float  #: input noise variance
    fading: float  #: λ
    stochastic: bool  #: Hopkins' bias compensation (theory page, "The stochastic PLID")
    correction: bool  #: the open-loop correction (theory page, "the open-loop correction")
    code: int  #: ψ code of robustid.robust._kernels.psi_weight_kernel
    params: tuple  #: its 4 float parameters
    max_rejections: int  #: consecutive rejections that trigger a reset; 0: never
    lags: np.ndarray  #: (m,) int64, ``max(nk_j - 1, 0)``
    feed_pos: np.ndarray  #: (m0,) int64, positions of ``b0_j`` in ``x`` (direct feedthrough)
    feed_in: np.ndarray  #: (m0,) int64, the inputs ``j`` they belong to (``nk_j = 0``)


class KernelState(NamedTuple):
    """Everything the recursion carries from one sample to the next."""

    x: np.ndarray  #: (d,) prior ŝ[k+1|k]
    P: np.ndarray  #: (d, d) its covariance
    PHt: np.ndarray  #: (d,) P Hᵀ of the last update's prior
    x_post: np.ndarray  #: (d,) last posterior
    P_post: np.ndarray  #: (d, d)
    u_buf: np.ndarray  #: (L, m) u[k-1] … u[k-L], most recent first; NaN: no input yet
    u_reg: np.ndarray  #: (m,) the last delayed regressor ũ
    S: float  #: last innovation variance
    scale: float  #: √S
    nu: float  #: last innovation ν
    nu_clean: float  #: ν̃
    weight: float  #: w
    z_clean: float  #: z̃
    log_likelihood: float
    mahalanobis: float  #: |ν| / scale
    z_last: float  #: the raw measurement of the last update
    n_missing: int
    n_resets: int
    n_samples: int
    n_rejected: int  #: current run of rejected non-missing samples
    reason: int  #: robustid.online.divergence code of the reset that stopped the kernel; 0: none


class KernelData(NamedTuple):
    """The sequences: ``zs`` (N,) (non-finite: missing) and ``us`` (N, m) (raw inputs; its
    width sets ``m``)."""

    zs: np.ndarray
    us: np.ndarray


class KernelRecords(NamedTuple):
    """Per-sample output, each with first dimension ``N`` or 0 (not kept)."""

    means: np.ndarray  #: (N, d) posteriors x[k|k]
    covs: np.ndarray  #: (N, d, d) P[k|k]
    means_p: np.ndarray  #: (N, d) priors x[k+1|k]
    covs_p: np.ndarray  #: (N, d, d) P[k+1|k]
    scalars: np.ndarray  #: (N, 4) columns w_k, scale_k, ν_k, z̃_k


# The helpers below take the sizes first. The large ones (_update, _predict) are ordinary
# compiled functions: forcing them inline (numba IR) costs compile time and gained no
# speed with run-time sizes (benchmarks/cold_start.py, bench_plid.py); only the fast path
# of fixed sizes (_fast_path) inlines them, where the sizes become constants the compiler
# unrolls. The small ones called every sample
# (_record, _copy, _regressor, _divergence_code) are inlined: as calls they cost about a
# third of a step in argument passing and reference counts.


@helper()
def _update(n, d, z, x, P, R, code, params, PHt, fpos, fin, us, k):
    """Measurement update in place (T 125–135), before the PSD floor.

    ``H_k = e_n + Σ_q us[k, fin[q]] e_(fpos[q])`` (a direct feedthrough, none for empty
    ``fpos``). Returns ``(missing, S, scale, ν, ν̃, w, z̃, log-likelihood, |ν| / scale)``.
    """
    for i in range(d):
        PHt[i] = P[i, n - 1]
    prediction = x[n - 1]
    for q in range(fpos.shape[0]):
        u_q, p = us[k, fin[q]], fpos[q]
        prediction = prediction + u_q * x[p]
        for i in range(d):
            PHt[i] = PHt[i] + u_q * P[i, p]
    hph = PHt[n - 1]
    for q in range(fpos.shape[0]):
        hph = hph + us[k, fin[q]] * PHt[fpos[q]]
    S = max(hph, 0.0) + R
    scale = math.sqrt(S)
    nu = z - prediction
    r = nu / scale
    missing = not math.isfinite(r)  # NaN / ±inf z, or an overflowing innovation
    if missing:
        nu, nu_clean, w = 0.0, 0.0, 0.0
        loglik = -0.5 * (_LOG_2PI + math.log(S))
    else:
        psi_r, w = psi_weight_kernel(code, params, r)
        nu_clean = scale * psi_r
        loglik = -0.5 * (_LOG_2PI + math.log(S) + r * r)
    gain = nu_clean / S
    w_S = w / S
    for i in range(d):  # x + K ν̃, P - w K (P Hᵀ)ᵀ with K = P Hᵀ / S
        x[i] = x[i] + PHt[i] * gain
        c_i = w_S * PHt[i]
        for j in range(d):
            P[i, j] = P[i, j] - c_i * PHt[j]
    return missing, S, scale, nu, nu_clean, w, prediction + nu_clean, loglik, abs(nu) / scale


@helper()
def _predict(n, m, off, u, x, P, PHt, S, w, z, nu_clean, c, work, us, k):
    """Time update in place (:ref:`theory-robust-step`, :ref:`theory-real-plant`), before the
    PSD floor and the divergence check.

    ``u`` (m,) are the delayed regressors ``ũ[k]``, ``z`` the cleaned
    ``z̃``, ``c`` the :class:`KernelConfig`. With ``F̃ = F(z̃, ũ) + corr [θa; 0; …] H`` and
    ``T = (F̃ P)[:n]`` (``work[:n]``; row ``i`` is ``P[i-1] + z̃ P[n+i] + Σ_j ũ_j P[b_j+i]
    (+ P[d-1] for i = 0 with an offset) + corr θa_i P[n-1]``), the new prior is
    ``[T F̃ᵀ[:, :n], T[:, n:]; ·, P_θθ]`` plus ``Q_s`` and the terms of ``C`` (:eq:`robust-step`),
    symmetrised pairwise (as the reference symmetrises ``F̃ P F̃ᵀ``, so that a ``P`` set
    by hand need not be symmetric); ``work[n]`` holds ``(F̃ P Hᵀ)[:n]`` and
    ``work[n + 1:2n + 1]`` the blocks ``T F̃ᵀ[:, :n]`` and the symmetrised ``T[:, n:]``.
    ``x`` and ``P`` are advanced. The options enter as coefficients (``0`` switches a term
    off exactly). With a direct feedthrough ``H_k = e_n + Σ_q us[k, feed_in[q]]
    e_(feed_pos[q])``; its products with ``P`` are ``work[2n + 1]`` (``H P``) and
    ``work[2n + 2]`` (``P Hᵀ``), which are the row and column ``n - 1`` of ``P`` without one.
    """
    fpos, fin = c.feed_pos, c.feed_in
    nf = fpos.shape[0]
    d = n * (2 + m) + nf + off
    R = c.R
    rho = w if c.correction else 1.0
    corr = 1.0 - w if c.correction else 0.0  # F̃ = F + corr [θa; 0; …] H
    c_r = -rho * R if c.stochastic else 0.0  # C = c_r [θa; 0; …]
    q_a = rho * rho * R if c.stochastic else 0.0
    q_b = c.R_u if c.stochastic else 0.0
    Q, Q_theta, fading = c.Q, c.Q_theta, c.fading
    w_S = w / S  # one division per step instead of one per covariance entry
    T, fph, B = work[:n], work[n], work[n + 1 : 2 * n + 1]
    hrow, hcol = work[2 * n + 1], work[2 * n + 2]  # H P and P Hᵀ (posterior P)
    for j in range(d):
        hrow[j] = P[n - 1, j]
        hcol[j] = P[j, n - 1]
    hpht = PHt[n - 1]  # H (P Hᵀ) with the prior's P Hᵀ
    for q in range(nf):
        u_q, p = us[k, fin[q]], fpos[q]
        for j in range(d):
            hrow[j] = hrow[j] + u_q * P[p, j]
            hcol[j] = hcol[j] + u_q * P[j, p]
        hpht = hpht + u_q * PHt[p]
    # Each product is accumulated term by term in the reference's order, one term over a
    # whole contiguous row at a time (loops the compiler vectorises, whatever n and m are).
    for i in range(n):  # T = (F̃ P)[:n] and (F̃ P Hᵀ)[:n], P Hᵀ from before the update
        c_i = corr * x[n + i]
        for j in range(d):
            T[i, j] = z * P[n + i, j]
        for q in range(m):
            u_q, r = u[q], (2 + q) * n + i
            for j in range(d):
                T[i, j] = T[i, j] + u_q * P[r, j]
        for j in range(d):
            T[i, j] = T[i, j] + c_i * hrow[j]
        if off and i == 0:
            for j in range(d):
                T[i, j] = T[i, j] + P[d - 1, j]
        if i > 0:
            for j in range(d):
                T[i, j] = T[i, j] + P[i - 1, j]
        v = z * PHt[n + i]
        for q in range(m):
            v = v + u[q] * PHt[(2 + q) * n + i]
        v = v + c_i * hpht
        if off and i == 0:
            v = v + PHt[d - 1]
        fph[i] = v + PHt[i - 1] if i > 0 else v
    for i in range(n):  # B = T F̃ᵀ[:, :n]: the same operations on the columns of T
        th = T[i, n - 1]  # (T Hᵀ)_i
        for q in range(nf):
            th = th + us[k, fin[q]] * T[i, fpos[q]]
        for j in range(n):
            B[i, j] = z * T[i, n + j]
        for q in range(m):
            u_q, b = u[q], (2 + q) * n
            for j in range(n):
                B[i, j] = B[i, j] + u_q * T[i, b + j]
        for j in range(n):
            B[i, j] = B[i, j] + (corr * x[n + j]) * th
        if off:
            B[i, 0] = B[i, 0] + T[i, d - 1]
        for j in range(1, n):
            B[i, j] = B[i, j] + T[i, j - 1]
    # the plant block: B + Q_s - (w/S)(F̃PHᵀ Cᵀ + C HPF̃ᵀ + C Cᵀ), reading P_θθ (still old)
    for i in range(n):
        ca_i = c_r * x[n + i]
        for j in range(i, n):
            ca_j = c_r * x[n + j]
            ta = x[n + i] * x[n + j] * q_a
            for q in range(m):
                ta = ta + x[(2 + q) * n + i] * x[(2 + q) * n + j] * q_b
            s_ij = ta + P[n + i, n + j] * q_a
            s_ji = ta + P[n + j, n + i] * q_a
            for q in range(m):
                b = (2 + q) * n
                s_ij = s_ij + P[b + i, b + j] * q_b
                s_ji = s_ji + P[b + j, b + i] * q_b
            s_ij = s_ij + Q[i, j]
            s_ji = s_ji + Q[j, i]
            cc = w_S * (fph[i] * ca_j + fph[j] * ca_i + ca_i * ca_j)
            v = 0.5 * ((B[i, j] + s_ij) + (B[j, i] + s_ji)) - cc
            P[i, j] = v
            P[j, i] = v
    # the plant–parameter blocks: ½(T[:, n:] + ((P F̃ᵀ)[n:, :n])ᵀ) - (w/S) C (P Hᵀ)ᵀ; the
    # average (which equals T[:, n:] for a symmetric P) is formed in B[:, n:] before any
    # entry of P[n:, :n] is overwritten
    for i in range(n):
        c_i = corr * x[n + i]
        for j in range(n, d):
            v = z * P[j, n + i]
            for q in range(m):
                v = v + u[q] * P[j, (2 + q) * n + i]
            v = v + c_i * hcol[j]
            if off and i == 0:
                v = v + P[j, d - 1]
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
    # the state: x ← F x + C ν̃ / S with the uncorrected F (backwards: x[i-1] is unchanged)
    gain = nu_clean / S
    for i in range(n - 1, -1, -1):
        v = z * x[n + i]
        for q in range(m):
            v = v + u[q] * x[(2 + q) * n + i]
        if off and i == 0:
            v = v + x[d - 1]
        v = v + (c_r * x[n + i]) * gain
        x[i] = v + x[i - 1] if i > 0 else v


@helper(inline="always", error_model="python")
def _divergence_code(d, x, P):
    """0 when the prior ``(x, P)`` is finite and bounded, else NON_FINITE or EXPLODING."""
    sane = True  # one comparison per entry: False for NaN, ±inf and |v| >= 1e100
    for i in range(d):
        sane &= abs(x[i]) < DIVERGED
        for j in range(d):
            sane &= abs(P[i, j]) < DIVERGED
    if sane:
        return 0
    for i in range(d):
        if not math.isfinite(x[i]):
            return NON_FINITE
        for j in range(d):
            if not math.isfinite(P[i, j]):
                return NON_FINITE
    return EXPLODING


@helper()
def _reinitialise(n, d, x, P, x0, P0, level):
    """Divergence guard: plant state of ``x0``, ``P0``; ``θ`` kept when finite and bounded.

    Unless ``level`` is NaN (after persistent rejection: the last measurement),
    ``x_n = level``.
    """
    sane = True
    for i in range(n, d):
        sane &= abs(x[i]) < DIVERGED  # False for NaN
    for i in range(d):
        if i < n or not sane:
            x[i] = x0[i]
    if not math.isnan(level):
        x[n - 1] = level
    _copy(d, P, P0)


@helper(inline="always", error_model="python")
def _copy(d, dst, src):
    """``dst[:d, :d] = src`` by loops: a slice assignment compiles a costly shape check."""
    for i in range(d):
        for j in range(d):
            dst[i, j] = src[i, j]


@helper(inline="always", error_model="python")
def _record(d, means, covs, k, x, P):
    """``means[k] = x``, ``covs[k] = P`` for records with a non-zero first dimension."""
    if means.shape[0] > 0:
        for i in range(d):
            means[k, i] = x[i]
    if covs.shape[0] > 0:
        _copy(d, covs[k], P)


@helper(inline="always", error_model="python")
def _regressor(us, u_buf, lag, k, j):
    """``ũ_j[k] = u_j[k - lag]``, from the buffer of earlier calls where ``k < lag``."""
    if lag == 0:
        return us[k, j]
    if k >= lag:
        return us[k - lag, j]
    return u_buf[lag - 1 - k, j]


@helper()
def _shift_inputs(u_buf, us, count):
    """Advance the input buffer by the first ``count`` rows of ``us``."""
    for i in range(u_buf.shape[0] - 1, -1, -1):  # backwards: row i - count is still old
        src = count - 1 - i
        for j in range(u_buf.shape[1]):
            u_buf[i, j] = us[src, j] if src >= 0 else u_buf[i - count, j]


def plid_kernel(config, state, data, records):
    """The compiled robust PLID, any structure: ``update(zs[k])`` then ``predict(us[k])``.

    One numba function for every structure (the sizes are read from the arrays, see the
    module docstring), compiled on its first call and cached on disk. The arrays of
    ``state`` are advanced in place and its scalars returned in a new record. The kernel
    stops after a re-initialisation by the divergence guard (``reason`` of the returned
    state non-zero; ``n_samples`` tells how far it got), so that the caller can record
    the event and call it again on the rest.

    Parameters
    ----------
    config : KernelConfig
        ``Q`` (n, n) sets the order ``n``; ``dim_x = d = n (2 + m) + m0 + offset`` with
        ``m0`` the length of ``feed_pos``.
    state : KernelState
        ``x`` (d,): an entry beyond ``n (2 + m) + m0`` is the offset ``θc`` (entering the
        first state).
    data : KernelData
        ``us`` (N, m) sets the number of inputs ``m``.
    records : KernelRecords

    Returns
    -------
    KernelState

    Examples
    --------
    >>> import numpy as np
    >>> d = 3
    >>> config = KernelConfig(np.zeros(d), 10.0 * np.eye(d), np.zeros((1, 1)),
    ...     np.zeros((2, 2)), 1.0, 0.0, 1.0, True, True, 0, (0.0,) * 4, 50,
    ...     np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    >>> state = KernelState(np.zeros(d), 10.0 * np.eye(d), np.zeros(d), np.zeros(d),
    ...     np.zeros((d, d)), np.zeros((0, 1)), np.zeros(1), *(1.0,) * 8, np.nan,
    ...     0, 0, 0, 0, 0)
    >>> records = KernelRecords(np.zeros((0, d)), np.zeros((0, d, d)), np.zeros((0, d)),
    ...     np.zeros((0, d, d)), np.zeros((0, 4)))
    >>> data = KernelData(np.array([1.0, np.nan]), np.ones((2, 1)))
    >>> new = plid_kernel(config, state, data, records)
    >>> new.n_samples, new.n_missing, new.reason
    (2, 1, 0)
    """
    zs, us = data.zs, data.us
    x, P, PHt, u_buf, u_reg = state.x, state.P, state.PHt, state.u_buf, state.u_reg
    n, m, d = config.Q.shape[0], us.shape[1], x.shape[0]
    fpos, fin = config.feed_pos, config.feed_in
    off = d - n * (2 + m) - fpos.shape[0]  # 0 or 1
    N = zs.shape[0]
    n, m, d = _SIZES if _SIZES else (n, m, d)  # constants in a fast path (FAST_SIZES)
    # every record read once, outside the loop (an attribute read in the loop costs a
    # reference count update per sample)
    means, covs, means_p, covs_p, scalars = records
    x_post, P_post, x0, P0 = state.x_post, state.P_post, config.x0, config.P0
    lags, R, code, params = config.lags, config.R, config.code, config.params
    max_rejections = config.max_rejections
    S, scale, nu, nu_clean = state.S, state.scale, state.nu, state.nu_clean
    w, z_clean = state.weight, state.z_clean
    loglik, mahal = state.log_likelihood, state.mahalanobis
    z_last = state.z_last
    n_missing, n_resets = state.n_missing, state.n_resets
    n_samples, n_rejected = state.n_samples, state.n_rejected
    if u_buf.shape[0] > 0 and N > 0 and math.isnan(u_buf[0, 0]):
        for i in range(u_buf.shape[0]):  # the first input, held backwards
            for j in range(m):
                u_buf[i, j] = us[0, j]
    work = np.empty((2 * n + 3, d))
    reason = 0
    count = N
    for k in range(N):
        n_samples += 1
        z = zs[k]
        z_last = z
        missing, S, scale, nu, nu_clean, w, z_clean, loglik, mahal = _update(
            n, d, z, x, P, R, code, params, PHt, fpos, fin, us, k
        )
        psd_floor(P)  # here rather than in _update / _predict: its code is linked once
        if missing:
            n_missing += 1
        elif w == 0.0:
            n_rejected += 1
        else:
            n_rejected = 0
        _record(d, means, covs, k, x, P)
        if scalars.shape[0] > 0:
            scalars[k, 0] = w
            scalars[k, 1] = scale
            scalars[k, 2] = nu
            scalars[k, 3] = z_clean
        if k == N - 1:
            for i in range(d):
                x_post[i] = x[i]
            _copy(d, P_post, P)
        for j in range(m):
            u_reg[j] = _regressor(us, u_buf, lags[j], k, j)
        _predict(n, m, off, u_reg, x, P, PHt, S, w, z_clean, nu_clean, config, work, us, k)
        psd_floor(P)
        reason = _divergence_code(d, x, P)
        if reason == 0 and max_rejections > 0 and n_rejected >= max_rejections:
            reason = REJECTING
        if reason != 0:
            level = z if reason == REJECTING else math.nan
            _reinitialise(n, d, x, P, x0, P0, level)
            n_resets += 1
            n_rejected = 0
        _record(d, means_p, covs_p, k, x, P)
        if reason != 0:
            count = k + 1
            break
    _shift_inputs(u_buf, us, count)
    return KernelState(
        x, P, PHt, x_post, P_post, u_buf, u_reg,
        S, scale, nu, nu_clean, w, z_clean, loglik, mahal, z_last,
        n_missing, n_resets, n_samples, n_rejected, reason,
    )  # fmt: skip


#: The sizes of the fast path (a compile-time constant of its copy of the kernel); ``()``:
#: read from the arrays (:func:`plid_kernel`)
_SIZES = ()


def _fast_path(sizes):
    """A copy of :func:`plid_kernel` with ``sizes = (n, m, dim_x)`` compile-time constants
    and the update and time update inlined, so that the compiler unrolls their loops."""
    scope = {**globals(), "_SIZES": sizes, "_update": _inlined(_update),
             "_predict": _inlined(_predict)}
    name = f"plid_kernel_{KERNELS_DIGEST}_fast_{'_'.join(map(str, sizes))}"
    return _compiled(types.FunctionType(plid_kernel.__code__, scope, name), name)


def _inlined(dispatcher):
    return helper(inline="always")(dispatcher.py_func)


def _compiled(function, name):
    function.__name__ = function.__qualname__ = name
    function.__doc__ = plid_kernel.__doc__
    return kernel()(function)


plid_kernel = _compiled(plid_kernel, f"plid_kernel_{KERNELS_DIGEST}")

#: The sizes ``(n, m, dim_x)`` of the fast path of
#: :meth:`RobustPLID.batch_filter <robustid.RobustPLID.batch_filter>` (:func:`kernel_for`):
#: order 3, one input, no offset (the thesis plant). A copy of :func:`plid_kernel` with
#: these sizes compile-time constants and the update and time update inlined
#: (:func:`_fast_path`), whose loops the compiler unrolls: about half the time per
#: sample (``benchmarks/bench_plid.py``), the same results bit for bit. Compiled once per
#: machine (at install, :mod:`robustid._warmup`, else on its first call), never per
#: structure; ``run`` and :func:`robustid.identify` use the generic kernel.
FAST_SIZES = ((3, 1, 9),)
_FAST = {sizes: _fast_path(sizes) for sizes in FAST_SIZES}


def kernel_for(structure: esr.Structure):
    """The fast path for the sizes ``(order, dim_u, dim_x)`` of ``structure`` if one of
    :data:`FAST_SIZES`, else :func:`plid_kernel`."""
    return _FAST.get((structure.order, structure.dim_u, structure.dim_x), plid_kernel)
