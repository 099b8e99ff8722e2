"""The directions of ``θ`` that a thin input leaves unidentified (:ref:`theory-ml-covariance`).

A periodic input with few spectral lines (a staircase, a short-period PRBS) tells the
transfer function only at its lines: ``d`` directions of ``θ``
(:func:`robustid.robust.offline.arx.unidentified_count`) change nothing the data see. Their
information is (nearly) zero, so its inverse is not a covariance. As in the field's tools,
the covariance is the pseudo-inverse on the identified directions, and the ``d``
unidentified ones are named: an orthonormal basis, the standard errors of the parameters
they move NaN, and the frequency-response band NaN where the response depends on them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pseudo_covariance", "masked_covariance", "unidentified_share"]

#: A parameter whose axis has more than this squared share in the unidentified subspace
#: gets a NaN standard error (the basis is orthonormal: shares add up to ``d``).
PARAMETER_SHARE = 1e-6
#: The band of a response whose gradient has more than this share of its squared norm in
#: the unidentified subspace is NaN (the response is not identified there).
RESPONSE_SHARE = 1e-4


def pseudo_covariance(information: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """The covariance on the identified directions and a basis of the ``d`` others.

    The information ``F`` is scaled to a unit diagonal (the split must not depend on the
    parameters' units), its ``d`` smallest eigen-directions are the unidentified ones and
    the covariance is the inverse on the others:
    :math:`\\Sigma = D^{-1} W_{id} \\Lambda_{id}^{-1} W_{id}^T D^{-1}`.

    Parameters
    ----------
    information : ndarray, shape (p, p)
        Symmetric positive semi-definite.
    d : int
        Number of unidentified directions, ``0 <= d < p``.

    Returns
    -------
    cov : ndarray, shape (p, p)
    basis : ndarray, shape (p, d)
        Orthonormal basis of the unidentified directions (in the parameters' own units).

    Examples
    --------
    >>> F = np.array([[2.0, 2.0], [2.0, 2.0]])      # only θ1 + θ2 is identified
    >>> cov, basis = pseudo_covariance(F, 1)
    >>> np.round(np.abs(basis[:, 0]), 4), np.round(cov, 4)
    (array([0.7071, 0.7071]), array([[0.125, 0.125],
           [0.125, 0.125]]))
    """
    F = 0.5 * (information + information.T)
    p = F.shape[0]
    diag = np.sqrt(np.clip(np.diag(F), 0.0, None))
    scale = np.where(diag > 0, diag, 1.0)
    ev, W = np.linalg.eigh(F / np.outer(scale, scale))
    d = int(min(max(d, 0), p - 1))
    keep = W[:, d:] / scale[:, None]
    lam = np.clip(ev[d:], np.finfo(float).tiny, None)
    cov = (keep / lam) @ keep.T
    basis = np.linalg.qr(W[:, :d] / scale[:, None])[0] if d else np.empty((p, 0))
    return 0.5 * (cov + cov.T), basis


def masked_covariance(cov: np.ndarray, basis: np.ndarray | None) -> np.ndarray:
    """``cov`` with NaN in the rows and columns of the parameters the unidentified
    directions move (their standard errors are undefined).

    Examples
    --------
    >>> masked_covariance(np.eye(3), np.array([[0.0], [0.6], [0.8]]))[:, 0]
    array([ 1., nan, nan])
    """
    if basis is None or basis.shape[1] == 0:
        return cov.copy()
    moved = np.sum(basis**2, axis=1) > PARAMETER_SHARE
    out = cov.copy()
    out[moved, :] = np.nan
    out[:, moved] = np.nan
    return out


def unidentified_share(gradient: np.ndarray, basis: np.ndarray | None) -> np.ndarray:
    """Share of the squared norm of each gradient (the last axis: parameters) in the
    unidentified subspace, in ``[0, 1]`` (0 without a basis).

    Examples
    --------
    >>> unidentified_share(np.array([[1.0, 0.0], [1.0, 1.0]]), np.array([[0.0], [1.0]]))
    array([0. , 0.5])
    """
    g = np.asarray(gradient, dtype=float)
    if basis is None or basis.shape[1] == 0:
        return np.zeros(g.shape[:-1])
    total = np.sum(g**2, axis=-1)
    inside = np.sum((g @ basis) ** 2, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, inside / np.where(total > 0, total, 1.0), 0.0)
