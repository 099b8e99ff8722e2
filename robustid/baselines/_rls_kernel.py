r"""Compiled :meth:`RLS.batch_filter <robustid.RLS.batch_filter>` (numba, cached, spec §6, §4).

The per-sample loop of :class:`robustid.RLS` (``update`` then ``predict``) over whole
sequences, for the built-in ψ family (:func:`robustid.psi.as_kernel_spec`); the Python
path stays the readable reference and agrees with it to round-off. One step on a complete
row ``(φ, z)``::

    d  = λ + φᵀ P φ,            K = P φ / d,            e = z − φᵀ θ̂
    s  = σ √d,  r = e / s,      ẽ = s ψ(r),             w = ψ(r) / r
    θ̂ ← θ̂ + K ẽ,               P ← (P − w K φᵀ P) / λ

skipped (``z`` missing in the regressor) when ``d``, ``e`` or the new ``(θ̂, P)`` are not
finite or reach 1e100; the robust step shifts the cleaned ``z − e + ẽ`` into ``φ``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._kernels import psd_floor, psi_weight_kernel
from ..online import DIVERGED

__all__ = ["rls_batch_kernel"]

# indices of the scalar state ``scalars`` (in and out)
Z_NEXT, WEIGHT, RESIDUAL = 0, 1, 2
# indices of the counters ``counts`` (in and out)
N_MISSING, N_ROWS, N_SKIPPED = 0, 1, 2


@numba.njit(cache=True)
def rls_batch_kernel(
    zs, us, theta, P, K, y_past, u_past, scalars, counts, forgetting, robust, code, params, scale
):
    """Run update + predict over ``zs, us``, updating the state arrays in place.

    Parameters
    ----------
    zs, us : ndarray, shape (N,)
        Measurements (non-finite: missing) and inputs.
    theta, K : ndarray, shape (2n,)
        ``θ_arx`` and the last gain.
    P : ndarray, shape (2n, 2n)
    y_past, u_past : ndarray, shape (n,)
        The regressor ``φ = [y_past, u_past]`` (NaN entries: incomplete).
    scalars : ndarray, shape (3,)
        Value shifted into ``φ`` by the last update, last weight, last residual ``e``.
    counts : ndarray of int, shape (3,)
        ``n_missing``, ``n_rows``, ``n_skipped``.
    forgetting, scale : float
        ``λ`` and ``σ``.
    robust : bool
        Whether a ψ is set (then ``ẽ = s ψ(r)`` and the regressor is cleaned).
    code, params
        The ψ of :func:`robustid.psi.as_kernel_spec`.

    Returns
    -------
    means, covariances, means_p, covariances_p : ndarray
        As :meth:`robustid.online.OnlineIdentifier.batch_filter`.

    Examples
    --------
    >>> theta, P, K = np.zeros(2), 1e3 * np.eye(2), np.zeros(2)
    >>> yp, up = np.full(1, np.nan), np.full(1, np.nan)
    >>> s, c = np.zeros(3), np.zeros(3, np.int64)
    >>> u = np.sin(np.arange(50.0))
    >>> z = np.concatenate([[0.0], 0.5 * u[:-1]])
    >>> out = rls_batch_kernel(z, u, theta, P, K, yp, up, s, c, 1.0, False, 0, (0.0,) * 4, 1.0)
    >>> np.round(theta, 3).tolist(), c.tolist()
    ([0.0, 0.5], [0, 49, 0])
    """
    N = zs.size
    n = y_past.size
    d_x = 2 * n
    means, means_p = np.zeros((N, d_x, 1)), np.zeros((N, d_x, 1))
    covs, covs_p = np.zeros((N, d_x, d_x)), np.zeros((N, d_x, d_x))
    phi, p_phi, x, P_new = np.empty(d_x), np.empty(d_x), np.empty(d_x), np.empty((d_x, d_x))
    for k in range(N):
        z = zs[k]
        complete = True
        for i in range(n):
            phi[i], phi[n + i] = y_past[i], u_past[i]
            complete &= math.isfinite(y_past[i]) and math.isfinite(u_past[i])
        scalars[Z_NEXT] = z
        if not math.isfinite(z):
            scalars[Z_NEXT], scalars[WEIGHT] = math.nan, 0.0
            counts[N_MISSING] += 1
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
                psi_r, w = psi_weight_kernel(code, params, e / s)
                e_bounded = s * psi_r
            sane = math.isfinite(d) and math.isfinite(e)
            for i in range(d_x):
                x[i] = theta[i] + (p_phi[i] / d) * e_bounded
                sane &= abs(x[i]) < DIVERGED
                for j in range(d_x):
                    P_new[i, j] = (P[i, j] - w * ((p_phi[i] / d) * p_phi[j])) / forgetting
                    sane &= abs(P_new[i, j]) < DIVERGED
            if not sane:
                scalars[Z_NEXT], scalars[WEIGHT] = math.nan, 0.0
                counts[N_SKIPPED] += 1
            else:
                if robust:
                    scalars[Z_NEXT] = z - e + e_bounded
                scalars[RESIDUAL] = e
                for i in range(d_x):
                    theta[i] = x[i]
                    K[i] = p_phi[i] / d
                    for j in range(d_x):
                        P[i, j] = 0.5 * (P_new[i, j] + P_new[j, i])
                psd_floor(P)
                scalars[WEIGHT] = w
                counts[N_ROWS] += 1
        else:
            scalars[WEIGHT] = 1.0
        for i in range(d_x):
            means[k, i, 0] = means_p[k, i, 0] = theta[i]
            for j in range(d_x):
                covs[k, i, j] = covs_p[k, i, j] = P[i, j]
        for i in range(n - 1, 0, -1):
            y_past[i], u_past[i] = y_past[i - 1], u_past[i - 1]
        y_past[0], u_past[0] = scalars[Z_NEXT], us[k]
    return means, covs, means_p, covs_p
