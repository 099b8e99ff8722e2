"""The realisation of a model for :mod:`robustid.validation` and the argument checks.

:class:`_Model` holds the canonical realisation ``A`` and the drive ``d[k]`` of
``structure`` and ``theta``; the compiled :func:`_propagate` runs its states (with an
optional predictor gain), and :func:`_fit_x0` fits the initial state (and, with
``offset="estimate"``, the record's operating point) by least squares.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._checks import as_signal, as_vector
from .._jit import kernel
from ..model import esr

# --------------------------------------------------------------------------------------
# argument checks and the realisation


def _check_structure(structure) -> esr.Structure:
    if not isinstance(structure, esr.Structure):
        raise TypeError(
            f"structure must be a robustid.model.esr.Structure, got {type(structure).__name__}"
        )
    return structure


def _check_theta(structure: esr.Structure, theta) -> np.ndarray:
    if isinstance(theta, str | bytes):
        raise TypeError("theta must be a numeric array, got a string")
    try:
        t = np.asarray(theta, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("theta must be a numeric array") from None
    if t.ndim == 2 and 1 in t.shape:
        t = t.reshape(-1)
    if t.shape != (structure.n_theta,):
        raise ValueError(
            f"theta must have shape ({structure.n_theta},) in public order "
            f"{structure.names()} for {structure!r}, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError("theta must be finite")
    return t


class _Model:
    """The canonical realisation ``A``, the drive ``d[k] = Σ θb_j ũ_j[k] + c e_1 + θa
    direct[k]`` and the direct term ``direct[k] = Σ_j b0_j u_j[k]`` of the inputs with
    ``nk_j = 0`` (``y[k] = x_n[k] + direct[k]``, :ref:`theory-every-plant`; ``A`` feeds
    back ``x_n``, so the drive adds the direct term's share ``θa direct[k]``).

    With an input delay ``nk_j > 1`` the first ``nk_j − 1`` delayed inputs ``ũ_j[k]``
    come from before the record; the drive takes them equal to ``u_j[0]`` (rest), and
    :func:`_fit_x0` estimates them with the initial state (``drive=`` of
    :meth:`outputs`).
    """

    __slots__ = (
        *("structure", "theta", "A", "theta_a", "theta_b", "drive", "direct", "c", "n", "N"),
        "u",
    )

    def __init__(self, structure, theta, u):
        s = _check_structure(structure)
        self.structure = s
        self.theta = _check_theta(s, theta)
        v = s.inputs(u)
        if v.shape[0] < 1:
            raise ValueError("u must hold at least one sample")
        if not np.all(np.isfinite(v)):
            raise ValueError("u must be finite (no NaN or inf): the model needs every input")
        self.u = v
        n, m = s.order, s.dim_u
        t = s.from_public(self.theta)
        self.n, self.N = n, v.shape[0]
        self.theta_a = t[:n].copy()
        A = esr.shift_matrix(n)
        A[:, n - 1] += self.theta_a
        self.A = A
        self.theta_b = t[n : n * (1 + m)].reshape(m, n)
        drive = s.regressors(v) @ self.theta_b
        self.c = float(t[-1]) if s.offset else 0.0
        drive[:, 0] += self.c
        self.direct = v @ s.b0(t)
        drive += np.outer(self.direct, self.theta_a)  # A feeds back x_n, the output less it
        self.drive = drive

    def past_inputs(self) -> list[tuple[int, int]]:
        """``(k, j)`` of the delayed inputs ``ũ_j[k]`` from before the record."""
        lags = self.structure.lags
        return [(k, j) for j, lag in enumerate(lags) for k in range(min(lag, self.N))]

    def outputs(self, y, K, X0, horizon, drive=None, direct=None) -> np.ndarray:
        """Predicted outputs ``(N, p)`` for the ``p`` initial states in the columns of X0.

        ``horizon`` None: free run; else ``ŷ[k | k − horizon]`` of the predictor with
        gain ``K`` (None: the ARX predictor). ``drive``, ``direct``: in place of
        :attr:`drive` and :attr:`direct` (the feedthrough ``Σ b0_j u_j[k]`` added to every
        output and taken off ``y`` in the predictor's innovation).
        """
        n, N, A = self.n, self.N, self.A
        d = self.drive if drive is None else drive
        f = (self.direct if direct is None else direct)[:, None]
        X0 = np.asarray(X0, dtype=float).reshape(n, -1)
        if horizon is None or horizon >= N:
            gain = None
        else:
            gain = self.theta_a if K is None else K
        if gain is None:
            use, y_used, g = np.zeros(N, dtype=bool), np.zeros(N), np.zeros(n)
        else:
            use = np.isfinite(y)
            y_used, g = np.where(use, y - f[:, 0], 0.0), np.asarray(gain, dtype=float)
        P = _propagate(A, np.ascontiguousarray(d), np.ascontiguousarray(X0), y_used, g, use)
        with np.errstate(over="ignore", invalid="ignore"):
            if gain is None or horizon == 1:
                return P[:N, n - 1, :] + f
            # ŷ[t | t-h]: the one-step state x̂[s | s-1], s = t - h + 1, run h - 1 steps
            t = np.arange(N)
            s = t - horizon + 1
            X = P[np.maximum(s, 0)].copy()
            for i in range(horizon - 1):
                tau = s + i
                rows = tau >= 0
                X[rows] = np.einsum("ij,tjp->tip", A, X[rows]) + d[tau[rows]][:, :, None]
            return X[:, n - 1, :] + f


@kernel()
def _propagate(A, d, X0, y, gain, use):
    """States ``x[0] … x[N]`` ``(N + 1, n, p)`` of ``x[k+1] = A x + d[k] + gain (y[k] - x_n)``
    (the gain term only where ``use[k]``), one column per initial state in ``X0``."""
    N, n, p = d.shape[0], A.shape[0], X0.shape[1]
    P = np.empty((N + 1, n, p))
    x = X0.copy()
    nxt = np.empty(n)
    for k in range(N):
        for c in range(p):
            for i in range(n):
                P[k, i, c] = x[i, c]
            e = y[k] - x[n - 1, c] if use[k] else 0.0
            for i in range(n):
                v = d[k, i] + gain[i] * e
                for j in range(n):
                    v += A[i, j] * x[j, c]
                nxt[i] = v
            for i in range(n):
                x[i, c] = nxt[i]
    for c in range(p):
        for i in range(n):
            P[N, i, c] = x[i, c]
    return P


def _check_y(y, N: int) -> np.ndarray:
    v = as_signal(y, "y")
    if v.size != N:
        raise ValueError(f"y must have shape ({N},) like u, got {v.size} samples")
    return np.where(np.isfinite(v), v, np.nan)


def _check_K(K, n: int):
    """None (the equation-error predictor) or a finite ``(n,)`` gain."""
    return None if K is None else as_vector(K, n, "K")


def _check_horizon(horizon):
    """None (free run) or an int >= 1; ``inf`` means free run."""
    if horizon is None:
        return None
    if isinstance(horizon, bool):
        raise TypeError(f"horizon must be None, an int >= 1 or inf, got {horizon!r}")
    if isinstance(horizon, numbers.Real) and math.isinf(horizon) and horizon > 0:
        return None
    if not isinstance(horizon, numbers.Integral):
        raise TypeError(f"horizon must be None, an int >= 1 or inf, got {horizon!r}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1 (or None / inf for a free run), got {horizon}")
    return int(horizon)


def _check_x0(x0, n: int):
    """None (zeros), "estimate" or an (n,) array."""
    if x0 is None:
        return np.zeros(n)
    if isinstance(x0, str):
        if x0 in ("estimate", "e"):
            return "estimate"
        raise ValueError(f"x0 must be None, 'estimate' or an array of shape ({n},), got {x0!r}")
    return as_vector(x0, n, "x0")


#: The choices of ``offset=`` (the operating point of the validation record).
OFFSETS = ("model", "estimate", "none")


def _check_offset(offset) -> str:
    """One of :data:`OFFSETS`, or a ValueError listing them."""
    if not isinstance(offset, str) or offset not in OFFSETS:
        raise ValueError(
            f"offset must be one of {', '.join(repr(o) for o in OFFSETS)}, got {offset!r}"
        )
    return offset


def _fit_x0(
    model: _Model, y: np.ndarray, K, horizon, *, x0=None, offset: str = "model"
) -> tuple[np.ndarray, np.ndarray, float]:
    """Least squares ``(x0, drive, c)``: the initial state, the drive and its constant.

    ``x0`` None: the initial state is fitted, with the delayed inputs from before the
    record (:meth:`_Model.past_inputs`; MATLAB's ``'e'`` estimates the delay states of
    its realisation too); an array: it is kept. ``offset``: ``"model"`` keeps the
    model's constant ``c``, ``"none"`` drops it, ``"estimate"`` drops it and fits the
    record's own constant ``c`` of ``A(q) y = Σ B_j(q) u_j + c`` (one more column, the
    response to a unit constant drive: it absorbs the operating points of the output and,
    through the DC gain, of the inputs).
    """
    n = model.n
    fit_state = x0 is None
    x0 = np.zeros(n) if fit_state else x0
    c = model.c if offset == "model" else 0.0
    drive = model.drive.copy()
    drive[:, 0] += c - model.c
    # the output is affine in (x0, past inputs, c): its linear part is the response with
    # no drive and a zero output (the same samples missing), not a difference from the
    # output, which would cancel digits when the operating point is large
    y0 = y * 0.0
    still, none = np.zeros_like(model.drive), np.zeros(model.N)
    past = model.past_inputs() if fit_state else []
    columns = [model.outputs(y0, K, np.eye(n), horizon, still, none)] if fit_state else []
    for k, j in past:  # the response to a unit change of ũ_j[k]
        impulse = still.copy()
        impulse[k] = model.theta_b[j]
        columns.append(model.outputs(y0, K, np.zeros((n, 1)), horizon, impulse, none))
    if offset == "estimate":  # the response to a unit constant c
        step = still.copy()
        step[:, 0] = 1.0
        columns.append(model.outputs(y0, K, np.zeros((n, 1)), horizon, step, none))
    if not columns:
        return x0, drive, c
    base = model.outputs(y, K, x0.reshape(n, 1), horizon, drive)[:, 0]
    with np.errstate(over="ignore", invalid="ignore"):
        Phi = np.hstack(columns)
        target = y - base
    rows = np.isfinite(target) & np.all(np.isfinite(Phi), axis=1)
    if not np.any(rows):
        return x0, drive, c
    # columns scaled to unit norm: the initial states, the past inputs and the constant
    # act in other units, and lstsq's rank cut-off must not drop one kind for another's size
    Phi = Phi[rows]
    norms = np.linalg.norm(Phi, axis=0)
    norms = np.where((norms > 0) & np.isfinite(norms), norms, 1.0)
    sol = np.linalg.lstsq(Phi / norms, target[rows], rcond=None)[0] / norms
    sol = np.where(np.isfinite(sol), sol, 0.0)
    if offset == "estimate":
        c = float(sol[-1])
        drive[:, 0] += c
        sol = sol[:-1]
    for (k, j), delta in zip(past, sol[n:], strict=True):
        drive[k] += delta * model.theta_b[j]
    return (sol[:n] if fit_state else x0), drive, c

