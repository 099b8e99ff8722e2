r"""Figures of merit of the thesis' study (:ref:`theory-study`, thesis 5.1.1).

* :func:`parameter_error` — the headline :math:`\log_{10}(\lVert\hat\theta-\theta\rVert /
  \lVert\theta\rVert)`;
* :func:`state_error` — :math:`\lVert \hat x - x \rVert`;
* :func:`covariance_traces` — :math:`\log_{10}` of the traces of the state and parameter
  blocks of ``P``;
* :func:`gain_norms` — norms of the state and parameter parts of the gain.

All accept a single estimate or a whole history (leading axes are kept).
"""

from __future__ import annotations

import control
import numpy as np

from ._checks import check_order
from .model import esr

__all__ = ["parameter_error", "state_error", "covariance_traces", "gain_norms"]


def _theta(value) -> np.ndarray:
    if isinstance(value, control.TransferFunction):
        return np.concatenate(esr.ab_from_tf(value))
    if hasattr(value, "tf") and isinstance(value.tf, control.TransferFunction):
        return np.concatenate(esr.ab_from_tf(value.tf))
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"expected parameters [a, b], a TransferFunction or an estimator, got {value!r}"
        ) from None


def parameter_error(estimate, truth) -> np.ndarray | float:
    r"""Log10 normalised parameter error (:eq:`log-error`, the thesis' headline figure).

    .. math:: \log_{10}(\lVert\hat\theta-\theta\rVert / \lVert\theta\rVert)

    Parameters
    ----------
    estimate : array_like (..., 2n), TransferFunction or estimator with ``.tf``
        Estimated ``[a1 … an, b1 … bn]`` (a history of shape (N, 2n) gives N errors).
    truth : array_like (2n,) or TransferFunction
        True parameters.

    Returns
    -------
    float or ndarray (...)
        ``-inf`` for an exact estimate.

    Examples
    --------
    >>> round(parameter_error([-0.79, 0.6], [-0.8, 0.6]), 6)
    -2.0
    """
    est, true = _theta(estimate), _theta(truth)
    if est.shape[-1] != true.shape[-1]:
        raise ValueError(
            f"estimate has {est.shape[-1]} parameters, truth has {true.shape[-1]}: "
            "identify with the same order as the true plant"
        )
    with np.errstate(divide="ignore"):
        err = np.log10(np.linalg.norm(est - true, axis=-1) / np.linalg.norm(true))
    return float(err) if np.ndim(err) == 0 else err


def state_error(x_hat, x_true) -> np.ndarray | float:
    r"""Euclidean norm of the state error :math:`\lVert\hat x - x\rVert` along the last axis.

    Examples
    --------
    >>> state_error([3.0, 0.0], [0.0, 4.0])
    5.0
    """
    err = np.linalg.norm(np.asarray(x_hat, float) - np.asarray(x_true, float), axis=-1)
    return float(err) if np.ndim(err) == 0 else err


def covariance_traces(P, order: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Log10 traces of the state block ``P_xx`` and the parameter block ``P_θθ``.

    Parameters
    ----------
    P : array_like (..., 3n, 3n)
    order : int

    Returns
    -------
    log_trace_x : float or ndarray (...)
        Base-10 logarithm of the trace of the state block.
    log_trace_theta : float or ndarray (...)
        Base-10 logarithm of the trace of the parameter block.

    Examples
    --------
    >>> import numpy as np
    >>> covariance_traces(np.eye(3), 1)
    (0.0, 0.3010299956639812)
    """
    n = check_order(order)
    P = np.asarray(P, dtype=float)
    if P.shape[-2:] != (3 * n, 3 * n):
        raise ValueError(f"P must have shape (..., {3 * n}, {3 * n}), got {P.shape}")
    diag = np.diagonal(P, axis1=-2, axis2=-1)
    tx = np.log10(diag[..., :n].sum(axis=-1))
    tt = np.log10(diag[..., n:].sum(axis=-1))
    return (float(tx), float(tt)) if np.ndim(tx) == 0 else (tx, tt)


def gain_norms(K, order: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Norms of the state part ``K_x`` and the parameter part ``K_θ`` of the gain.

    Parameters
    ----------
    K : array_like (..., 3n) or (..., 3n, 1)
    order : int

    Examples
    --------
    >>> gain_norms([3.0, 4.0, 0.0], 1)
    (3.0, 4.0)
    """
    n = check_order(order)
    K = np.asarray(K, dtype=float)
    if K.shape[-1] == 1 and K.ndim >= 2 and K.shape[-2] == 3 * n:
        K = K[..., 0]
    if K.shape[-1] != 3 * n:
        raise ValueError(f"K must have 3n = {3 * n} entries on its last axis, got {K.shape}")
    kx = np.linalg.norm(K[..., :n], axis=-1)
    kt = np.linalg.norm(K[..., n:], axis=-1)
    return (float(kx), float(kt)) if np.ndim(kx) == 0 else (kx, kt)
