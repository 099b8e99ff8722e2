r"""A drop-in for ``filterpy.kalman.KalmanFilter`` with the Masreliez–Martin robust update.

Spec §6 (thesis T 108–115): for a vector measurement the innovation is whitened with the
Cholesky factor of its covariance and ψ acts per component::

    y = z − H x,        S = H P Hᵀ + R = L Lᵀ,       r = L⁻¹ y
    ỹ = L ψ(r),         W = diag(w_i),  w_i = ψ(r_i) / r_i
    K = P Hᵀ S⁻¹,       x ← x + K ỹ,                P ← P − K L W Lᵀ Kᵀ

With ``W = I`` the covariance update is the Kalman one, ``P − K S Kᵀ``; with weights in
``[0, 1]`` (every monotone or redescending ψ) it lies between that and the prior, so it
stays symmetric positive semi-definite: writing ``G = L⁻¹ H P``,
``P − Gᵀ W G ⪰ P − Gᵀ G ⪰ 0``.

``psi="imq"`` is not such a ψ but WoLF-IMQ's update (Duran-Martin et al. 2024): the
Kalman update with ``R / w²``, ``w = (1 + yᵀ R⁻¹ y / c²)^(-1/2)`` the IMQ weight of the
innovation (the class docstring's Notes).

Rejection guard: a redescending ψ (and WoLF's weight, which redescends smoothly) gives
gross innovations no influence at all, so a filter that has lost the track (a bad start,
a manoeuvre the model does not know) rejects the *good* measurements as well, forever; a
bounded monotone ψ (Huber) keeps a pull towards the data but follows a manoeuvre only at
a bounded rate. After
``max_rejections`` consecutive non-missing measurements with a component weight
``w_i < 1/2`` (``REJECTION_WEIGHT``: the measurement is discounted by more than half;
for Huber's ψ ``|r_i| > 2b``; good data do this with probability about 1 % per
component, a lost track every time) the filter re-acquires: it goes back to the prior
``(x₁, P₁)`` of the run's first measurement, replaces ``P₁`` by ``γ diag(P₁)`` with
``γ = max_i y_i² / (H P₁ Hᵀ)_ii`` (at least 1, ``y`` the current innovation: the offset
to re-acquire), and replays the run's predicts and robust updates (recorded while the run
lasts, at most ``max_rejections`` updates). The inflated start accepts the measurements
(weights near 1), so the measured part of the state is re-initialised from them and the
unmeasured part (a velocity) is re-learnt from the run instead of from the measurements
still to come; outliers inside the run are still down-weighted. The correlations of
``P₁`` are dropped: kept, the position-velocity correlation of a tracker would read the
offset of the lost track as a velocity error. A replay that accepts (every component
weight at least 1/2) no more than half of the run's measurements is a false alarm
(independent outliers in a row are no track either): the filter keeps its state and
starts a new run. With ``psi="imq"`` the inflated ``P`` does not raise the weights
(WoLF's weight is of ``yᵀ R⁻¹ y``, blind to ``P``): a replay accepts only when its first,
inflated-gain update brings the track within ``c``, and otherwise WoLF's own pull
``≈ c² / |r|`` per measurement brings it back. Each re-acquisition is warned about
(:class:`robustid.DivergenceWarning`), counted in ``n_resets`` and recorded in
``divergence_events``.
"""

from __future__ import annotations

import math
import numbers
import warnings

import numpy as np
from filterpy.common import reshape_z
from filterpy.kalman import KalmanFilter
from scipy.linalg import solve_triangular

from .._checks import MAX_ORDER, as_covariance, check_nonnegative, check_order
from .._linalg import cholesky_lower
from ..online.checkpoint import Checkpointable
from ..online.divergence import REASONS, REJECTING, DivergenceWarning
from ..robust._kernels import psi_weight_kernel
from ..robust.psi import IMQ, as_kernel_spec, as_norm, psi_weight
from ._robust_kf_kernel import _robust_update_kernel

__all__ = ["RobustKalmanFilter"]

