r"""The compiled Kalman-filter pass of the likelihood and its sensitivities (:ref:`theory-ml`).

One pass over the record of the parameter-fixed state-space model of :ref:`theory-conventions`,
:ref:`theory-real-plant`,

.. math::

    x[k+1] = A x[k] + \sum_j \theta_{b_j} \tilde u_j[k] + \theta_a D u[k] + \theta_c e_1 + w[k],
    \qquad y[k] = x_n[k] + D u[k] + v[k],

with ``A = J + θa e_nᵀ``, ``cov(w) = Q``, ``cov(v) = R`` and ``cov(w, v) = M``; ``D = b0ᵀ``
is the direct feedthrough of the inputs with ``nk_j = 0`` (:ref:`theory-every-plant`; the
companion ``A`` feeds back ``x_n``, so ``θa`` meets ``D u`` in the drive). Two cases:

* innovations form (``innov=True``): ``w = K ν``, ``v = ν``, i.e. ``Q = K Kᵀ``,
  ``M = K``, every covariance proportional to ``R_ν``; the recursion runs with ``R = 1``
  (the covariance normalised by ``R_ν``, ``S_k = R_ν s_k``), the gain ``K`` is a parameter;
* state noise (``innov=False``): the given ``Q`` (n×n) and ``R``, ``M = 0``.

The filter is the one-step predictor with correlated noise (``P`` normalised in the first
case), the update skipped where ``obs[k]`` is False:

.. math::

    s_k = P_{nn} + R,\quad g = A P e_n + M,\quad
    \hat x^+ = A \hat x + B\tilde u + \theta_c e_1 + g\,\nu_k / s_k,\quad
    P^+ = A P A^T + Q - g g^T / s_k .

In the same pass the forward sensitivities ``∂x̂/∂φ`` and ``∂P/∂φ`` (only ``θa`` and ``K``
move ``P``) give ``∂ν_k/∂φ`` and ``∂s_k/∂φ`` exactly, for ``φ = [θ_esr, (K), x0]``.
In the innovations form ``P[0] = 0`` stays exactly 0 while no sample is missing (the gain
is ``K``); the ``P`` work is skipped then, and again once ``P`` has decayed below 1e-13
after a gap. Samples missing before the first used one leave ``P = 0`` too: ``x̂[0]`` is
free, so the state at the first used sample is (MATLAB's estimated initial state there).
"""

from __future__ import annotations

import numpy as np

from .._jit import helper, kernel

BIG = 1e150  # |x̂| beyond this is a diverged (unstable) predictor


@helper()
def _a_times(ta, X, out):
    """``out = A X`` for the companion ``A = J + θa e_nᵀ`` (``X`` (n, n))."""
    n = ta.shape[0]
    for c in range(n):
        last = X[n - 1, c]
        out[0, c] = ta[0] * last
        for i in range(1, n):
            out[i, c] = X[i - 1, c] + ta[i] * last


@helper()
def _times_at(ta, X, out):
    """``out = X Aᵀ`` for the companion ``A = J + θa e_nᵀ``."""
    n = ta.shape[0]
    for r in range(n):
        last = X[r, n - 1]
        out[r, 0] = ta[0] * last
        for j in range(1, n):
            out[r, j] = X[r, j - 1] + ta[j] * last


