r"""Compiled :meth:`RLS.batch_filter <robustid.RLS.batch_filter>` (numba, cached,
:ref:`theory-baselines`, :ref:`theory-robust-plid`).

The per-sample loop of :class:`robustid.RLS` (``update`` then ``predict``) over whole
sequences, for the built-in ψ family (:func:`robustid.robust.psi.as_kernel_spec`); the Python
path stays the readable reference and agrees with it to round-off. One step on a complete
row ``(φ, z)``::

    d  = λ + φᵀ P φ,            K = P φ / d,            e = z − φᵀ θ̂
    s  = σ √d,  r = e / s,      ẽ = s ψ(r),             w = ψ(r) / r
    θ̂ ← θ̂ + K ẽ,               P ← (P − w K φᵀ P) / λ

skipped (``z`` missing in the regressor) when ``d``, ``e`` or the new ``(θ̂, P)`` are not
finite or reach 1e100; the robust step shifts the cleaned ``z − e + ẽ`` into ``φ``.

As the PLID kernel, it is a function of records:
``rls_kernel(config: RLSConfig, state: RLSState, data: RLSData, records: RLSRecords) ->
RLSState`` (arrays of the state advanced in place, its scalars returned);
:meth:`robustid.RLS._kernel_state` / ``_load_kernel_state`` translate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..robust._kernels import psd_floor, psi_weight_kernel
from ._plid_kernel import KERNELS_DIGEST
from .divergence import DIVERGED

__all__ = ["RLSConfig", "RLSState", "RLSData", "RLSRecords", "rls_kernel"]


class RLSConfig(NamedTuple):
    """Constant inputs (``p = n (1 + m) + m0`` parameters, ``m0`` direct feedthroughs)."""

    forgetting: float  #: λ
    robust: bool  #: a ψ is set (then ẽ = s ψ(r) and the regressor is cleaned)
    code: int  #: ψ code of robustid.robust._kernels.psi_weight_kernel
    params: tuple  #: its 4 float parameters
    scale: float  #: σ
    lags: np.ndarray  #: (m,) int64, ``max(nk_j - 1, 0)``
    feed_in: np.ndarray  #: (m0,) int64: inputs ``j`` with ``nk_j = 0``; ``u_j[k]`` ends φ


class RLSState(NamedTuple):
    """The estimator's state."""

    theta: np.ndarray  #: (p,) θ_arx
    P: np.ndarray  #: (p, p)
    K: np.ndarray  #: (p,) the last gain
    y_past: np.ndarray  #: (n,) outputs of φ (NaN: incomplete)
    u_past: np.ndarray  #: (n m,) delayed inputs of φ, one block of n per input
    u_buf: np.ndarray  #: (L, m) u[k-1] … u[k-L] for the delays; NaN: no input yet
    z_next: float  #: the value the last update shifts into φ
    weight: float
    residual: float  #: the last residual e
    n_missing: int
    n_rows: int
    n_skipped: int


class RLSData(NamedTuple):
    """``zs`` (N,) (non-finite: missing) and ``us`` (N, m)."""

    zs: np.ndarray
    us: np.ndarray


class RLSRecords(NamedTuple):
    """Per-sample ``θ`` and ``P`` after the update and after the predict, and the weight."""

    means: np.ndarray  #: (N, p)
    covs: np.ndarray  #: (N, p, p)
    means_p: np.ndarray  #: (N, p)
    covs_p: np.ndarray  #: (N, p, p)
    weights: np.ndarray  #: (N,)