#: The ψ of ``RobustKalmanFilter(dim_x, dim_z)``: Hampel's tanh ψ, ``r = 4, k = 5``
#: (why: the class docstring's Notes); ``psi=None`` is filterpy's update.
DEFAULT_PSI = "hampel_tanh"
#: The ``c`` of ``psi="imq"``, WoLF-IMQ's update (the class docstring's Notes): 97.2 %
#: efficiency at the normal for a scalar measurement (96.6 % for two components).
WOLF_C = 3.0
#: ``max_rejections`` of every ψ when left at ``"auto"`` (None for ``psi=None``).
DEFAULT_MAX_REJECTIONS = 6
#: A measurement counts as rejected when one of its component weights is below this.
REJECTION_WEIGHT = 0.5


def _is_missing(z) -> bool:
    """None, or any non-finite component (NaN, ±inf)."""
    if z is None:
        return True
    try:
        values = np.asarray(z, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"z must be None or a numeric measurement, got {type(z).__name__}"
        ) from None
    return not bool(np.all(np.isfinite(values)))


class RobustKalmanFilter(KalmanFilter, Checkpointable):
    r"""``filterpy.kalman.KalmanFilter`` with a robust measurement update (:ref:`theory-baselines`).

    Same constructor, attributes and methods as filterpy's class (``predict``,
    ``update``, ``batch_filter``, ``rts_smoother``, ``get_prediction``, ``get_update``,
    ``residual_of``, ``log_likelihood``, ``likelihood``, ``mahalanobis``,
    ``test_matrix_dimensions``, ``x_prior`` / ``x_post``, :class:`filterpy.common.Saver`
    …). Only :meth:`update` and :meth:`get_update` change: with ``psi=None`` they are
    filterpy's own (bit-identical results), with a ψ — by default Hampel's tanh ψ
    (Notes) — they apply the Masreliez–Martin update of the module docstring,

    .. math::

        r = L^{-1} (z - H x), \quad L L^T = S = H P H^T + R, \quad
        x^+ = x + K L\,ψ(r), \quad P^+ = P - K L W L^T K^T,

    with ``K = P Hᵀ S⁻¹`` and ``W = diag(ψ(r_i) / r_i)``; with ``psi="imq"`` (or any
    :class:`~robustid.IMQ` instance) WoLF-IMQ's update instead (Notes),

    .. math::

        w^2 = \frac{c^2}{c^2 + y^T R^{-1} y}, \quad y = z - H x, \quad
        K_w = P H^T (H P H^T + R / w^2)^{-1}, \quad
        x^+ = x + K_w y, \quad P^+ = P - K_w H P.

    ``y``, ``S``, ``SI`` and ``K``
    keep filterpy's meaning (raw innovation, its covariance, inverse, gain), so
    ``log_likelihood`` and ``mahalanobis`` describe the raw measurement.
    ``update_sequential``, ``update_correlated`` and ``update_steadystate`` are
    filterpy's, not robustified.

    Parameters
    ----------
    dim_x, dim_z, dim_u : int
        As for filterpy's ``KalmanFilter``.
    psi : str, None or statsmodels RobustNorm, optional
        Influence function, as for :class:`~robustid.RobustPLID` (``"huber"``,
        ``"hampel_tanh"``, ``"reject"``, any RobustNorm), or ``"imq"``: WoLF-IMQ's update
        with ``IMQ(c=3)`` (``WOLF_C``; an :class:`~robustid.IMQ` instance sets another
        ``c``, in units of the measurement noise). Default ``"hampel_tanh"``
        (``DEFAULT_PSI``): :class:`~robustid.HampelTanh` with ``r = 4, k = 5``, chosen in
        the Notes. ``None``, passed explicitly: filterpy's ordinary Kalman filter,
        bit-identical (CI runs filterpy's own ``test_kf.py`` against
        ``RobustKalmanFilter(..., psi=None)``).
    max_rejections : int, None or "auto", optional
        Rejection guard (module docstring): re-acquire after this many consecutive
        non-missing measurements with a component weight below ``REJECTION_WEIGHT``
        (1/2; for ``psi="imq"``: ``w² < 1/2``, ``yᵀ R⁻¹ y > c²``). ``"auto"`` (default):
        6 for every ψ, None (off) for ``psi=None`` (the weights are 1). On for Huber's ψ
        too: it never rejects fully, but after a manoeuvre its bounded ψ follows at a
        bounded rate (on the tracker of
        ``benchmarks/tracking.py``, a 10 m/s step in velocity left Huber 20 m behind
        100 steps later). None switches the guard off. The price: a burst of outliers
        longer than ``max_rejections`` that is consistent with a track is taken for one
        and followed. Independent outliers in a row (6 in a row: ``6e-5`` per step at
        20 % outliers) are not: their replay still rejects at least half of them and
        the track is kept. False alarms on good data (six discounted measurements in a
        row: about ``5e-8`` per step for Huber's ψ on a 2-D measurement, but ``1e-3``
        for hard rejection at ``b = 1.4``, which rejects 16 % of the good components:
        raise its ``b`` to 2.5–3.5, or ``max_rejections``) cost little: the run is
        replayed with a larger ``P``.

    Attributes
    ----------
    norm : RobustNorm or None
        The resolved ψ.
    max_rejections : int or None
        The resolved guard setting.
    weights : ndarray (dim_z,)
        Per-component weights ``w_i`` of the last update (ones for ``psi=None``, zeros
        after a missing measurement; WoLF's ``w²`` in every component for ``psi="imq"``).
    n_missing : int
        Number of missing measurements (None, or any NaN / ±inf component, or an
        innovation ``z − H x`` that overflows) met by :meth:`update`; those updates are
        skipped exactly like filterpy's ``update(None)`` and are not counted as
        rejections. A whitened component ``r_i = ±inf`` whose ψ is not finite is
        rejected (``w_i = 0``).
    n_samples : int
        Number of :meth:`update` calls (missing measurements included).
    n_resets : int
        Number of re-acquisitions by the rejection guard.
    divergence_events : list of (int, str)
        ``(sample index, "rejecting")`` of each re-acquisition; the index counts the
        :meth:`update` calls from 0.

    Warns
    -----
    DivergenceWarning
        At each re-acquisition.

    Notes
    -----
    The default ψ. The innovation is whitened by the model's own ``S``, so its scale is
    known, not estimated from the data: gross errors cannot inflate it, and the
    conservative constants of location estimation with an estimated scale are not
    needed. What decides is the asymptotic variance of the ψ at a Gaussian with a
    fraction ``ε`` of gross errors (far beyond any rejection point),
    ``V = [(1 − ε) E_Φ ψ² + ε ψ(∞)²] / [(1 − ε) E_Φ ψ']²``: a filter that uses ψ is,
    in steady state and roughly, a Kalman filter with ``R`` scaled by ``V``, and on a
    constant-velocity tracker the position RMSE scales as ``V^(3/8)``. A monotone ψ
    gives every gross error its bound ``ψ(∞)`` as pull; Huber's ψ minimises ``V`` among
    monotone ψ with a given bound, and its best ``b`` (1.40 at ``ε = 5 %``, Huber's minimax
    constant; 0.86 at 20 %) still gives ``V = 1.256`` (2.05 at 20 %), against
    ``1 / (1 − ε) = 1.053`` (1.25) for a ψ that gives gross errors no influence: about
    7 % more RMSE (20 % at 20 %), whatever the tuning (on ``benchmarks/tracking.py``
    Huber's ψ is 7 % behind Hampel's at 5 %, and no ``b`` of its grid, the 95 %-efficient
    1.345 included, comes within 5 % of the best-tuned WoLF-IMQ). The M-estimator IMQ
    ψ ``c x / sqrt(c² + x²)`` (:class:`~robustid.IMQ` in :class:`~robustid.RobustPLID`)
    is monotone too and does worse: ``V = 1.309`` at its best ``c = 0.96``, 1.337 at
    ``c = 1.4`` (9 % more RMSE). WoLF-IMQ is not that ψ, and ``psi="imq"`` is WoLF-IMQ:
    it weights the log-likelihood by the IMQ weight *squared*, i.e. the update is the
    Kalman one with ``R / w²`` (for ``R = σ² I`` exactly the paper's filter with
    ``c_WoLF = c σ``), and its effective ψ, for an innovation dominated by ``R``, is
    Cauchy's, ``c² x / (c² + x²)``, which redescends like ``c² / x``. Its ``c`` is set
    by the efficiency at the normal: ``c = 3`` (``WOLF_C``) gives 97.2 % for a scalar
    measurement and 96.6 % for two components (the 95 % of the convention would be
    ``c = 2.385``), the efficiency of the default Hampel ψ (96.9 %), and puts the
    maximum pull, ``ψ(c) = c / 2``, at 3 σ; far outliers keep a pull of ``c² / |x|``
    (0.13 for a 70 σ one). So the default redescends: Hampel's tanh ψ is, among ψ that reject
    beyond ``r``, the one of least variance at the Gaussian for a bounded
    change-of-variance sensitivity ``k`` (Hampel, Rousseeuw & Ronchetti 1981); ``r = 4``
    (the thesis' tuning) rejects a good whitened component with probability ``6e-5`` and
    gives an efficiency of 96.9 % at the Gaussian (Huber's ``b = 1.4``: 95.5 %), about
    1 % of RMSE on clean data. The price of redescending is the breakdown of a filter, a
    lost track: a prediction far off rejects the good measurements too, hence the
    rejection guard, on by default.

    Checkpoints (:meth:`to_dict` / :meth:`from_dict`, pickle) keep the model matrices
    ``F, H, Q, R, B, M``, ``alpha``, the state, the guard's setting and run, and the
    diagnostics; the ``inv`` function is filterpy's default after :meth:`from_dict`.

    Start-up: give ``P`` (filterpy's default is the identity) at least the squared
    error of the initial state, as for any Kalman filter; a robust ψ reads a too small
    ``P`` as "the measurements are outliers".

    References
    ----------
    .. [1] C. J. Masreliez and R. D. Martin, "Robust Bayesian estimation for the linear
       model and robustifying the Kalman filter", *IEEE Transactions on Automatic Control*
       22 (3), 361–371, 1977.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RobustKalmanFilter
    >>> kf = RobustKalmanFilter(dim_x=2, dim_z=1, psi="huber")
    >>> kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    >>> kf.H = np.array([[1.0, 0.0]])
    >>> kf.x = np.array([[0.0], [1.0]])
    >>> kf.Q *= 1e-4
    >>> for z in [1.0, 2.0, 3.0, 1000.0]:
    ...     kf.predict()
    ...     kf.update(z)
    >>> bool(kf.weights[0] < 0.01), round(float(kf.x[0, 0]), 1)  # filterpy's: 565.5
    (True, 5.2)
    >>> RobustKalmanFilter(dim_x=2, dim_z=1).norm  # the default ψ
    HampelTanh(r=4.0, k=5.0)

    A redescending ψ with the guard: started 50 away with a small ``P``, it rejects
    everything, then re-acquires (with ``max_rejections=None`` it ends 40 away).

    >>> import warnings
    >>> from robustid import DivergenceWarning
    >>> kf = RobustKalmanFilter(dim_x=2, dim_z=1, psi="hampel_tanh")
    >>> kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    >>> kf.H = np.array([[1.0, 0.0]])
    >>> kf.x = np.array([[50.0], [1.0]])
    >>> kf.Q *= 1e-4
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", DivergenceWarning)
    ...     for k in range(1, 31):
    ...         kf.predict()
    ...         kf.update(float(k))
    >>> kf.max_rejections, kf.n_resets, kf.divergence_events
    (6, 1, [(5, 'rejecting')])
    >>> abs(float(kf.x[0, 0]) - 30.0) < 0.5
    True
    """

    # guard internals and the event list live in slots, not in ``__dict__``: filterpy's
    # Saver records every ``__dict__`` entry and property, and ``to_array`` cannot stack
    # tuples, lists of varying length or ``None``-or-tuple values
    __slots__ = ("_spec", "_wolf", "_n_rejected", "_run_start", "_run", "divergence_events")

    _checkpoint_config = {
        "dim_x": "dim_x",
        "dim_z": "dim_z",
        "dim_u": "dim_u",
        "psi": "norm",
        "max_rejections": "max_rejections",
    }
    _checkpoint_state = (
        *("x", "P", "Q", "B", "F", "H", "R", "M", "_alpha_sq", "z", "K", "y", "S", "SI"),
        *("x_prior", "P_prior", "x_post", "P_post"),
        *("_log_likelihood", "_likelihood", "_mahalanobis", "weights", "n_missing"),
        *("n_samples", "n_resets", "divergence_events", "_n_rejected", "_run_start", "_run"),
    )

    def __init__(
        self, dim_x: int, dim_z: int, dim_u: int = 0, *, psi=DEFAULT_PSI, max_rejections="auto"
    ):
        dim_x = check_order(dim_x, "dim_x", maximum=MAX_ORDER)
        dim_z = check_order(dim_z, "dim_z", maximum=MAX_ORDER)
        if isinstance(dim_u, bool) or not isinstance(dim_u, int | np.integer):
            raise TypeError(f"dim_u must be an integer >= 0, got {dim_u!r}")
        if not 0 <= dim_u <= MAX_ORDER:
            raise ValueError(f"dim_u must be an integer in [0, {MAX_ORDER}], got {dim_u}")
        super().__init__(dim_x, dim_z, int(dim_u))
        named_imq = isinstance(psi, str) and psi.lower() == "imq"
        self.norm = IMQ(WOLF_C) if named_imq else as_norm(psi)
        self.max_rejections = _resolve_max_rejections(max_rejections, self.norm)
        self._wolf = type(self.norm) is IMQ  # the IMQ weight weights the likelihood
        spec = as_kernel_spec(self.norm) if self.norm is not None else None
        self._spec = None if spec is None else (spec[0], tuple(float(v) for v in spec[1]))
        self.weights = np.ones(dim_z)
        self.n_missing = 0
        self.n_samples = 0
        self.n_resets = 0
        self.divergence_events: list[tuple[int, str]] = []
        self._n_rejected = 0  # current run of rejected non-missing measurements
        self._run_start = None  # (x, P) prior of the run's first measurement
        self._run: list[tuple] = []  # the run's predicts and updates, for the replay

    def _psi(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(ψ(r_i), w_i)`` per component (compiled for the built-in ψ family)."""
        if self._spec is not None:
            code, params = self._spec
            out = [psi_weight_kernel(code, params, ri) for ri in r.tolist()]
        else:
            out = [psi_weight(self.norm, ri) for ri in r.tolist()]
        psi_r, w = np.array(out).T
        return psi_r, w

    def _robust_step(self, z, R, H, P=None, x=None):
        """``(x, P, y, S, SI, K, z, weights)`` of the robust update, without storing."""
        if R is None:
            R = self.R
        elif np.isscalar(R):
            R = np.eye(self.dim_z) * R
        if H is None:
            H = self.H
        if P is None:
            P = self.P
        if x is None:
            x = self.x
        # filterpy reshapes z only when H is None (its batch_filter always passes H, so
        # a 1-D z row would broadcast against H x); the robust step always reshapes it
        z = reshape_z(z, self.dim_z, x.ndim)
        y = z - H @ x
        PHT = P @ H.T
        S = H @ PHT + R
        SI = self.inv(S)
        K = PHT @ SI
        L = _cholesky(S)
        r = _forward_solve(L, y.reshape(self.dim_z))
        psi_r, w = self._psi(r)
        if (w == 1.0).all():  # every component accepted as is: the Kalman update
            P_new = P - K @ PHT.T  # K S Kᵀ = K L Lᵀ Kᵀ = P Hᵀ S⁻¹ H P
            x_new = x + K @ y
        else:
            lost = ~np.isfinite(psi_r)  # r_i = ±inf with a ψ that is not finite there
            psi_r[lost], w[lost] = 0.0, 0.0
            w = np.where(w > 0.0, np.minimum(w, 1.0), 0.0)
            KL = K @ L
            P_new = P - (KL * w) @ KL.T
            x_new = x + (KL @ psi_r).reshape(x.shape)
        P_new = 0.5 * (P_new + P_new.T)
        return x_new, P_new, y, S, SI, K, z, w

    def _wolf_step(self, z, R, H, P=None, x=None):
        """``(x, P, y, S, SI, K, z, weights)`` of WoLF-IMQ's update (class Notes).

        ``w² = c² / (c² + yᵀ R⁻¹ y)`` of the prior's innovation; the Kalman update with
        ``R / w²``, written as ``K_w = w² P Hᵀ (w² H P Hᵀ + R)⁻¹``,
        ``x⁺ = x + K_w y``, ``P⁺ = P − K_w H P`` (finite as ``w² → 0``: no update).
        ``S``, ``SI``, ``K`` are filterpy's (of ``R``); the weights are ``w²`` per component.
        """
        R = self.R if R is None else (np.eye(self.dim_z) * R if np.isscalar(R) else R)
        H = self.H if H is None else H
        P = self.P if P is None else P
        x = self.x if x is None else x
        R = np.broadcast_to(np.asarray(R, dtype=float), (self.dim_z, self.dim_z))
        z = reshape_z(z, self.dim_z, x.ndim)
        y = z - H @ x
        yf = y.reshape(self.dim_z)
        LR = np.zeros((self.dim_z, self.dim_z))
        if not cholesky_lower(np.ascontiguousarray(R), LR):
            raise np.linalg.LinAlgError(  # a ValueError too
                "psi='imq' (WoLF-IMQ) weights the innovation by R⁻¹: R must be positive "
                "definite (a scalar assigned to R fills every entry, as in filterpy)"
            )
        with np.errstate(over="ignore"):  # an absurd innovation: d² = inf, w² = 0
            r = _forward_solve(LR, yf)
            d2 = float(r @ r)
        c2 = self.norm.c**2
        w2 = c2 / (c2 + d2) if math.isfinite(d2) else 0.0
        PHT = P @ H.T
        S = H @ PHT + R
        SI = self.inv(S)
        K = PHT @ SI
        Kw = w2 * np.linalg.solve(w2 * (H @ PHT) + R, PHT.T).T
        P_new = P - Kw @ PHT.T
        return x + Kw @ y, 0.5 * (P_new + P_new.T), y, S, SI, K, z, np.full(self.dim_z, w2)

    def predict(self, u=None, B=None, F=None, Q=None) -> None:
        """filterpy's predict; during a run of rejections it is also recorded for the guard.

        Parameters
        ----------
        u, B, F, Q : optional
            As in filterpy.
        """
        super().predict(u=u, B=B, F=F, Q=Q)
        if self._n_rejected:
            F = self.F if F is None else F
            Q = self.Q if Q is None else (np.eye(self.dim_x) * Q if np.isscalar(Q) else Q)
            B = self.B if B is None else B
            u = None if u is None else np.array(u, dtype=float)
            B = None if B is None else np.array(B, dtype=float)
            entry = ("predict", np.array(F, float), np.array(Q, float), B, u, self._alpha_sq)
            self._run.append(entry)

    def update(self, z, R=None, H=None) -> None:
        """Measurement update: filterpy's with ``psi=None``, else Masreliez–Martin.

        Parameters
        ----------
        z : array_like (dim_z,) or (dim_z, 1), scalar, or None
            The measurement; None or any NaN / ±inf component: missing (no update).
        R, H : optional
            Per-call overrides, as in filterpy.

        Warns
        -----
        DivergenceWarning
            When the rejection guard re-acquires the track.
        """
        R, H = self._check_overrides(R, H)
        self.n_samples += 1
        if self.norm is None:
            if _is_missing(z) or not self._innovation_finite(z, H):
                self._missing()
                return
            self.weights = np.ones(self.dim_z)
            super().update(z, R=R, H=H)
            return
        step = self._step(z, R, H)
        if step is None:
            self._missing()
            return
        if self.max_rejections is not None:
            if step[7].min() < REJECTION_WEIGHT:
                if self._n_rejected == 0:  # a run starts: keep its prior for a replay
                    self._run_start, self._run = (self.x.copy(), self.P.copy()), []
                self._run.append(("update", np.array(z, dtype=float), R, H))  # z may be reused
                self._n_rejected += 1
                if self._n_rejected >= self.max_rejections:
                    step = self._reacquire(step, H)
            elif self._n_rejected:
                self._n_rejected, self._run_start, self._run = 0, None, []
        self._log_likelihood = self._likelihood = self._mahalanobis = None
        self.x, self.P, self.y, self.S, self.SI, self.K, z, self.weights = step
        self.z = z.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    def _missing(self) -> None:
        """A missing measurement: filterpy's ``update(None)``, counted, weights 0."""
        self.n_missing += 1
        self.weights = np.zeros(self.dim_z)
        super().update(None)

    def _step(self, z, R, H, P=None, x=None):
        """The robust update's tuple (see :meth:`_robust_step`), or None if ``z`` is missing.

        The built-in ψ family (and WoLF's update) with filterpy's default ``inv`` runs
        compiled (:func:`_robust_update_kernel`, the same arithmetic up to rounding);
        anything else, and a non positive definite ``S`` or ``R`` (for the errors), runs
        :meth:`_robust_step` (:meth:`_wolf_step`).
        """
        if z is None:
            return None
        if self._spec is not None and self.inv is np.linalg.inv:
            zf = _flat_measurement(z, self.dim_z)
            H = self.H if H is None else H
            if R is None:
                R = self.R
            elif np.isscalar(R):
                R = np.eye(self.dim_z) * R
            m, n = self.dim_z, self.dim_x
            R = np.asarray(R, dtype=float)
            if R.shape != (m, m):
                R = np.broadcast_to(R, (m, m))  # a scalar self.R, as filterpy's S = HPHᵀ + R
            P = self.P if P is None else P
            x0 = self.x if x is None else x
            status, x, P, y, S, SI, K, w = _robust_update_kernel(
                np.asarray(x0, dtype=float).reshape(n),
                np.ascontiguousarray(P, dtype=float),
                zf,
                np.ascontiguousarray(H, dtype=float),
                np.ascontiguousarray(R),
                *self._spec,
                self._wolf,
            )
            if status == 1:
                return None
            if status == 0:
                shape = (m, 1) if x0.ndim == 2 else (m,)
                return x.reshape(x0.shape), P, y.reshape(shape), S, SI, K, zf.reshape(shape), w
            x = x0
        if _is_missing(z) or not self._innovation_finite(z, H, x):
            return None
        return (self._wolf_step if self._wolf else self._robust_step)(z, R, H, P, x)

    def _reacquire(self, current, H):
        """Rejection guard: replay the run from its first prior, with ``P = γ diag(P)``.

        ``current`` is the robust update tuple of the current measurement (see
        :meth:`_robust_step`). Returns the replay's update tuple of it; or ``current``
        itself when the replay accepts no more than half of the run (a false alarm: the
        run's measurements are no track either, e.g. independent outliers), and the run
        starts afresh.
        """
        H = self.H if H is None else H
        y = current[2]
        x, P = self._run_start
        hph = np.einsum("ij,jk,ik->i", H, P, H)  # diag(H P Hᵀ) at the start of the run
        y2 = y.reshape(self.dim_z) ** 2  # the current innovation: the offset to re-acquire
        ok = hph > 0.0
        gamma = max(1.0, float((y2[ok] / hph[ok]).max())) if ok.any() else 1.0
        if not math.isfinite(gamma):
            gamma = 1.0
        P = np.diag(np.diag(P) * gamma)
        if not ok.any():  # P blind to the measurement
            P += np.eye(self.dim_x) * float(y2.sum())
        step, updates, accepted = None, 0, 0
        for entry in self._run:
            if entry[0] == "predict":
                _, F, Q, B, u, alpha_sq = entry
                x = F @ x + np.dot(B, u) if B is not None and u is not None else F @ x
                P = alpha_sq * (F @ P @ F.T) + Q
            else:
                step = self._step(entry[1], entry[2], entry[3], P=P, x=x)
                if step is not None:
                    x, P = step[0], step[1]
                    updates += 1
                    accepted += bool(step[7].min() >= REJECTION_WEIGHT)
        self._n_rejected, self._run_start, self._run = 0, None, []
        if 2 * accepted <= updates:
            return current
        k = self.n_samples - 1
        self.n_resets += 1
        self.divergence_events.append((k, REASONS[REJECTING]))
        warnings.warn(
            f"{type(self).__name__} lost the track: {self.max_rejections} consecutive "
            f"measurements rejected up to sample {k}; re-acquired from the start of the run "
            f"with P inflated {gamma:.3g}x",
            DivergenceWarning,
            stacklevel=3,
        )
        return step

    def _check_overrides(self, R, H):
        """Validated per-call ``R`` (scalar or (dim_z, dim_z)) and ``H`` (dim_z, dim_x)."""
        if R is not None:
            R = as_covariance(R, self.dim_z, "R") if np.ndim(R) else check_nonnegative(R, "R")
        if H is not None:
            try:
                H = np.array(H, dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"H must be a numeric ({self.dim_z}, {self.dim_x}) array") from None
            if H.shape != (self.dim_z, self.dim_x) or not np.isfinite(H).all():
                raise ValueError(
                    f"H must be a finite ({self.dim_z}, {self.dim_x}) array, got shape {H.shape}"
                )
        return R, H

    def _innovation_finite(self, z, H, x=None) -> bool:
        """False when ``z − H x`` overflows (a finite but absurd measurement)."""
        H = self.H if H is None else H
        x = self.x if x is None else x
        with np.errstate(all="ignore"):
            y = reshape_z(z, self.dim_z, x.ndim) - H @ x
        return bool(np.all(np.isfinite(y)))

    def get_update(self, z=None):
        """``(x, P)`` of :meth:`update` with ``z``, without altering the filter.

        Parameters
        ----------
        z : array_like, scalar or None
            None or a missing measurement returns the current ``(x, P)``.

        Returns
        -------
        x : ndarray (dim_x, 1)
        P : ndarray (dim_x, dim_x)
        """
        if self.norm is None:
            if _is_missing(z) or not self._innovation_finite(z, None):
                return self.x, self.P
            return super().get_update(z)
        step = self._step(z, None, None)
        return (self.x, self.P) if step is None else step[:2]

    def __repr__(self) -> str:
        psi = "None" if self.norm is None else repr(self.norm)
        return (
            f"{super().__repr__()}\npsi = {psi}\nmax_rejections = {self.max_rejections}"
            f"\nn_missing = {self.n_missing}\nn_resets = {self.n_resets}"
        )


def _resolve_max_rejections(value, norm) -> int | None:
    """``max_rejections`` as an int >= 1 or None; ``"auto"``: by whether ψ rejects."""
    if isinstance(value, str) and value == "auto":
        return None if norm is None else DEFAULT_MAX_REJECTIONS
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"max_rejections must be an integer >= 1, None or 'auto', got {value!r}")
    return int(value)


