r"""Recursive least squares on ARX regressors, plain and robust (:ref:`theory-start`,
:ref:`theory-baselines`).

With forgetting factor ``λ ∈ (0, 1]`` (:ref:`theory-baselines`) and the robust step of
:ref:`theory-robust-plid` carried
over to the ARX row ``(φ, z)``::

    d  = λ + φᵀ P φ,            K = P φ / d,            e = z − φᵀ θ̂
    s  = σ √d,  r = e / s,      ẽ = s ψ(r),             w = ψ(r) / r
    θ̂ ← θ̂ + K ẽ,               P ← (P − w K φᵀ P) / λ

With ``psi=None`` (``ψ(r) = r``, ``w = 1``) this is exactly the RLS of :ref:`theory-baselines` and
``σ`` plays no role. ``σ`` is the scale of the equation error ``e``, held fixed (see :class:`RLS`).
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_covariance, check_fraction, check_positive
from ..model import esr
from ..robust._kernels import psd_floor
from ..robust.psi import as_kernel_spec, as_norm, psi_weight
from . import check_inputs
from ._arx import ARXIdentifier, initial_theta, sane_step
from ._rls_kernel import RLSConfig, RLSData, RLSRecords, RLSState, rls_kernel

__all__ = ["RLS"]


class RLS(ARXIdentifier):
    r"""Recursive least squares with forgetting; robust RLS with a ψ (:ref:`theory-baselines`,
    :ref:`theory-robust-plid`).

    Parameters
    ----------
    order : int or robustid.model.esr.Structure
        Model order ``n`` >= 1; ``θ`` has ``n (1 + m) + m0`` entries (``m0``: inputs with
        direct feedthrough). A structure (without offset) in its place carries ``dim_u``
        and ``delay``; given as well, these must agree with it.
    dim_u : int
        Number of inputs ``m`` (keyword only, like every argument below).
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0``: the ARX regressor holds ``u_j[k - nk_j + 1] …``
        (:ref:`theory-real-plant`); :attr:`tf` has the delay poles. ``nk_j = 0`` (direct
        feedthrough) adds ``u_j[k]`` to the row of ``z[k]`` and ``b0_j`` to ``θ``;
        :meth:`update` then needs ``u[k]``.
    forgetting : float
        Forgetting factor ``λ ∈ (0, 1]`` (1: ordinary least squares).
    P0 : float or array_like (p, p)
        Initial covariance (``p = n (1 + m)``): a positive scalar (times ``I``) or a
        positive definite matrix.
    theta0 : array_like (p,) or control.TransferFunction, optional
        Initial parameters ``[a1 … an, b_1 (n), …, b_m (n)]`` (transfer-function order);
        zeros by default.
    psi : None, str or statsmodels RobustNorm, optional
        Influence function, as for :class:`~robustid.RobustPLID` (``"huber"``,
        ``"hampel_tanh"``, ``"reject"``, a RobustNorm); None is least squares.
    dt : float
        Sample time of :attr:`tf`.
    scale : float
        Robust RLS only: the standard deviation ``σ`` of the equation error ``e``, held
        fixed (the counterpart of :class:`~robustid.RobustPLID`'s ``R``; a robust estimate
        is the ``scale`` of :class:`robustid.LTS` on a first window, :ref:`theory-start`).

    Attributes
    ----------
    x : ndarray (p, 1)
        ``θ_arx = [-a1 … -an, b_1, …, b_m]`` (the ARX order of :ref:`theory-start`).
    P : ndarray (p, p)
        Its (normalised) covariance; :attr:`theta_cov` is it in public order.
    K : ndarray (p, 1)
        Last gain ``P φ / d``.
    y : float
        Last residual ``e``.
    weight, n_missing, n_rows
        See :class:`~robustid.baselines.ARXIdentifier`.

    See Also
    --------
    robustid.RobustPLID : Joint state and parameter estimation with the same ψ.
    robustid.PLID : The least-squares PLID.

    Notes
    -----
    The robust step bounds the residual and weights the covariance like the robust
    PLID (:ref:`theory-robust-plid` changes 1–2), and it *cleans the regressor* (change 3): the
    value shifted into ``φ`` is ``z̃ = φᵀθ̂ + ẽ``, not the raw ``z``. In an ARX row an output
    outlier is also a leverage point of the next ``n`` rows; without the cleaning a
    bounded ψ still lets those rows drag ``θ̂`` (Huber RLS breaks down on the thesis'
    introduction example, 20 % outliers of 1000). The start is the weak spot: the
    first ``n`` samples enter ``φ`` unchecked, and while ``P`` is still near a large
    ``P0`` an outlier in ``φ`` looks harmless (``φᵀPφ`` is huge, so ``r`` is small) and
    can lock the estimate in; start from a robust ``theta0`` (:ref:`theory-start`) or on clean
    samples.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RLS
    >>> from robustid.data.simulation import intro_plant, simulate
    >>> data = simulate(intro_plant(), 500, noise_variance=0.0, random_state=0)
    >>> rls = RLS(1)
    >>> _ = rls.batch_filter(data.z, us=data.u)
    >>> bool(np.allclose(rls.theta, [-0.8, 0.6], atol=0.05))
    True
    >>> from robustid.model.esr import Structure
    >>> RLS(Structure(2, dim_u=2, delay=[1, 0])).theta.shape
    (7,)
    """

    _checkpoint_config = {
        **ARXIdentifier._checkpoint_config,
        "forgetting": "forgetting",
        "psi": "norm",
        "scale": "scale",
    }
    _checkpoint_state = (*ARXIdentifier._checkpoint_state, "x", "P", "K", "y")

    def __init__(
        self,
        order: int | esr.Structure,
        *,
        dim_u: int = 1,
        delay=1,
        forgetting: float = 1.0,
        P0=1e3,
        theta0=None,
        psi=None,
        dt: float = 1.0,
        scale: float = 1.0,
    ):
        super().__init__(order, dt, dim_u=dim_u, delay=delay)
        p = self._structure.n_theta
        self.forgetting = check_fraction(forgetting, "forgetting")
        self.P = as_covariance(P0, p, "P0", definite=True)
        self.x = initial_theta(theta0, self._structure).reshape(-1, 1)
        self.norm = as_norm(psi)
        self.scale = check_positive(scale, "scale")
        self.K = np.zeros((p, 1))
        self.y = 0.0

    def _step(self, phi: np.ndarray, z: float) -> float | None:
        theta, P = self.x[:, 0], self.P
        with np.errstate(all="ignore"):  # overflow is caught below: the row is skipped
            Pphi = P @ phi
            d = self.forgetting + float(phi @ Pphi)
            e = z - float(phi @ theta)
            e_bounded, w = e, 1.0
            if self.norm is not None and math.isfinite(d) and math.isfinite(e):
                s = self.scale * math.sqrt(d)
                psi_r, w = psi_weight(self.norm, e / s)
                e_bounded = s * psi_r
            K = Pphi / d
            x = theta + K * e_bounded
            P = (P - w * np.outer(K, Pphi)) / self.forgetting
        if not (math.isfinite(d) and math.isfinite(e) and sane_step(x, P)):
            return None
        if self.norm is not None:
            self._z = z - e + e_bounded  # measurement cleaning (theory: "The robust PLID", T 135)
        self.y = e
        self.x = x.reshape(-1, 1)
        self.P = 0.5 * (P + P.T)
        psd_floor(self.P)
        self.K = K.reshape(-1, 1)
        return w

    def _compiled_batch(self, zs, us):
        """:meth:`~robustid.online.OnlineIdentifier.batch_filter`, compiled for the built-in ψ.

        Same results (to round-off) as the Python loop of ``update`` and ``predict``,
        which runs instead with a ``saver``, ``update_first=False`` or a ψ without a kernel
        (:func:`robustid.robust.psi.as_kernel_spec`); see :mod:`robustid.online._rls_kernel`.

        Examples
        --------
        >>> import numpy as np
        >>> from robustid.data.simulation import intro_plant, simulate
        >>> data = simulate(intro_plant(), 300, random_state=0)
        >>> fast, slow = RLS(1, psi="huber"), RLS(1, psi="huber")
        >>> means = fast.batch_filter(data.z, us=data.u)[0]
        >>> ref = []
        >>> for z, u in zip(data.z, data.u):
        ...     slow.update(z)
        ...     ref.append(slow.x)
        ...     slow.predict(u)
        >>> bool(np.allclose(means, ref, rtol=1e-12, atol=1e-12))
        True
        """
        if as_kernel_spec(self.norm) is None:
            return None
        return self._compiled(zs, us)[:4]

    def _compiled(self, zs, us):
        """The compiled run: ``(means, covs, means_p, covs_p, weights)``."""
        spec = as_kernel_spec(self.norm)
        zs, us = check_inputs(zs, us, self._structure.dim_u)
        N, p = zs.size, self.x.shape[0]
        means, means_p = np.zeros((N, p, 1)), np.zeros((N, p, 1))
        covs, covs_p = np.zeros((N, p, p)), np.zeros((N, p, p))
        weights = np.ones(N)
        records = RLSRecords(means.reshape(N, p), covs, means_p.reshape(N, p), covs_p, weights)
        config = RLSConfig(
            float(self.forgetting),
            self.norm is not None,
            int(spec[0]),
            tuple(float(v) for v in spec[1]),
            float(self.scale),
            np.array(self._structure.lags, dtype=np.int64),
            np.array(self._structure.feedthrough, dtype=np.int64),
        )
        self._load_kernel_state(rls_kernel(config, self._kernel_state(), RLSData(zs, us), records))
        return means, covs, means_p, covs_p, weights

    def _kernel_state(self) -> RLSState:
        """This estimator's state as the kernel's record (fresh arrays)."""
        return RLSState(
            self.x[:, 0].copy(), np.array(self.P, dtype=float, order="C"), self.K[:, 0].copy(),
            self._y_past.copy(), self._u_past.copy(), np.array(self._u_buf, order="C"),
            float(self._z), float(self.weight), float(self.y),
            int(self.n_missing), int(self.n_rows), int(self.n_skipped),
        )  # fmt: skip

    def _load_kernel_state(self, s: RLSState) -> None:
        """Leave on the estimator what the Python loop leaves."""
        self.x, self.P, self.K = s.theta.reshape(-1, 1), s.P, s.K.reshape(-1, 1)
        self._y_past, self._u_past, self._u_buf = s.y_past, s.u_past, s.u_buf
        self._z, self.weight, self.y = s.z_next, s.weight, s.residual
        self.n_missing, self.n_rows, self.n_skipped = s.n_missing, s.n_rows, s.n_skipped
        self._pending = False

    def __repr__(self) -> str:
        psi = "None" if self.norm is None else repr(self.norm)
        return (f"RLS(order={self.order}{self._structure_repr()}, "
                f"forgetting={self.forgetting:g}, psi={psi})")