def rls_kernel(config, state, data, records):
    """Run update + predict over ``data``; returns the new :class:`RLSState`.

    Examples
    --------
    >>> p = 2
    >>> config = RLSConfig(1.0, False, 0, (0.0,) * 4, 1.0, np.zeros(1, np.int64),
    ...     np.zeros(0, np.int64))
    >>> state = RLSState(np.zeros(p), 1e3 * np.eye(p), np.zeros(p), np.full(1, np.nan),
    ...     np.full(1, np.nan), np.zeros((0, 1)), np.nan, 1.0, 0.0, 0, 0, 0)
    >>> u = np.sin(np.arange(50.0))
    >>> z = np.concatenate([[0.0], 0.5 * u[:-1]])
    >>> rec = RLSRecords(*(np.zeros((50, p)), np.zeros((50, p, p))) * 2, np.zeros(50))
    >>> new = rls_kernel(config, state, RLSData(z, u.reshape(-1, 1)), rec)
    >>> np.round(new.theta, 3).tolist(), (new.n_missing, new.n_rows, new.n_skipped)
    ([0.0, 0.5], (0, 49, 0))
    """
    zs, us = data.zs, data.us
    theta, P, K = state.theta, state.P, state.K
    y_past, u_past, u_buf, lags = state.y_past, state.u_past, state.u_buf, config.lags
    forgetting, robust, scale = config.forgetting, config.robust, config.scale
    z_next, weight, residual = state.z_next, state.weight, state.residual
    n_missing, n_rows, n_skipped = state.n_missing, state.n_rows, state.n_skipped
    N = zs.size
    n = y_past.size
    feed_in = config.feed_in
    m = us.shape[1]
    L = u_buf.shape[0]
    d_x = theta.size
    phi, p_phi, x, P_new = np.empty(d_x), np.empty(d_x), np.empty(d_x), np.empty((d_x, d_x))
    if L > 0 and N > 0 and math.isnan(u_buf[0, 0]):
        for i in range(L):  # the first input, held backwards
            for j in range(m):
                u_buf[i, j] = us[0, j]
    for k in range(N):
        z = zs[k]
        complete = True
        for i in range(n):
            phi[i] = y_past[i]
            complete &= math.isfinite(y_past[i])
        for i in range(n * m):
            phi[n + i] = u_past[i]
            complete &= math.isfinite(u_past[i])
        for q in range(feed_in.shape[0]):  # the direct feedthrough: u_j[k] itself
            phi[n * (1 + m) + q] = us[k, feed_in[q]]
        z_next = z
        if not math.isfinite(z):
            z_next, weight = math.nan, 0.0
            n_missing += 1
        elif complete:
            d, e = forgetting, z
            for i in range(d_x):
                v = 0.0
                for j in range(d_x):
                    v += P[i, j] * phi[j]
                p_phi[i] = v
                d += phi[i] * v
                e -= phi[i] * theta[i]
            e_bounded, w = e, 1.0
            if robust and math.isfinite(d) and math.isfinite(e):
                s = scale * math.sqrt(d)
                psi_r, w = psi_weight_kernel(config.code, config.params, e / s)
                e_bounded = s * psi_r
            sane = math.isfinite(d) and math.isfinite(e)
            for i in range(d_x):
                x[i] = theta[i] + (p_phi[i] / d) * e_bounded
                sane &= abs(x[i]) < DIVERGED
                for j in range(d_x):
                    P_new[i, j] = (P[i, j] - w * ((p_phi[i] / d) * p_phi[j])) / forgetting
                    sane &= abs(P_new[i, j]) < DIVERGED
            if not sane:
                z_next, weight = math.nan, 0.0
                n_skipped += 1
            else:
                if robust:
                    z_next = z - e + e_bounded
                residual = e
                for i in range(d_x):
                    theta[i] = x[i]
                    K[i] = p_phi[i] / d
                    for j in range(d_x):
                        P[i, j] = 0.5 * (P_new[i, j] + P_new[j, i])
                psd_floor(P)
                weight = w
                n_rows += 1
        else:
            weight = 1.0
        if records.means.shape[0] > 0:
            records.weights[k] = weight
            for i in range(d_x):
                records.means[k, i] = records.means_p[k, i] = theta[i]
                for j in range(d_x):
                    records.covs[k, i, j] = records.covs_p[k, i, j] = P[i, j]
        for i in range(n - 1, 0, -1):
            y_past[i] = y_past[i - 1]
        y_past[0] = z_next
        for j in range(m):  # ũ_j[k] = u_j[k - lag_j] (from the buffer for k < lag_j)
            lag = lags[j]
            if lag == 0:
                u_reg = us[k, j]
            else:
                u_reg = u_buf[lag - 1, j]
            for i in range(n - 1, 0, -1):
                u_past[j * n + i] = u_past[j * n + i - 1]
            u_past[j * n] = u_reg
        for i in range(L - 1, 0, -1):  # the buffer advances one sample per predict
            for j in range(m):
                u_buf[i, j] = u_buf[i - 1, j]
        if L > 0:
            for j in range(m):
                u_buf[0, j] = us[k, j]
    return RLSState(
        theta, P, K, y_past, u_past, u_buf, z_next, weight, residual,
        n_missing, n_rows, n_skipped,
    )  # fmt: skip


# named after the digest of robustid/robust/_kernels.py, whose ψ it compiles in (see
# robustid.online._plid_kernel.KERNELS_DIGEST): a changed ψ is never loaded stale from the cache
rls_kernel.__name__ = rls_kernel.__qualname__ = f"rls_kernel_{KERNELS_DIGEST}"
rls_kernel = kernel(error_model="python")(rls_kernel)
