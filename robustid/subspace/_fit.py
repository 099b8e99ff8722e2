r"""The robust subspace start and the maximum-likelihood refinement of the state-space family.

Robust start (:func:`robust_start`, spec §10)
    1. Gross flags per output: :func:`robustid.robust.offline.arx.gross_screen` of each column
       (NaN entries are missing too).
    2. The flagged entries are filled by linear interpolation of their output's unflagged
       neighbours, the operating point is the mean of the filled record (mean removal) and
       :func:`~._n4sid.n4sid` gives a first model.
    3. ``ROUNDS`` times: the flagged entries are replaced by their one-step prediction
       (the Kalman predictor of the last model with the flags missing) and N4SID is run
       again. The start keeps the gross flags: flags judged against the start's own
       innovations, replaced by its own predictions, would confirm its errors (on the
       clean CD-player-arm record 1 % such flags cost 13 fit points); they are the
       refinement's job.

Maximum likelihood (:func:`refine_ss`, spec §9 in innovations form)
    The Gaussian likelihood of the unflagged entries under the predictor of
    :mod:`._predictor` (a missing entry drops its row of ``C``), the flags those of the
    start plus the entries whose innovation exceeds ``CLEAN_CUTOFF``
    (:mod:`robustid.robust.offline.screen`'s 3.5) robust (MAD) standard deviations of its
    output's innovations (:func:`model_flags`, after the start and after each round), with
    a Huber bound ``c`` on the whitened innovations ``Λ^{-1/2} e[k]``: for a given ``Λ``,
    scipy's ``least_squares(loss="huber", f_scale=c)`` minimises ``Σ ρ_H(W_k e_k)`` over
    ``φ = (A, B, C, D, K, y0, x0)``, then ``Λ`` is re-estimated from the innovations and
    the flags from the refined model (``OUTER`` times). ``output_error=True`` fixes
    ``K = 0``: the criterion is then the free-run simulation error, and its first round's
    ``Λ`` the covariance of the start's simulation errors (not of its innovations, which
    would put most whitened errors beyond the Huber bound), unless the start's ``A`` is
    unstable. A round whose residuals diverge (not finite, or a ``Λ`` that is not
    positive definite) is dropped.

    Data-driven local coordinates (McKelvey, Helmersson & Ribarits 2004): a change of
    state basis ``T = I + X`` moves ``φ`` along the ``n²`` tangent directions
    ``(XA − AX, XB, −CX, 0, XK, 0, Xx0)`` without changing the criterion. Each round
    searches only the orthogonal complement of these directions at its start ``φ_s``,
    ``φ = φ_0 + Q β`` (:func:`local_coordinates`; ``φ_0`` the part of ``φ_s`` along the
    tangent directions, ``β`` starting at ``Qᵀ φ_s``, so that the solver's first trust
    region has the size of the model's parameters): ``n²`` fewer parameters (the
    forward-difference Jacobian's ``P + 1`` models, which run as one batch through the
    samples, and the solver's SVD are the cost), and no flat directions, whose damping had
    the full parametrisation stop at its evaluation cap far from the optimum (on the
    CD-player arm at order 5: 500 evaluations without convergence).
"""

from __future__ import annotations

import copy
import warnings

import numpy as np
import scipy.optimize

from .._blas import one_blas_thread
from ..likelihood import ConvergenceWarning
from ..likelihood._problem import SETTLED, gauss_newton_decrease
from ..robust._scale import mad_scale
from ..robust.offline.arx import gross_screen
from ..robust.offline.screen import CLEAN_CUTOFF
from ._model import StateSpaceModel
from ._n4sid import n4sid
from ._predictor import Patterns, innovations
from ._structure import SSStructure

__all__ = ["ROUNDS", "OUTER", "SETTLED", "gross_flags", "local_coordinates", "refine_ss",
           "refinement", "remaining_decrease", "robust_start", "subspace_start",
           "warn_unconverged"]

