r"""The two-stage least squares (2SLS) step of the robust start (:mod:`.start`, step 3).

The ARX equation error is coloured, so least squares and LTS of the ARX regression are
biased; two-stage least squares with the lagged delayed inputs as instruments is
consistent in open loop (:ref:`theory-start`). :func:`iv_fit` iterates it on the rows
whose 2SLS residual is within :data:`IV_CUTOFF` robust standard deviations;
:func:`instrument_matrix` builds the instruments and :func:`instrument_lags` checks how
many.
"""

from __future__ import annotations

import numpy as np

from ..._checks import check_order
from ..._linalg import GRAM_RCOND
from .._scale import CLEAN_SIGMAS, median
from .screen import _robust_scale

__all__ = ["IV_CUTOFF", "SVD_RCOND", "instrument_lags", "instrument_matrix", "iv_fit"]

#: Rows whose 2SLS residual exceeds this many robust standard deviations are left out.
IV_CUTOFF = CLEAN_SIGMAS
_IV_ITERATIONS = 3
#: Singular values below this share of the largest count as 0 in the 2SLS by least squares.
SVD_RCOND = 1e-8


def instrument_matrix(ut: np.ndarray, rows: np.ndarray, lags: int, first: int, offset: bool,
                      feed=()):
    """Instruments ``ũ_j[k] … ũ_j[k-L+1]`` of every input, ``u_j[k+1]`` of the inputs
    ``feed`` with direct feedthrough (their regressor is ``u_j`` itself) and 1, NaN before
    ``first``."""
    back = rows[:, None] - np.arange(lags)
    Z = np.concatenate([ut[np.maximum(back, 0), j] for j in range(ut.shape[1])]
                       + [ut[rows + 1, j][:, None] for j in feed], axis=1)
    Z[back.min(axis=1) < first] = np.nan
    if offset:
        Z = np.column_stack([Z, np.ones(rows.size)])
    return Z


def _two_stage(Z, phi, target, thin: int = 0):
    """2SLS of ``target`` on ``phi`` with instruments ``Z``; None if unusable.

    With ``A = (ZᵀZ)⁻¹ Zᵀφ`` (first stage, ``φ̂ = Z A``) the second stage needs only
    ``p × p`` and ``q × q`` matrices: ``φ̂ᵀφ̂ = (Zᵀφ)ᵀ A`` and ``φ̂ᵀy = Aᵀ Zᵀy``. These
    normal equations are solved when both Gram matrices are well conditioned
    (:func:`_solve_gram`), else the SVD-based least squares of :func:`_two_stage_lstsq`.
    Returns ``(params, cov, resid, ok)``, ``ok`` the rows with complete instruments.
    """
    ok = np.all(np.isfinite(Z), axis=1)
    Z, phi, target = Z[ok], phi[ok], target[ok]
    if Z.shape[0] <= 2 * phi.shape[1]:
        return None
    z_phi = Z.T @ phi
    first = _solve_gram(Z.T @ Z, z_phi)
    gram = None if first is None else z_phi.T @ first
    gram_inv = None if gram is None else _solve_gram(gram, np.eye(gram.shape[0]))
    if gram_inv is None:
        step = _two_stage_lstsq(Z, phi, target, thin)
        return None if step is None else (*step, ok)
    params = gram_inv @ (first.T @ (Z.T @ target))
    resid = target - phi @ params
    cov = np.mean(resid**2) * gram_inv
    return params, 0.5 * (cov + cov.T), resid, ok


def _solve_gram(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """``gram⁻¹ rhs`` for a Gram matrix of condition below ``1 / GRAM_RCOND``, else None."""
    ev = np.linalg.eigvalsh(gram)
    if not ev[0] > GRAM_RCOND * ev[-1]:
        return None
    return np.linalg.solve(gram, rhs)


def _two_stage_lstsq(Z, phi, target, thin: int = 0):
    """2SLS by SVD-based least squares (ill-conditioned instruments or regressors).

    Rank-revealing: the first stage projects ``φ`` on the column space of ``Z`` whatever
    its rank (a thin input's lagged instruments are rank deficient). A projection of rank
    ``p - thin`` (an order the input does not excite, ``thin`` directions unidentified)
    gives the minimum-norm solution on unit-scaled columns, which fixes the identified
    combinations of ``θ`` and leaves the others at 0 (:ref:`theory-ml-covariance`); a
    lower rank (rows kept that miss the input's excitation, e.g. a step's transient
    trimmed) gives None.
    """
    if not (np.all(np.isfinite(Z)) and np.all(np.isfinite(phi)) and np.all(np.isfinite(target))):
        return None  # e.g. a cleaned signal that an unstable model blew up
    try:
        if not np.linalg.matrix_rank(Z):
            return None
        phi_hat = Z @ np.linalg.lstsq(Z, phi, rcond=SVD_RCOND)[0]
        if np.linalg.matrix_rank(phi_hat) < phi.shape[1] - thin:
            return None
        scale = np.max(np.abs(phi), axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        params = np.linalg.lstsq(phi_hat / scale, target, rcond=SVD_RCOND)[0] / scale
        resid = target - phi @ params
        cov = np.mean(resid**2) * np.linalg.pinv(phi_hat.T @ phi_hat)
    except np.linalg.LinAlgError:
        return None
    if not (np.all(np.isfinite(params)) and np.all(np.isfinite(cov))):
        return None
    return params, 0.5 * (cov + cov.T), resid


def iv_fit(Z, phi, target, keep, thin: int = 0, steps: dict | None = None):
    """2SLS on the rows ``keep``, re-selected on the 2SLS residuals; None if unusable.

    The rows are re-selected on the 2SLS residuals, which are (nearly) the equation error
    itself and independent of the instruments; selecting on the biased regression's
    residuals would correlate the kept rows' error with the inputs. ``steps``: a dict
    shared by fits of the same ``Z``, ``phi``, ``target`` and ``thin`` that remembers the
    2SLS of each row selection and the rows it selects (fits from other rows whose
    selections meet compute the rest once).
    """
    steps = {} if steps is None else steps
    fitted = None
    for _ in range(_IV_ITERATIONS):
        key = keep.tobytes()
        if key not in steps:
            step = _two_stage(Z[keep], phi[keep], target[keep], thin)
            new = None
            if step is not None:
                r = target - phi @ step[0]
                new = np.abs(r - median(r)) <= IV_CUTOFF * _robust_scale(step[2])
            steps[key] = step, new
        step, new = steps[key]
        if step is None:
            break
        fitted = step
        if np.array_equal(new, keep):  # the same rows again: the same fit
            break
        keep = new
    return None if fitted is None else fitted[:3]


def instrument_lags(instruments: int | None, order: int) -> int:
    """The instruments' lags of the 2SLS step at ``order``: ``4 n`` for None, 0 (no 2SLS)
    or ``instruments >= 2 n``; otherwise a ValueError.

    Examples
    --------
    >>> instrument_lags(None, 3), instrument_lags(0, 3), instrument_lags(8, 3)
    (12, 0, 8)
    """
    if instruments is None:
        return 4 * order
    if instruments == 0 and not isinstance(instruments, bool):
        return 0
    if check_order(instruments, "instruments") < 2 * order:
        raise ValueError(
            f"instruments must be 0 or >= 2 * order = {2 * order}, got {instruments}"
        )
    return int(instruments)