def _cholesky(S: np.ndarray) -> np.ndarray:
    """Lower Cholesky factor of the innovation covariance (:func:`robustid._linalg.cholesky_lower`).

    A LinAlgError (a ValueError) naming S for anything not positive definite.
    """
    L = np.zeros(S.shape)
    if not cholesky_lower(np.ascontiguousarray(S, dtype=float), L):
        raise np.linalg.LinAlgError(  # a ValueError too
            "the innovation covariance S = H P Hᵀ + R is not positive definite: check P "
            "and R (a scalar assigned to P or R fills every entry, as in filterpy)"
        )
    return L


def _forward_solve(L: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``L⁻¹ y`` for the lower-triangular ``L``; closed form for 1×1 and 2×2."""
    m = L.shape[0]
    if m == 1:
        return y / L[0, 0]
    if m == 2:
        r0 = y[0] / L[0, 0]
        return np.array([r0, (y[1] - L[1, 0] * r0) / L[1, 1]])
    return solve_triangular(L, y, lower=True)


def _flat_measurement(z, dim_z: int) -> np.ndarray:
    """``z`` as a float (dim_z,) array, accepting filterpy's shapes (scalar, row, column)."""
    try:
        arr = np.asarray(z, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"z must be None or a numeric measurement, got {type(z).__name__}"
        ) from None
    if arr.size == dim_z and (arr.ndim < 2 or (arr.ndim == 2 and 1 in arr.shape)):
        return arr.reshape(dim_z)
    return np.asarray(reshape_z(arr, dim_z, 1), dtype=float)  # filterpy's error