#: Re-flag-and-refit rounds of the robust start after the first N4SID.
ROUNDS = 2
#: Outer rounds of the refinement (``Λ`` and flags re-estimated between them).
OUTER = 2
#: Relative decrease of the criterion that ends a round: 1e-6 of ``Σ ρ`` (about ``N`` at
#: the optimum) is a change of the log-likelihood far below its sampling spread (~1).
FTOL = 1e-6
# SETTLED (the likelihood layer's): a round that stops at its evaluation cap has still
# converged when the Gauss-Newton step left (remaining_decrease) would lower the criterion
# by less than this, a step of a tenth of the estimate's standard error (the criterion is
# the negative log-likelihood of whitened innovations up to a constant, so a step of ``s``
# standard errors lowers it by ``s² / 2``). The step test of ``FTOL`` alone misses it both
# ways: at the optimum, forward-difference noise has the solver reject its tiny steps until
# the cap, and after a run of rejected steps (an unstable predictor) an accepted tiny one
# passes it early.
#: Window of the gross screen (that of :func:`robustid.robust.offline.screen.model_screen`).
SCREEN_WINDOW = 51


def gross_flags(y: np.ndarray) -> np.ndarray:
    """:func:`~robustid.robust.offline.arx.gross_screen` of each output column; NaN: flagged.

    Returns
    -------
    ndarray of bool, shape (N, p)
    """
    window = min(SCREEN_WINDOW, max(3, y.shape[0] // 5))
    cols = [gross_screen(y[:, j], window) for j in range(y.shape[1])]
    return np.column_stack(cols) | ~np.isfinite(y)


def _interpolate(y: np.ndarray, missing: np.ndarray) -> np.ndarray:
    out = y.copy()
    t = np.arange(y.shape[0])
    for j in range(y.shape[1]):
        ok = ~missing[:, j]
        out[~ok, j] = np.interp(t[~ok], t[ok], y[ok, j])
    return out


def model_flags(e: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """``flags`` plus the entries whose innovation exceeds ``CLEAN_CUTOFF`` robust standard
    deviations of its output's unflagged innovations.

    Returns
    -------
    ndarray of bool, shape (N, p)
    """
    scale = np.array([mad_scale(e[~flags[:, j], j], empty=np.inf) for j in range(e.shape[1])])
    return flags | (np.abs(e) > CLEAN_CUTOFF * scale)


def loglike(e: np.ndarray, obs: np.ndarray, pat: Patterns) -> float:
    """Gaussian log-likelihood of the measured entries of the innovations ``e`` (N, p)."""
    w = np.einsum("kij,kj->ki", pat.white, np.where(obs, e, 0.0))
    return float(-0.5 * (obs.sum() * np.log(2.0 * np.pi) + pat.logdet.sum() + np.sum(w * w)))


def _finish(A, B, C, D, K, Lam, u0, y0, u, y, flags, x0, dt, stage, delay) -> StateSpaceModel:
    """The model with its innovations, flags and log-likelihood on the estimation record."""
    model = StateSpaceModel(A, B, C, D, K, Lam, u0, y0, dt=dt, stage=stage, x0=x0,
                            delay=delay)
    e, _, obs, pat = model._one_step(u, y, flags, x0)
    model.flags, model.residuals = flags, e
    model.llf = loglike(e, obs, pat)
    model.nobs = int(np.any(obs, axis=1).sum())
    return model


@one_blas_thread
def robust_start(u, y, order: int, *, delay=0, offset: bool = True,
                 robust: bool = True, dt: float = 1.0) -> StateSpaceModel:
    """The robust N4SID start (module docstring); ``robust=False``: plain N4SID on ``y``.

    Parameters
    ----------
    u : ndarray, shape (N, m)
    y : ndarray, shape (N, p)
        NaN: missing.
    order : int
    delay : int or array_like of int (m,)
        ``nk`` per input (:class:`StateSpaceModel`): 0 estimates ``D[:, j]``.
    offset : bool
        Remove the operating point (means).
    robust : bool
        Flag and replace outliers (default).
    dt : float

    Returns
    -------
    StateSpaceModel
    """
    structure = SSStructure(order, u.shape[1], y.shape[1], delay, offset)
    return subspace_start(structure, u, y, robust=robust, dt=dt)


def subspace_start(structure: SSStructure, u: np.ndarray, y: np.ndarray, *,
                   robust: bool = True, dt: float = 1.0) -> StateSpaceModel:
    """:func:`robust_start` of ``structure`` (its order, input delays and offset).

    Returns
    -------
    StateSpaceModel
    """
    order, offset = structure.order, structure.offset
    flags = gross_flags(y) if robust else ~np.isfinite(y)
    filled = _interpolate(y, flags)
    u0 = u.mean(axis=0) if offset else np.zeros(u.shape[1])
    model = StateSpaceModel(np.eye(order), np.zeros((order, u.shape[1])),
                            np.zeros((y.shape[1], order)), np.zeros((y.shape[1], u.shape[1])),
                            np.zeros((order, y.shape[1])), np.eye(y.shape[1]), u0,
                            delay=structure.delay)
    ud = model._deviations(u)
    for r in range(ROUNDS + 1 if robust else 1):
        y0 = filled.mean(axis=0) if offset else np.zeros(y.shape[1])
        A, B, C, D, K, Lam, _ = n4sid(ud, filled - y0, order, feedthrough=structure.feedthrough)
        if r == ROUNDS or not robust:
            break
        model = StateSpaceModel(A, B, C, D, K, Lam, u0, y0, dt=dt, delay=model.delay)
        e, _, _, _ = model._one_step(u, y, flags, None)
        filled = np.where(flags, np.nan_to_num(y) - e, y)
    return _finish(A, B, C, D, K, Lam, u0, y0, u, y, flags, np.zeros(order), dt, "subspace",
                   model.delay)


class _Packing:
    """The vector ``φ = [A, B, C, (D), (K), (y0), x0]`` of the refinement of ``structure``
    and back: ``D``'s columns of the feedthrough inputs, ``y0`` with an offset, ``K``
    unless ``gain`` is False (the output-error model)."""

    def __init__(self, structure: SSStructure, gain: bool = True):
        n, m, p = structure.order, structure.dim_u, structure.dim_y
        self.d_free = structure.feedthrough  # the free columns of D, (m,)
        self.shapes = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m), "K": (n, p),
                       "y0": (p,), "x0": (n,)}
        self.sizes = {k: int(np.prod(v)) for k, v in self.shapes.items()}
        self.sizes["D"] = p * int(self.d_free.sum())
        off = {"y0": structure.offset, "K": gain}
        self.free = [k for k in self.shapes if self.sizes[k] and off.get(k, True)]

    def pack(self, values: dict) -> np.ndarray:
        parts = {**values, "D": values["D"][:, self.d_free]}
        return np.concatenate([np.ravel(parts[k]) for k in self.free])

    def unpack(self, phi: np.ndarray, fixed: dict) -> dict:
        """Batched: ``phi`` (b, P) → each matrix with a leading axis b."""
        out, at = {}, 0
        b = phi.shape[0]
        for k, shape in self.shapes.items():
            if k in fixed:
                out[k] = np.broadcast_to(fixed[k], (b, *shape))
            if k in self.free:
                block = phi[:, at : at + self.sizes[k]]
                at += self.sizes[k]
                if k == "D":
                    out[k] = out[k].copy()
                    out[k][:, :, self.d_free] = block.reshape(b, shape[0], -1)
                else:
                    out[k] = block.reshape(b, *shape)
        return out


def local_coordinates(packing: _Packing, values: dict) -> np.ndarray:
    r"""Orthonormal basis of the data-driven local coordinates at ``values``.

    A change of state basis ``T = I + X`` changes ``φ`` to first order by
    ``(XA − AX, XB, −CX, 0, XK, 0, X x_0)`` (the tangent directions, one per entry of
    ``X``); the criterion is flat along them. The columns of the result span the
    orthogonal complement of these directions: ``φ = φ_0 + Q β`` keeps every model of
    the class near ``φ_0`` up to a change of basis.

    Parameters
    ----------
    packing : _Packing
    values : dict
        ``A, B, C, D, K, y0, x0`` at the centre ``φ_0``.

    Returns
    -------
    Q : ndarray, shape (P, P − r)
        ``r`` the rank of the tangent directions (``n²`` for a minimal model).

    Examples
    --------
    >>> import numpy as np
    >>> packing = _Packing(SSStructure(2, 1, 1, delay=1, offset=False))
    >>> values = dict(A=np.diag([0.5, 0.2]), B=np.ones((2, 1)), C=np.ones((1, 2)),
    ...               D=np.zeros((1, 1)), K=np.zeros((2, 1)), y0=np.zeros(1), x0=np.zeros(2))
    >>> packing.pack(values).size, local_coordinates(packing, values).shape
    (12, (12, 8))
    """
    A, B, C, K, x0 = (values[k] for k in ("A", "B", "C", "K", "x0"))
    n = A.shape[0]
    zero = {"D": np.zeros_like(values["D"]), "y0": np.zeros_like(values["y0"])}
    tangent = np.empty((packing.pack(values).size, n * n))
    for idx in range(n * n):
        X = np.zeros((n, n))
        X.flat[idx] = 1.0
        tangent[:, idx] = packing.pack({"A": X @ A - A @ X, "B": X @ B, "C": -C @ X,
                                        "K": X @ K, "x0": X @ x0, **zero})
    U, s, _ = np.linalg.svd(tangent, full_matrices=True)
    rank = int(np.sum(s > 1e-10 * max(s[0], 1e-300)))
    return U[:, rank:]


def _whitened(packing, fixed, phi, u1, y, obs, pat) -> np.ndarray:
    """Whitened innovations of the measured entries, one row per model of the batch ``phi``.

    ``u1`` is ``[model._deviations(u), 1]``: ``y0`` enters as the feedthrough of a constant
    input.
    """
    v = packing.unpack(phi, fixed)
    b = phi.shape[0]
    B1 = np.concatenate([v["B"], np.zeros((b, v["B"].shape[1], 1))], axis=2)
    D1 = np.concatenate([v["D"], v["y0"][:, :, None]], axis=2)
    e, _ = innovations(v["A"], B1, v["C"], D1, v["K"], v["x0"], u1, y, pat.gain)
    w = np.einsum("kij,bkj->bki", pat.white, e)
    return np.clip(np.nan_to_num(w[:, obs], nan=1e50), -1e50, 1e50)


def _residual(beta, phi0, Q, packing, fixed, *data) -> np.ndarray:
    """:func:`_whitened` of the model ``φ_0 + Q β``: the residual vector of the criterion;
    a free gain ``K`` whose predictor ``A − K C`` is not stable gives residuals of
    ``1e50`` (the solver rejects the step)."""
    phi = phi0 + Q @ beta
    w = _whitened(packing, fixed, phi[None], *data)[0]
    if "K" in packing.free:
        v = packing.unpack(phi[None], fixed)
        if np.max(np.abs(np.linalg.eigvals(v["A"][0] - v["K"][0] @ v["C"][0]))) >= 1.0:
            w[:] = 1e50
    return w


def _jacobian(beta, phi0, Q, packing, fixed, *data) -> np.ndarray:
    """Forward differences of :func:`_whitened` along the columns of ``Q`` (steps of
    ``1e-7`` times the ``|Q|``-weighted size of ``φ``), every model in one batch."""
    phi = phi0 + Q @ beta
    h = 1e-7 * (1.0 + np.abs(Q).T @ np.abs(phi))
    w = _whitened(packing, fixed, np.vstack([phi, phi + (Q * h).T]), *data)
    return ((w[1:] - w[0]) / h[:, None]).T


@one_blas_thread
def refine_ss(model: StateSpaceModel, u, y, *, offset: bool = True, huber: float | None = 3.0,
              maxiter: int = 50, outliers=None, output_error: bool = False) -> StateSpaceModel:
    """Maximum-likelihood refinement of ``model`` on ``(u, y)`` (module docstring).

    Parameters
    ----------
    model : StateSpaceModel
        The start (its ``flags`` are the first missing entries).
    u : ndarray, shape (N, m)
    y : ndarray, shape (N, p)
    offset : bool
        Free ``y0`` (else fixed at the start's). The columns of ``D`` are free where the
        model's ``delay`` is 0.
    huber : float or None
        Bound ``c`` on the whitened innovations; None: plain Gaussian likelihood.
    maxiter : int
        Function evaluations per outer round.
    outliers : array_like of bool, shape (N, p), optional
        Known outlier entries: these alone are missing (no model-based flags; with
        ``huber=None`` the efficiency reference of spec §9). Default: the start's flags
        and the model-based ones.
    output_error : bool
        Fix ``K = 0`` (the output-error model: the free-run simulation error is minimised)
        instead of refining the innovations gain.

    Returns
    -------
    StateSpaceModel
        ``stage="ml"``; a round whose innovations diverge is dropped (the previous
        round's model, or the start, is returned). Its ``converged`` is False (and its
        ``message`` says why) when the last round stopped at ``maxiter`` evaluations
        before the criterion settled (the Gauss-Newton step left would still lower it by
        more than ``SETTLED``).

    Warns
    -----
    robustid.ConvergenceWarning
        The result's ``message``, when it did not converge (:func:`warn_unconverged`).
    """
    p, m = model.shape
    structure = SSStructure(model.order, m, p, model.delay, offset)
    result = refinement(structure, model, u, y, huber=huber, maxiter=maxiter,
                        outliers=outliers, output_error=output_error)
    warn_unconverged(result, stacklevel=4)  # warn_unconverged, refine_ss, its wrapper
    return result


def warn_unconverged(model: StateSpaceModel, stacklevel: int) -> None:
    """The :class:`~robustid.ConvergenceWarning` of a refinement that did not converge
    (``model.message``); nothing when ``model.converged``."""
    if not model.converged:
        warnings.warn(model.message, ConvergenceWarning, stacklevel=stacklevel)


def refinement(structure: SSStructure, model: StateSpaceModel, u, y, *,
               huber: float | None, maxiter: int, outliers=None,
               output_error: bool = False) -> StateSpaceModel:
    """:func:`refine_ss` of ``model``, a model of ``structure`` (its order, inputs, outputs
    and delays; its offset frees ``y0``), without the warning: what happened is on the
    result (``converged``, ``message``), for the caller to report once."""
    n, p = structure.order, structure.dim_y
    packing = _Packing(structure, gain=not output_error)
    fixed = {"D": model.D, "y0": model.y0, "K": np.zeros((n, p))}
    values = {k: getattr(model, k) for k in ("A", "B", "C", "D", "K", "y0", "x0")}
    u1 = np.column_stack([model._deviations(u), np.ones(u.shape[0])])
    screen = outliers is None
    if screen:
        flags = model_flags(model.residuals, model.flags)
    else:
        flags = np.asarray(outliers, dtype=bool).reshape(y.shape) | ~np.isfinite(y)
    # the output-error criterion's Λ from its own residuals at the start, the simulation
    # errors (larger than the start's innovations: whitened by the innovations' Λ, most
    # would lie beyond the Huber bound and the criterion would be nearly L1), where its
    # free run is stable (else those errors diverge: the start's Λ stays)
    start = {k: a[0] for k, a in packing.unpack(packing.pack(values)[None], fixed).items()}
    Lam = model.Lam
    if output_error and np.max(np.abs(np.linalg.eigvals(start["A"]))) < 1.0:
        start_cov = _residual_cov(_residuals(start, Lam, model, u, y, flags), flags, Lam)
        Lam = Lam if start_cov is None else start_cov
    best, capped = model, False
    for _ in range(OUTER):
        obs = ~flags
        pat = Patterns(obs, Lam)
        phi, Q = packing.pack(values), local_coordinates(packing, values)
        beta = Q.T @ phi
        phi0 = phi - Q @ beta  # φ = φ_0 + Q β, φ_0 along the change of basis
        data = (u1, np.where(obs, y, 0.0), obs, pat)
        res = scipy.optimize.least_squares(
            _residual, beta, jac=_jacobian, args=(phi0, Q, packing, fixed, *data),
            method="trf", loss="linear" if huber is None else "huber", f_scale=huber or 1.0,
            max_nfev=maxiter, x_scale="jac", ftol=FTOL,
        )
        v = {k: a[0] for k, a in packing.unpack((phi0 + Q @ res.x)[None], fixed).items()}
        e = _residuals(v, Lam, model, u, y, flags)
        next_cov = _residual_cov(e, flags, Lam)
        if not np.all(np.isfinite(e[obs])) or next_cov is None:
            break
        Lam = next_cov
        if screen:
            flags = model_flags(e, flags)
        values, capped = v, res.status == 0 and remaining_decrease(res) > SETTLED
        best = _finish(v["A"], v["B"], v["C"], v["D"], v["K"], Lam, model.u0, v["y0"], u, y,
                       flags, v["x0"], model.dt, "ml", model.delay)
        best.cov = _plant_cov(packing, Q, res, huber)
    if best is model:  # the first round diverged: the start, said so (not the input)
        best = copy.copy(model)
        best.converged = False
        best.message = (
            "refine_ss: no refinement round was kept (the first one's innovations diverged "
            "or their covariance is not positive definite); the start is returned")
    elif capped:
        best.converged = False
        best.message = (
            f"refine_ss: the state-space refinement stopped at maxiter={maxiter} function "
            "evaluations before its criterion settled (the model is the last iterate); "
            "raise maxiter")
    return best


def _residuals(v: dict, Lam, model: StateSpaceModel, u, y, flags) -> np.ndarray:
    """Innovations (N, p) of the model ``v`` (``A, B, C, D, K, y0, x0``; ``model``'s
    operating input and delays) with the ``flags`` missing (``Lam``: the covariance that
    fills a row's missing innovations from its measured ones)."""
    trial = StateSpaceModel(v["A"], v["B"], v["C"], v["D"], v["K"], Lam, model.u0,
                            v["y0"], dt=model.dt, delay=model.delay)
    e, _, _, _ = trial._one_step(u, y, flags, v["x0"])
    return e


def _residual_cov(e: np.ndarray, flags: np.ndarray, fallback: np.ndarray) -> np.ndarray | None:
    """``Λ``: the covariance of the residuals ``e`` on the rows without flags, or
    ``fallback`` where there are too few of them (``2 p``) or they are not finite; None
    where that covariance is not positive definite to rounding (residuals that diverged:
    a free run of an unstable ``A``, whose Cholesky factor fails)."""
    p = e.shape[1]
    rows = e[~np.any(flags, axis=1)]
    if rows.shape[0] <= 2 * p or not np.all(np.isfinite(rows)):
        return fallback
    cov = np.cov(rows, rowvar=False).reshape(p, p)
    try:
        np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return None
    return cov


def remaining_decrease(res) -> float:
    r"""The decrease of the criterion that the Gauss-Newton step from the solver's result
    ``res`` (scipy's ``least_squares``) predicts: ``½ gᵀ (JᵀJ)⁺ g``, ``g`` the gradient of
    the cost and ``J`` its (loss-weighted) Jacobian
    (:func:`~robustid.likelihood._problem.gauss_newton_decrease` with the pseudo-inverse).

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np, scipy.optimize
    >>> res = scipy.optimize.least_squares(lambda x: x - [1.0, 2.0], [0.0, 0.0], max_nfev=1)
    >>> res.nfev, round(remaining_decrease(res), 9)  # stopped at its start: linear, the
    (1, 2.5)
    >>> float(res.cost)                              # step left would remove the whole cost
    2.5
    """
    return gauss_newton_decrease(res.grad, res.jac, pseudo=True)


def _plant_cov(packing: _Packing, Q: np.ndarray, res, huber) -> np.ndarray:
    """Covariance of ``[vec A, vec B, vec C, vec D]`` from the last round's Jacobian.

    ``κ Q (J_βᵀ J_β)⁺ Qᵀ`` in the local coordinates ``φ = φ_0 + Q β``, ``κ`` the Huber
    factor ``mean ψ² / (mean ψ')²`` of the whitened innovations (1 for the Gaussian
    criterion). It is singular along a change of state basis, which is not identified;
    the frequency response, the only quantity :meth:`StateSpaceModel.frequency_band`
    reads from it, does not move along it. A fixed column of ``D`` gets zero rows.
    """
    from ..likelihood._problem import _huber_factor

    J = res.jac
    cov = _huber_factor(res.fun, huber) * Q @ np.linalg.pinv(J.T @ J, hermitian=True) @ Q.T
    start = dict(zip(packing.free, np.cumsum([0] + [packing.sizes[k] for k in packing.free]),
                     strict=False))
    idx = [start[k] + np.arange(packing.sizes[k]) for k in ("A", "B", "C")]
    p, m = packing.shapes["D"]
    d_idx = np.full((p, m), -1)  # a fixed column of D: no variance
    d_idx[:, packing.d_free] = (start.get("D", 0) + np.arange(packing.sizes["D"])).reshape(p, -1)
    idx = np.concatenate([*idx, d_idx.ravel()])
    out = np.zeros((idx.size, idx.size))
    keep = idx >= 0
    out[np.ix_(keep, keep)] = cov[np.ix_(idx[keep], idx[keep])]
    return out
