r"""N4SID: the subspace start of the state-space family (:func:`n4sid`).

Van Overschee & De Moor's N4SID [1]_ (their algorithm 2, weights ``W1 = W2 = I``): the
oblique projection of the future outputs along the future inputs onto the past data,

.. math:: O_i = Y_f /_{U_f} W_p, \qquad W_p = [U_p; Y_p],

its SVD gives the extended observability matrix ``Γ_i = U_1 S_1^{1/2}`` and the
Kalman-filter state sequence ``X_i = Γ_i^† O_i = S_1^{1/2} V_1ᵀ``; one least-squares
regression of that sequence shifted by one sample on itself,

.. math:: [X_{k+1}; y_k] = [A\ B; C\ D] [X_k; u_k] + [ρ_w; ρ_v]

gives ``A, B, C, D`` and, as the residuals of the state sequence of a Kalman filter are
``ρ_w ≈ K e`` and ``ρ_v ≈ e``, the innovations form's ``Λ = cov ρ_v`` and
``K = cov(ρ_w, ρ_v) Λ⁻¹`` (the steady-state Riccati solution when this predictor is not
stable). The shifted sequence (as ``nfoursid`` does) rather than a second projection
``X_{i+1} = Γ_{i-1}^† O_{i-1}``: the two projections' states need not share a basis when
the order is below the plant's (on the CD-player arm at order 5 they gave an unstable
``A``). N4SID rather than MOESP: its state sequence gives ``K`` and ``Λ`` without a
second (Riccati) step, and it is the method of the independent reference the tests use
(``nfoursid``).

References
----------
.. [1] P. Van Overschee, B. De Moor, *Subspace Identification for Linear Systems*,
   Kluwer, 1996, ch. 4.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["block_rows", "n4sid"]


def block_rows(order: int) -> int:
    """Block rows of the past and future Hankel matrices: ``max(2 n, 10)`` (the peers')."""
    return max(2 * order, 10)


def _hankel(x: np.ndarray, start: int, rows: int, cols: int) -> np.ndarray:
    """Block Hankel matrix of ``x`` (N, d): block row ``r`` is ``x[start + r : … + cols].T``.

    Returns
    -------
    ndarray, shape (rows * d, cols)
    """
    idx = start + np.arange(rows)[:, None] + np.arange(cols)
    return np.swapaxes(x[idx], 1, 2).reshape(rows * x.shape[1], cols)


def _oblique(Yf: np.ndarray, Wp: np.ndarray, Uf: np.ndarray) -> np.ndarray:
    """``Y_f /_{U_f} W_p``: the ``W_p`` part of the regression of ``Y_f`` on ``[W_p; U_f]``."""
    Z = np.vstack([Wp, Uf])
    coef = np.linalg.lstsq(Z.T, Yf.T, rcond=None)[0]
    return coef[: Wp.shape[0]].T @ Wp


def _gain(A, C, Q, R, S) -> tuple[np.ndarray, np.ndarray]:
    """``K`` and ``Λ`` of the residual covariances (see the module docstring)."""
    Lam = R
    K = np.linalg.solve(R, S.T).T
    if np.max(np.abs(np.linalg.eigvals(A - K @ C))) < 1.0:
        return K, Lam
    try:
        P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return np.zeros_like(K), Lam
    Lam = C @ P @ C.T + R
    return np.linalg.solve(Lam, (A @ P @ C.T + S).T).T, Lam


def n4sid(u, y, order: int, *, feedthrough=True, rows: int | None = None):
    r"""N4SID estimate of the innovations form (see the module docstring).

    Parameters
    ----------
    u : ndarray, shape (N, m)
        Inputs (deviations from the operating point).
    y : ndarray, shape (N, p)
        Outputs, finite (deviations from the operating point).
    order : int
        State dimension ``n``.
    feedthrough : bool or array_like of bool (m,)
        Estimate ``D`` (default), or its columns where True; False: ``D = 0``.
    rows : int, optional
        Block rows ``i`` of the past and of the future (default :func:`block_rows`).

    Returns
    -------
    A, B, C, D, K, Lam : ndarray
        Shapes (n, n), (n, m), (p, n), (p, m), (n, p), (p, p).
    singular_values : ndarray, shape (i p,)
        Of the oblique projection (the order's evidence).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=(500, 1))
    >>> y = np.zeros((500, 1))
    >>> for k in range(1, 500):
    ...     y[k] = 0.9 * y[k - 1] + u[k - 1]
    >>> A, B, C, D, K, Lam, sv = n4sid(u, y + 0.01 * rng.normal(size=y.shape), 1)
    >>> round(float(A[0, 0]), 2), round(float((C @ B)[0, 0]), 2)
    (0.9, 1.0)
    """
    N, m = u.shape
    p = y.shape[1]
    n = order
    i = block_rows(n) if rows is None else rows
    j = N - 2 * i + 1
    Up, Uf = _hankel(u, 0, i, j), _hankel(u, i, i, j)
    Yp, Yf = _hankel(y, 0, i, j), _hankel(y, i, i, j)
    O = _oblique(Yf, np.vstack([Up, Yp]), Uf)
    _, s, Vt = np.linalg.svd(O, full_matrices=False)
    X = np.sqrt(s[:n])[:, None] * Vt[:n]  # Γ_i^† O_i with Γ_i = U_1 S_1^(1/2)
    X0, X1 = X[:, :-1], X[:, 1:]  # one sequence, shifted: one state basis
    Ui, Yi = u[i : i + j - 1].T, y[i : i + j - 1].T
    XU = np.vstack([X0, Ui])
    AB = np.linalg.lstsq(XU.T, X1.T, rcond=None)[0].T
    free = np.broadcast_to(np.asarray(feedthrough, dtype=bool), (m,))
    Z = np.vstack([X0, Ui[free]])
    CD = np.linalg.lstsq(Z.T, Yi.T, rcond=None)[0].T
    res = np.vstack([X1 - AB @ XU, Yi - CD @ Z])
    A, B = AB[:, :n], AB[:, n:]
    C = CD[:, :n]
    D = np.zeros((p, m))
    D[:, free] = CD[:, n:]
    cov = res @ res.T / j
    K, Lam = _gain(A, C, cov[:n, :n], cov[n:, n:], cov[:n, n:])
    return A, B, C, D, K, Lam, s
