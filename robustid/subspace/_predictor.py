"""The Kalman predictor of the innovations form with missing output entries, batched.

``x[k+1] = A x[k] + B u[k] + K e[k]``, ``y[k] = C x[k] + D u[k] + e[k]``, ``cov e = Λ``.
Where only the entries ``O`` of ``y[k]`` are measured, the predictor uses the conditional
mean of the innovation given its measured part, ``E[e | e_O] = Λ[:, O] Λ[O, O]⁻¹ e_O``
(a missing output entry drops its row of ``C`` for that sample; with every entry missing
the state is propagated by ``A x + B u`` alone). The gain stays the steady-state ``K``: the
exact filter's gain grows after a gap, this predictor's does not (a small loss of
efficiency next to gaps, none elsewhere).

:func:`innovations` takes a leading batch axis on the matrices, so that the ``P + 1``
models of a forward-difference Jacobian run in one call; its loop is compiled (numba,
cached): in numpy the per-sample overhead made a 3-input order-6 refinement on 4000
samples 100 times the SISO ``identify``.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel

__all__ = ["Patterns", "free_run", "innovations", "observability"]


class Patterns:
    """Per-sample gain and whitening of the measured entries of ``y`` for a given ``Λ``.

    Parameters
    ----------
    obs : ndarray of bool, shape (N, p)
        Measured (unflagged, finite) output entries.
    Lam : ndarray, shape (p, p)
        Innovation covariance (positive definite).

    Attributes
    ----------
    gain : ndarray, shape (N, p, p)
        ``G_k`` with ``E[e | e_O] = G_k e`` (zero columns at the missing entries).
    white : ndarray, shape (N, p, p)
        ``W_k`` with ``W_k e = [L_OO⁻¹ e_O; 0]``, ``L_OO`` the Cholesky factor of ``Λ_OO``.
    logdet : ndarray, shape (N,)
        ``log det Λ_OO`` (0 where nothing is measured).
    """

    def __init__(self, obs: np.ndarray, Lam: np.ndarray):
        N, p = obs.shape
        code = obs.astype(np.int64) @ (1 << np.arange(p))
        self.gain = np.zeros((N, p, p))
        self.white = np.zeros((N, p, p))
        self.logdet = np.zeros(N)
        for c in np.unique(code):
            rows = code == c
            o = np.flatnonzero(obs[np.argmax(rows)])
            if o.size == 0:
                continue
            L = np.linalg.cholesky(Lam[np.ix_(o, o)])
            Linv = np.linalg.inv(L)
            G = np.zeros((p, p))
            G[:, o] = Lam[:, o] @ Linv.T @ Linv
            W = np.zeros((p, p))
            W[np.ix_(o, o)] = Linv
            self.gain[rows], self.white[rows] = G, W
            self.logdet[rows] = 2.0 * np.sum(np.log(np.diag(L)))


def innovations(A, B, C, D, K, x0, u, y, gain) -> tuple[np.ndarray, np.ndarray]:
    """One-step prediction errors ``e[k] = y[k] − C x̂[k|k−1] − D u[k]`` of a batch of models.

    Parameters
    ----------
    A, B, C, D, K : ndarray, shapes (b, n, n), (b, n, m), (b, p, n), (b, p, m), (b, n, p)
    x0 : ndarray, shape (b, n)
    u : ndarray, shape (N, m)
    y : ndarray, shape (N, p)
        Output (its missing entries any finite value: ``gain`` ignores them).
    gain : ndarray, shape (N, p, p)
        :attr:`Patterns.gain`.

    Returns
    -------
    e : ndarray, shape (b, N, p)
        Innovations (also at the missing entries: the prediction error of the value there).
    x : ndarray, shape (b, N, n)
        Predicted states ``x̂[k|k−1]`` (a diverging predictor's held at ``±1e50``).
    """
    args = [np.ascontiguousarray(v, dtype=float) for v in (A, B, C, D, K, x0, u, y, gain)]
    b, n = args[5].shape
    N, p = args[7].shape
    e, X = np.empty((b, N, p)), np.empty((b, N, n))
    _innovations_kernel(*args, e, X)
    return e, X


@kernel(error_model="python")
def _innovations_kernel(A, B, C, D, K, x0, u, y, gain, e, X):  # pragma: no cover - compiled
    """The loop of :func:`innovations`, model by model (compiled)."""
    b, n = x0.shape
    N, p = y.shape
    m = u.shape[1]
    big = 1e50
    x = np.empty(n)
    xn = np.empty(n)
    v = np.empty(p)
    for j in range(b):
        x[:] = x0[j]
        for k in range(N):
            X[j, k] = x
            for i in range(p):
                r = y[k, i]
                for c in range(n):
                    r -= C[j, i, c] * x[c]
                for c in range(m):
                    r -= D[j, i, c] * u[k, c]
                e[j, k, i] = r
            for i in range(p):  # v = G_k e_k
                acc = 0.0
                for c in range(p):
                    acc += gain[k, i, c] * e[j, k, c]
                v[i] = acc
            for i in range(n):
                acc = 0.0
                for c in range(n):
                    acc += A[j, i, c] * x[c]
                for c in range(m):
                    acc += B[j, i, c] * u[k, c]
                for c in range(p):
                    acc += K[j, i, c] * v[c]
                if not abs(acc) < big:  # a diverging predictor (or NaN): held at the bound
                    acc = -big if acc < 0.0 else big
                xn[i] = acc
            x[:] = xn


def free_run(A, B, C, D, x0, u) -> np.ndarray:
    """Simulated output ``y[k] = C x[k] + D u[k]``, ``x[k+1] = A x[k] + B u[k]`` (one model).

    The compiled loop of :func:`innovations` with ``K = 0`` and a zero output (the
    innovations are then ``−y``).

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (n, n), (n, m), (p, n), (p, m)
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, m)

    Returns
    -------
    ndarray, shape (N, p)
    """
    N, p, n = u.shape[0], C.shape[0], A.shape[0]
    e, _ = innovations(A[None], B[None], C[None], D[None], np.zeros((1, n, p)),
                       np.reshape(x0, (1, n)), u, np.zeros((N, p)), np.zeros((N, p, p)))
    return -e[0]


def observability(A, C, N: int) -> np.ndarray:
    """``C A^k`` for ``k = 0 … N−1``: the response of the output to the initial state.

    Returns
    -------
    ndarray, shape (N, p, n)
    """
    out = np.empty((N, C.shape[0], A.shape[0]))
    M = C.copy()
    for k in range(N):
        out[k] = M
        M = M @ A
    return out
