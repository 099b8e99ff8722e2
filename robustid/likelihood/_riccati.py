"""The steady-state Kalman gain of the state-noise model (:ref:`theory-ml`)."""

from __future__ import annotations

import numpy as np

from ..model import esr

#: Riccati iterations before the gain counts as not settling.
RICCATI_ITERATIONS = 2000


def kalman_gain(structure, theta, Q, R) -> np.ndarray | None:
    """Steady-state predictor gain ``K = A P Cᵀ / (C P Cᵀ + R)`` of the state-noise model
    (the Riccati recursion iterated to its fixed point; None if it does not settle).

    Examples
    --------
    >>> from robustid import esr
    >>> K = kalman_gain(esr.Structure(1), [-0.5, 1.0], Q=0.0, R=1.0)
    >>> K.tolist()
    [0.0]
    """
    n = structure.order
    if R is None or Q is None:
        return None
    Qm = np.asarray(Q, dtype=float) * (np.eye(n) if np.ndim(Q) == 0 else 1.0)
    if not np.any(Qm):
        return np.zeros(n)
    A = esr.shift_matrix(n)
    A[:, n - 1] += structure.from_public(theta)[:n]
    P = Qm.copy()
    K = np.zeros(n)
    for _ in range(RICCATI_ITERATIONS):
        APc = A @ P[:, n - 1]
        K_new = APc / (P[n - 1, n - 1] + R)
        P = A @ P @ A.T + Qm - K_new[:, None] * APc  # np.outer, lean
        if (np.abs(K_new - K) <= 1e-12 + 1e-10 * np.abs(K)).all():  # np.allclose, lean
            return K_new
        K = K_new
    return None