@kernel()
def filter_pass(theta, n, m, K, x0, Q, R, innov, ur, y, obs, jac, nu, s, dnu, ds, x0_only=False):
    """One Kalman pass; fills ``nu``, ``s`` (and ``dnu``, ``ds`` with ``jac``) in place.

    Parameters
    ----------
    theta : (n_theta,) ESR parameters ``[θa; θb_1; …; θb_m; (b0); (θc)]``.
    n, m : order and number of inputs.
    K : (n,) gain of the innovations form (ignored with ``innov=False``).
    x0 : (n,) initial state ``x̂[0]`` (``P[0] = 0``).
    Q : (n, n) state-noise covariance (``innov=False``).
    R : measurement variance (1 in the innovations form).
    ur : (N, m + m0) regressor inputs ``ũ`` (finite), then the current inputs ``u_j[k]`` of
        the ``m0`` inputs with direct feedthrough (in the order of their ``b0``).
    y : (N,) outputs (read only where ``obs``).
    obs : (N,) bool, False: update skipped (missing / flagged).
    jac : bool, compute the sensitivities.
    nu, s : (N,) out: innovations and their normalised variance of the used samples, in
        order, in the first ``obs.sum()`` entries (no copy of the unused ones to drop).
    dnu, ds : (N, n_par) out: ``∂ν/∂φ``, ``∂s/∂φ``, ``φ = [θ, (K), x0]``, rows as ``nu``.
    x0_only : bool, with ``jac`` only the ``x0`` columns (the rest left 0); no ``∂P``.

    Returns
    -------
    int
        0 ok, 1 the predictor diverged (non-finite or ``|x̂| > 1e150``, or a variance
        ``s_k <= 0``).
    """
    N = y.shape[0]
    nt = theta.shape[0]
    nb = n * (1 + m)  # θa and θb; then b0 (m0 entries)
    m0 = ur.shape[1] - m
    has_c = nt > nb + m0
    nk = n if innov else 0
    npar = nt + nk + n
    npp = n + nk  # parameters that move P: θa, then K
    ta = theta[:n]
    x = x0.copy()
    xn = np.empty(n)
    p = np.zeros((n, n))
    pn = np.empty((n, n))
    ap = np.empty((n, n))
    g = np.empty(n)
    L = np.empty(n)
    dx = np.zeros((npar, n))
    dxn = np.empty(n)
    dp = np.zeros((npp, n, n))
    dap = np.empty((n + nk, n, n))  # A dP per P-moving parameter
    dg = np.empty((npp, n))
    for i in range(n):
        dx[nt + nk + i, i] = 1.0
    pzero = innov
    q0 = nt + nk if x0_only else 0
    pjac = jac and not x0_only
    Qk = np.zeros((n, n))
    if innov:
        for i in range(n):
            for j in range(n):
                Qk[i, j] = K[i] * K[j]
    else:
        for i in range(n):
            for j in range(n):
                Qk[i, j] = Q[i, j]
    c = 0  # next row of the outputs
    started = False  # before the first used sample P stays 0: x̂ there is free with x̂[0]
    for k in range(N):
        ok = obs[k]
        started = started or ok
        v = 0.0
        sk = 1.0
        direct = 0.0  # D u[k]
        for j in range(m0):
            direct += theta[nb + j] * ur[k, m + j]
        if ok:
            v = y[k] - x[n - 1] - direct
            sk = p[n - 1, n - 1] + R
            if not sk > 0.0:  # a wild θ can cancel the variance: a diverged predictor
                return 1
            nu[c] = v
            s[c] = sk
            if jac:
                for q in range(npar):
                    dnu[c, q] = -dx[q, n - 1]
                    ds[c, q] = 0.0
                for j in range(m0):
                    dnu[c, nb + j] -= ur[k, m + j]
                if pjac and not pzero:
                    for q in range(n):
                        ds[c, q] = dp[q, n - 1, n - 1]
                    for i in range(nk):
                        ds[c, nt + i] = dp[n + i, n - 1, n - 1]
            c += 1
        # ---- the gain g = A P e_n + M and the state ----
        if pzero:
            for i in range(n):
                g[i] = K[i] if innov else 0.0
        else:
            _a_times(ta, p, ap)
            for i in range(n):
                g[i] = ap[i, n - 1] + (K[i] if innov else 0.0)
        for i in range(n):
            L[i] = g[i] / sk if ok else 0.0
        last = x[n - 1]
        for i in range(n):
            acc = ta[i] * (last + direct) + L[i] * v
            if i > 0:
                acc += x[i - 1]
            for j in range(m):
                acc += theta[n + j * n + i] * ur[k, j]
            xn[i] = acc
        if has_c:
            xn[0] += theta[nt - 1]
        # ---- sensitivities of the state (uses the old x, p, dx, dp) ----
        if jac:
            # dg for the P-moving parameters
            if not pjac:
                pass
            elif not pzero:
                for q in range(npp):  # A dP (companion A, inline: no slice views)
                    for cc in range(n):
                        lastq = dp[q, n - 1, cc]
                        dap[q, 0, cc] = ta[0] * lastq
                        for i in range(1, n):
                            dap[q, i, cc] = dp[q, i - 1, cc] + ta[i] * lastq
                    for i in range(n):
                        dg[q, i] = dap[q, i, n - 1]
                for q in range(n):
                    dg[q, q] += p[n - 1, n - 1]
            else:
                for q in range(npp):
                    for i in range(n):
                        dg[q, i] = 0.0
            if innov and pjac:
                for i in range(n):
                    dg[n + i, i] += 1.0
            for q in range(q0, npar):
                dlast = dx[q, n - 1]
                if nb <= q < nb + m0:  # b0_j: ∂(D u[k]) = u_j[k]
                    dlast += ur[k, m + q - nb]
                dv = -dlast
                for i in range(n):
                    acc = ta[i] * dlast + L[i] * dv
                    if i > 0:
                        acc += dx[q, i - 1]
                    dxn[i] = acc
                if q < n:  # θa_q: dA x = e_q x_n, and θa meets D u[k]
                    dxn[q] += last + direct
                elif q < nb:  # θb_j,i
                    j = (q - n) // n
                    i = (q - n) % n
                    dxn[i] += ur[k, j]
                elif q < nb + m0:  # b0: in dlast above
                    pass
                elif q < nt:  # θc
                    dxn[0] += 1.0
                if ok and pjac:
                    pq = -1
                    if q < n:
                        pq = q
                    elif q >= nt and q < nt + nk:
                        pq = n + (q - nt)
                    if pq >= 0:
                        dsk = 0.0 if pzero else dp[pq, n - 1, n - 1]
                        for i in range(n):
                            dxn[i] += (dg[pq, i] - L[i] * dsk) / sk * v
                for i in range(n):
                    dx[q, i] = dxn[i]
            # ---- dP for θa and K ----
            if pjac and not (pzero and (ok or not started)):
                for q in range(npp):
                    dsk = 0.0 if pzero else dp[q, n - 1, n - 1]
                    if pzero:
                        for i in range(n):
                            for j in range(n):
                                pn[i, j] = 0.0
                    else:
                        for r in range(n):  # A dP Aᵀ (A dP from the gain)
                            lastq = dap[q, r, n - 1]
                            pn[r, 0] = ta[0] * lastq
                            for j in range(1, n):
                                pn[r, j] = dap[q, r, j - 1] + ta[j] * lastq
                        if q < n:  # dA P Aᵀ + A P dAᵀ = e_q (A P e_n)ᵀ + (A P e_n) e_qᵀ
                            for i in range(n):
                                pn[q, i] += ap[i, n - 1]
                                pn[i, q] += ap[i, n - 1]
                    if q >= n:  # dQ = e_i Kᵀ + K e_iᵀ
                        i0 = q - n
                        for i in range(n):
                            pn[i0, i] += K[i]
                            pn[i, i0] += K[i]
                    # − d(g gᵀ / s) = −(dg Lᵀ + L dgᵀ) + L Lᵀ ds, upper triangle, mirrored
                    for i in range(n):
                        for j in range(i, n):
                            h = pn[i, j]
                            if ok:
                                h -= dg[q, i] * L[j] + L[i] * dg[q, j] - L[i] * L[j] * dsk
                            dp[q, i, j] = h
                            dp[q, j, i] = h
        # ---- P ----
        if not (pzero and (ok or not started)):
            if pzero:
                for i in range(n):
                    for j in range(n):
                        pn[i, j] = Qk[i, j]
            else:
                _times_at(ta, ap, pn)  # A P Aᵀ
                for i in range(n):
                    for j in range(n):
                        pn[i, j] += Qk[i, j]
                if ok:
                    for i in range(n):
                        for j in range(n):
                            pn[i, j] -= g[i] * g[j] / sk
            # symmetrise
            for i in range(n):
                for j in range(i + 1, n):
                    h = 0.5 * (pn[i, j] + pn[j, i])
                    pn[i, j] = h
                    pn[j, i] = h
            for i in range(n):
                for j in range(n):
                    p[i, j] = pn[i, j]
            pzero = False
            if innov:
                tiny = True
                for i in range(n):  # |p_ij| <= sqrt(p_ii p_jj) for a PSD p
                    if p[i, i] > 1e-13:
                        tiny = False
                if tiny and pjac:
                    for q in range(npp):
                        for i in range(n):
                            for j in range(n):
                                if abs(dp[q, i, j]) > 1e-11:
                                    tiny = False
                if tiny:
                    p[:, :] = 0.0
                    dp[:, :, :] = 0.0
                    pzero = True
        for i in range(n):
            x[i] = xn[i]
        if not (abs(x[n - 1]) < BIG):
            return 1
    return 0
