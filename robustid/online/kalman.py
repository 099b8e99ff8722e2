r"""The Kalman-filter parameter estimator (:ref:`theory-baselines`), on
``filterpy.kalman.KalmanFilter``.

Random-walk parameters observed through the ARX regressor:

.. math:: \theta_{k+1} = \theta_k + w_k,\ w_k \sim N(0, Q_\theta), \qquad
          z[k+1] = \varphi_k^\top \theta_k + v,\ v \sim N(0, R),

i.e. a Kalman filter with ``F = I``, ``Q = Q_θ`` and the time-varying measurement matrix
``H_k = φ_kᵀ``. The filter is filterpy's own (held, with ``H`` set per step), so the
comparison is against the real library. With ``Q_θ = 0`` it is RLS with ``λ = 1`` and
``P`` scaled by ``R``: with ``R = 1`` the two coincide.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from .._checks import as_covariance, check_positive
from ..model import esr
from ._arx import ARXIdentifier, initial_theta, sane_step

__all__ = ["KalmanParameterEstimator"]


class KalmanParameterEstimator(ARXIdentifier):
    r"""Kalman filter on random-walk ARX parameters, ``H_k = φ_kᵀ`` (:ref:`theory-baselines`).

    Parameters
    ----------
    order : int or robustid.model.esr.Structure
        Model order ``n`` >= 1; ``θ`` has ``p = n (1 + m)`` entries. A structure
        (without offset) in its place carries ``dim_u`` and ``delay``; given as well,
        these must agree with it.
    dim_u : int
        Number of inputs ``m`` (keyword only, like every argument below).
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0`` of the ARX regressor (:ref:`theory-real-plant`; 0: a
        direct feedthrough, :ref:`theory-every-plant`, whose ``update`` needs ``u[k]``).
    Q_theta : float or array_like (p, p)
        Random-walk covariance ``Q_θ`` (0: constant parameters).
    R : float
        Variance of the equation error (> 0).
    P0 : float or array_like (p, p)
        Initial covariance (positive scalar times ``I`` or a positive definite matrix).
    theta0 : array_like (p,) or control.TransferFunction, optional
        Initial parameters ``[a1 … an, b_1 (n), …, b_m (n)]``; zeros by default.
    dt : float
        Sample time of :attr:`tf`.

    Attributes
    ----------
    kf : filterpy.kalman.KalmanFilter
        The filter (``dim_x = p``, ``dim_z = 1``); its ``x`` is ``θ_arx = [-a1 … -an,
        b_1, …, b_m]``. :meth:`update` sets ``kf.H = φᵀ`` and calls ``kf.update``;
        :meth:`predict` calls ``kf.predict()`` (the random walk) once per sample.
    x, P : ndarray
        ``kf.x`` and ``kf.P``.
    weight, n_missing, n_rows
        See :class:`~robustid.baselines.ARXIdentifier`.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import KalmanParameterEstimator
    >>> from robustid.data.simulation import intro_plant, simulate
    >>> data = simulate(intro_plant(), 500, noise_variance=0.0, random_state=0)
    >>> kpe = KalmanParameterEstimator(1, R=0.02)
    >>> _ = kpe.batch_filter(data.z, us=data.u)
    >>> bool(np.allclose(kpe.theta, [-0.8, 0.6], atol=0.05))
    True
    >>> from robustid.model.esr import Structure
    >>> KalmanParameterEstimator(Structure(2, dim_u=2, delay=3)).theta.shape
    (6,)
    """

    _checkpoint_config = {**ARXIdentifier._checkpoint_config, "Q_theta": "kf.Q", "R": "kf.R"}
    _checkpoint_state = (
        *ARXIdentifier._checkpoint_state,
        *("kf.x", "kf.P", "kf.H", "kf.K", "kf.y", "kf.S", "kf.SI", "kf.z"),
        *("kf.x_prior", "kf.P_prior", "kf.x_post", "kf.P_post"),
        *("kf._log_likelihood", "kf._likelihood", "kf._mahalanobis"),
    )

    def __init__(
        self,
        order: int | esr.Structure,
        *,
        dim_u: int = 1,
        delay=1,
        Q_theta=0.0,
        R: float = 1.0,
        P0=1e3,
        theta0=None,
        dt: float = 1.0,
    ):
        super().__init__(order, dt, dim_u=dim_u, delay=delay)
        dim = self._structure.n_theta
        self.kf = KalmanFilter(dim_x=dim, dim_z=1)
        self.kf.Q = as_covariance(Q_theta, dim, "Q_theta")
        self.kf.R = np.array([[check_positive(R, "R")]])
        self.kf.P = as_covariance(P0, dim, "P0", definite=True)
        self.kf.x = initial_theta(theta0, self._structure).reshape(-1, 1)

    @property
    def x(self) -> np.ndarray:
        """``θ_arx`` as a column, shape (p, 1)."""
        return self.kf.x

    @property
    def P(self) -> np.ndarray:
        """Covariance of ``θ_arx``, shape (p, p)."""
        return self.kf.P

    def _step(self, phi: np.ndarray, z: float) -> float | None:
        kf = self.kf
        saved = kf.x.copy(), kf.P.copy(), kf.H
        kf.H = phi.reshape(1, -1)
        with np.errstate(all="ignore"):  # overflow is caught below: the row is skipped
            kf.update(z)
        if not sane_step(kf.x, kf.P):
            kf.x, kf.P, kf.H = saved
            kf.x_post, kf.P_post = kf.x.copy(), kf.P.copy()
            return None
        return 1.0

    def _advance(self, u) -> None:
        """Random-walk time update of ``θ`` and shift of ``z[k]``, ``u[k]`` into ``φ``."""
        super()._advance(u)
        self.kf.predict()

    def __repr__(self) -> str:
        return (f"KalmanParameterEstimator(order={self.order}{self._structure_repr()}, "
                f"R={self.kf.R[0, 0]:g})")
