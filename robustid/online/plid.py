r"""The robust pseudo-linear identifier, with the filterpy ``predict``/``update`` API.

:class:`RobustPLID` is a Kalman-filter-type joint estimator of the observable-canonical
state *and* the transfer-function parameters of a plant (:ref:`theory-esr`,
:ref:`theory-stochastic`, :ref:`theory-robust-plid`, thesis T 13–138), with several inputs, input
delays and an offset if asked for (:ref:`theory-real-plant`, the ESR of
:class:`robustid.model.esr.Structure`). Each sample is processed in the split form of
:ref:`theory-robust-step`::

    update(z):   S = H P Hᵀ + R,  scale = √S,  r = (z − H ŝ) / scale
                 ν̃ = scale ψ(r),  w = ψ(r) / r
                 ŝ⁺ = ŝ + P Hᵀ ν̃ / S,   P⁺ = P − w P Hᵀ H P / S,   z̃ = H ŝ + ν̃
    predict(u):  F = F(z̃, ũ),  F̃ = F + (1 − w) [θ̂a; 0; …] H,  ρ = w
                 C = [−ρ R θ̂a; 0; …]
                 Q_s = blockdiag(Q + (θ̂a θ̂aᵀ + P⁺_aa) ρ² R + Σ_j (θ̂b_j θ̂b_jᵀ + P⁺_bjbj) R_u,  Q_θ)
                 ŝ = F ŝ⁺ + C ν̃ / S
                 P = F̃ P⁺ F̃ᵀ + Q_s − w (F̃ P Hᵀ Cᵀ + C H P F̃ᵀ + C Cᵀ) / S
                 P_θθ ← P_θθ / λ

With ``open_loop_correction=False`` (the thesis exactly) ``F̃ = F`` and ``ρ = 1``; with
``stochastic=False`` (the deterministic PLID of :ref:`theory-esr`) ``C = 0`` and ``Q_s`` keeps only
``Q`` and ``Q_θ``; with ``psi=None`` (least squares) ``w = 1`` and the filter is Hopkins'
stochastic PLID of :ref:`theory-stochastic`.

A missing sample (``z`` NaN, ±inf or None, or a finite ``z`` so absurd that the normalised
innovation ``r`` overflows) is handled as a fully rejected one: ``w = 0``, ``ν̃ = 0``, the
posterior equals the prior and the prediction ``H ŝ`` drives ``F``.

Numerical hygiene: ``S = max(P_nn, 0) + R >= R > 0``; ``P`` is symmetrised after every
predict, and whenever a diagonal entry of the posterior or the prior comes out negative
(round-off, e.g. the deterministic PLID with a tiny ``R`` on noise-free data, where ``P``
collapses by 14 orders of magnitude) ``P`` is replaced by its projection onto the positive
semi-definite cone (eigenvalues clipped at 0, :func:`robustid.robust._kernels.psd_floor`). On
ordinary data that branch is never taken, so results are unchanged.

Divergence guard (:mod:`robustid.online.divergence`): after every predict the prior is checked
and re-initialised (``P = P0``, the last sane ``θ̂`` kept) when it is non-finite or
exploding, or optionally after ``max_rejections`` consecutive rejections; each event is
counted in ``n_resets``, recorded in ``divergence_events`` and warned about.

Delays (:ref:`theory-real-plant`): ``predict(u[k])`` puts the regressor
``ũ_j[k] = u_j[k − nk_j + 1]`` into ``F`` (a small buffer keeps the last ``max(nk) − 1``
inputs; before that many were seen, the first input stands in, as in
:func:`robustid.model.esr.delay_inputs`). With ``offset=True`` the constant ``θc`` is the last
state entry and enters the first plant state (``F[0, -1] = 1``); the stochastic terms ``C``
and ``Q_s`` concern ``θa`` and ``θb`` only.

Direct feedthrough (``nk_j = 0``, :ref:`theory-every-plant`): the constants ``b0_j`` follow
``θb_m`` in ``ŝ`` (identity rows of ``F``) and the measurement row is
``H_k = e_n + Σ_j u_j[k] e_(b0_j)``, so ``update(z, u)`` takes the current input: ``P Hᵀ``,
``S``, the prediction ``H_k ŝ`` and the open-loop correction ``(1 − w) [θ̂a; 0; …] H_k``
use it. The input noise ``R_u`` enters through ``θb`` only (not ``b0_j² R_u`` in ``S``).

The methods below are the readable reference path of the recursion;
:meth:`RobustPLID.batch_filter` and :meth:`RobustPLID.run` run the same recursion over
whole sequences, compiled (:mod:`robustid.online._plid_kernel`) for the built-in ψ family.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import (
    MAX_ORDER,
    as_covariance,
    as_measurement,
    as_vector,
    check_fraction,
    check_nonnegative,
    check_order,
    check_positive,
)
from ..model import esr
from ..robust._kernels import psd_floor
from ..robust.psi import as_kernel_spec, as_norm, psi_weight
from . import OnlineIdentifier, check_inputs, divergence
from ._plid_kernel import (
    KernelConfig,
    KernelData,
    KernelRecords,
    KernelState,
    kernel_for,
    plid_kernel,
)
from .history import RunHistory

__all__ = ["RobustPLID", "PLID"]

_LOG_2PI = math.log(2.0 * math.pi)



class RobustPLID(OnlineIdentifier):
    r"""Robust pseudo-linear identification of a plant of order ``n`` (:ref:`theory-esr`,
    :ref:`theory-stochastic`, :ref:`theory-robust-plid`, :ref:`theory-real-plant`).

    The model is ``A(q) y[k] = Σ_j B_j(q) u_j[k − nk_j + 1] + c + e[k]`` with ``m = dim_u``
    inputs, delays ``nk_j = delay`` and, with ``offset=True``, a constant ``c``; the
    thesis' SISO structure is the default (``dim_u=1, delay=1, offset=False``).

    Parameters
    ----------
    order : int or robustid.model.esr.Structure
        Plant order ``n`` >= 1. The extended state ``[x; θa; θb_1; …; θb_m; (θc)]`` has
        ``dim_x = n (2 + m) + m0 + offset`` entries (``m0``: the inputs with direct
        feedthrough, whose constant ``b0_j`` follow ``θb_m``;
        :class:`robustid.model.esr.Structure`). A structure in its place carries
        ``dim_u``, ``delay`` and ``offset``; given as well, these must agree with it.
    dim_u : int
        Number of inputs ``m`` >= 1 (keyword only, like every argument below).
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0`` (MATLAB's ``nk``; 1: the input acts after one sample,
        0: in the same sample, a direct feedthrough ``b0_j u_j[k]`` in the measurement,
        :ref:`theory-every-plant`; then :meth:`update` needs ``u[k]`` too).
    offset : bool
        Estimate the constant ``c`` (an operating point) as a state of the filter.
    psi : None, str or statsmodels RobustNorm, optional
        Influence function: None (least squares, the non-robust PLID), ``"huber"``,
        ``"hampel_tanh"``, ``"reject"``, a robustid ψ or any
        :class:`statsmodels.robust.norms.RobustNorm` instance (:ref:`theory-robust-plid`, T
        136–138).
    R : float
        Measurement-noise variance ``E[v²]`` (> 0).
    Q : float or array_like (n, n)
        State-noise covariance ``E[w wᵀ]``; a scalar means that multiple of ``I``.
    Q_theta : float or array_like (n_theta, n_theta)
        Parameter random-walk covariance ``Q_θ`` in ESR order ``[θa; θb_1; …; (θc)]``
        (default 0: constant parameters); ``n_theta = n (1 + m) + m0 + offset``.
    R_u : float
        Input-noise variance ``E[η²]`` of every input (:ref:`theory-stochastic`; default 0).
    x0 : array_like (dim_x,), optional
        Initial extended state ``ŝ_0`` in ESR order; zeros by default.
    P0 : float or array_like (dim_x, dim_x)
        Initial covariance ``P_0``: a positive scalar (times ``I``, T 31) or a positive
        definite matrix.
    dt : float
        Sample time of the identified :attr:`tf`.
    stochastic : bool
        Hopkins' bias-compensated PLID (:ref:`theory-stochastic`, T 33–73) if True, else the
        deterministic PLID (:ref:`theory-esr`).
    open_loop_correction : bool
        Propagate the covariance of the cleaned regressor (:ref:`theory-open-loop`, "beyond the
        thesis"). False reproduces the thesis exactly; with ``w = 1`` it changes nothing.
    fading : float
        Block-fading factor ``λ ∈ (0, 1]`` on the parameter covariance (T 17).
    max_rejections : int or None
        Divergence guard: re-initialise after this many consecutive rejected
        (``w = 0``) non-missing samples; None (default) switches this check off, so
        that a long burst of outliers is ridden out rather than learnt.

    Attributes
    ----------
    structure : robustid.model.esr.Structure
        Order, inputs, delays and offset.
    theta : ndarray (n_theta,)
        Parameters in public order ``[a1 … an, b_1 (n), …, b_m (n), (b0_j …), (c)]``.
    a, b, b0, c : ndarray (n,), ndarray (n,) or (m, n), ndarray (m,), float
        Denominator, numerators (one row per input when ``dim_u >= 2``), direct
        feedthrough (0 for ``nk_j >= 1``), offset (0.0 without one).
    y0 : float
        ``c / A(1)``, the output level of the operating point for ``u = 0``.
    delay : tuple of int
        ``nk_j``.
    tf : control.TransferFunction
        ``B_j(z) / (A(z) z^(nk_j − 1))`` with ``dt`` (1×m; SISO for one input; proper,
        ``num = [b0_j, b1_j … bn_j]``, for ``nk_j = 0``).
    theta_cov : ndarray (n_theta, n_theta)
        The filter's ``P_θθ`` block in public order: its own approximation of the
        covariance of :attr:`theta`.
    x : ndarray (dim_x, 1)
        Current extended state estimate (prior after :meth:`predict`, posterior after
        :meth:`update`), as in filterpy.
    P : ndarray (dim_x, dim_x)
        Its covariance.
    x_prior, P_prior, x_post, P_post : ndarray
        Copies after the last predict and update.
    F : ndarray (dim_x, dim_x)
        Last transition matrix ``F(z̃, ũ)``.
    H : ndarray (1, dim_x)
        Measurement matrix ``H_k`` of the last update (with ``u_j[k]`` at the positions of
        ``b0_j`` for a direct feedthrough).
    K : ndarray (dim_x, 1)
        Last update gain ``P Hᵀ / S``.
    y, S : ndarray (1, 1)
        Last innovation ``ν`` and innovation variance ``S``.
    weight, scale, z_clean : float
        ``w_k``, ``scale_k = √S`` and the cleaned measurement ``z̃`` of the last update.
    n_missing : int
        Number of missing samples met by :meth:`update`.
    n_samples : int
        Number of samples (calls of :meth:`update`, explicit or implied) so far.
    n_resets : int
        Number of re-initialisations by the divergence guard.
    divergence_events : list of (int, str)
        ``(sample index, reason)`` of each re-initialisation; the reasons are
        ``"non-finite"``, ``"exploding"`` and ``"rejecting"``
        (:data:`robustid.online.divergence.REASONS`).

    See Also
    --------
    PLID : The non-robust special case (``psi=None``).
    robustid.RLS : Recursive least squares, plain or with the same ψ.
    robustid.identify : A whole record: robust start, this filter, maximum likelihood.

    References
    ----------
    .. [1] *Statistically Robust Pseudo Linear Identification*, master's thesis (the method this
       package implements; its equation numbers are the (T n) tags of :doc:`/theory`).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RobustPLID
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 1000, epsilon=0.05, magnitude=1000.0, random_state=1)
    >>> plid = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
    >>> for u, z in zip(data.u, data.z):
    ...     plid.update(z)
    ...     plid.predict(u)
    >>> bool(np.allclose(plid.a, [-1.8, 1.3, -0.4], atol=0.1))
    True
    >>> RobustPLID(2, dim_u=2, delay=[1, 3], offset=True).theta.shape
    (7,)
    >>> from robustid.model.esr import Structure
    >>> RobustPLID(Structure(2, dim_u=2, delay=[1, 3], offset=True)).dim_x
    9
    """

    _checkpoint_config = {
        "order": "order",
        "dim_u": "structure.dim_u",
        "delay": "structure.delay",
        "offset": "structure.offset",
        "psi": "norm",
        "R": "R",
        "Q": "Q",
        "Q_theta": "Q_theta",
        "R_u": "R_u",
        "x0": "_x0",
        "P0": "_P0",
        "dt": "dt",
        "stochastic": "stochastic",
        "open_loop_correction": "open_loop_correction",
        "fading": "fading",
        "max_rejections": "max_rejections",
    }
    _checkpoint_state = (
        *("x", "P", "F", "K", "y", "S", "x_prior", "P_prior", "x_post", "P_post"),
        *("weight", "scale", "z_clean", "log_likelihood", "mahalanobis"),
        *("n_missing", "n_resets", "n_samples", "divergence_events"),
        *("_pending", "_nu_clean", "_PHt", "_n_rejected", "_z_last", "_u_buf", "H"),
    )
    #: entries a checkpoint written before they existed may lack (defaults apply)
    _checkpoint_optional = ("dim_u", "delay", "offset", "_u_buf", "H")

    def __init__(
        self,
        order: int | esr.Structure,
        *,
        dim_u: int = 1,
        delay=1,
        offset: bool = False,
        psi=None,
        R: float = 1.0,
        Q=0.0,
        Q_theta=0.0,
        R_u: float = 0.0,
        x0=None,
        P0=1e3,
        dt: float = 1.0,
        stochastic: bool = True,
        open_loop_correction: bool = True,
        fading: float = 1.0,
        max_rejections: int | None = None,
    ):
        self._structure = st = esr.as_structure(
            order, dim_u, delay, offset, defaults={"dim_u": 1, "delay": 1, "offset": False}
        )
        n = check_order(st.order, maximum=MAX_ORDER)
        d = st.dim_x
        self.order = n
        self.dim_x = d
        self.dim_z = 1
        self.norm = as_norm(psi)
        self.R = check_positive(R, "R")
        self.Q = as_covariance(Q, n, "Q")
        self.Q_theta = as_covariance(Q_theta, st.n_theta, "Q_theta")
        self.R_u = check_nonnegative(R_u, "R_u")
        x = np.zeros(d) if x0 is None else as_vector(x0, d, "x0")
        self.x = x.reshape(d, 1).copy()
        self.P = as_covariance(P0, d, "P0", definite=True)
        self._x0, self._P0 = self.x.copy(), self.P.copy()
        self.dt = check_positive(dt, "dt")
        for name, flag in (
            ("stochastic", stochastic),
            ("open_loop_correction", open_loop_correction),
        ):
            if not isinstance(flag, bool | np.bool_):
                raise TypeError(f"{name} must be a bool, got {flag!r}")
        self.stochastic = bool(stochastic)
        self.open_loop_correction = bool(open_loop_correction)
        self.fading = check_fraction(fading, "fading")
        self.max_rejections = divergence._check_max_rejections(max_rejections)

        self.H = st.measurement_matrix(np.zeros(st.dim_u))  # H_k: u_j[k] enters with feedthrough
        self.F = np.eye(d)
        self.K = np.zeros((d, 1))
        self.y = np.zeros((1, 1))
        self.S = np.array([[self.P[n - 1, n - 1] + self.R]])
        self.weight = 1.0
        self.scale = math.sqrt(self.S[0, 0])
        self.z_clean = 0.0
        self.n_missing = 0
        self.n_resets = 0
        self.n_samples = 0
        self.divergence_events: list[tuple[int, str]] = []
        self._n_rejected = 0  # current run of rejected non-missing samples
        self._z_last = math.nan  # raw measurement of the last update
        self.log_likelihood = 0.0
        self.mahalanobis = 0.0
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        # step state carried from update() to predict(): ν̃, w, S and the prior P Hᵀ
        self._pending = False
        self._nu_clean = 0.0
        self._PHt = self.P[:, n - 1].copy()
        # the inputs u[k-1], …, u[k-L] (most recent first, L = max(nk) - 1) that the
        # delayed regressors need; NaN until the first input is seen
        self._u_buf = np.full((max(st.lags), st.dim_u), math.nan)

    # ------------------------------------------------------------------ results
    @property
    def likelihood(self) -> float:
        """``exp(log_likelihood)`` of the last innovation (filterpy's attribute)."""
        return math.exp(self.log_likelihood)

    def _ab(self) -> tuple[np.ndarray, np.ndarray]:
        a, b, _ = self._structure.split(self.x[self.order :, 0])
        return a, b

    def _c(self) -> float:
        return float(self.x[-1, 0]) if self._structure.offset else 0.0

    def _b0(self) -> np.ndarray:
        return self._structure.b0(self.x[self.order :, 0])

    def _theta_cov(self) -> np.ndarray:
        n, st = self.order, self._structure
        Mt = st.public(np.eye(st.n_theta))  # row i: the public image of ESR entry i
        return Mt.T @ self.P[n:, n:] @ Mt

    # ------------------------------------------------------------ the recursion
    def update(self, z, u=None) -> None:
        """Measurement update with the robust innovation (:ref:`theory-robust-plid`, T 125–135).

        Parameters
        ----------
        z : float or None
            The measurement ``z[k]``; None, NaN or ±inf (or a value whose normalised
            innovation overflows) is a missing sample.
        u : float or array_like (m,), optional
            The current input ``u[k]``: required (and only used) with a direct
            feedthrough (``delay`` 0), whose ``H_k`` holds ``u_j[k]`` at the positions of
            ``b0_j`` (:ref:`theory-every-plant`).
        """
        z = as_measurement(z)
        u_now = self._current_input(u)
        n = self.order
        x, P = self.x[:, 0], self.P
        if u_now is None:
            PHt = P[:, n - 1].copy()
            hph, prediction = PHt[n - 1], float(x[n - 1])
        else:
            self.H = H = self._structure.measurement_matrix(u_now)
            PHt = P @ H[0]
            hph, prediction = float(H[0] @ PHt), float(H[0] @ x)
        S = max(hph, 0.0) + self.R  # S >= R > 0 even when round-off makes H P Hᵀ < 0
        scale = math.sqrt(S)
        nu = z - prediction
        r = nu / scale
        self.n_samples += 1
        self._z_last = z
        if math.isfinite(r):
            psi_r, w = psi_weight(self.norm, r)
            nu_clean = scale * psi_r
            # r² may overflow to inf: log-likelihood -inf, never NaN
            self.log_likelihood = -0.5 * (_LOG_2PI + math.log(S) + r * r)
            self._n_rejected = self._n_rejected + 1 if w == 0.0 else 0
        else:
            nu, nu_clean, w = 0.0, 0.0, 0.0
            self.n_missing += 1
            self.log_likelihood = -0.5 * (_LOG_2PI + math.log(S))
        K = PHt / S
        with np.errstate(all="ignore"):  # a huge ν̃ (least squares): caught by predict
            self.x = (x + K * nu_clean).reshape(-1, 1)
        self.P = P - w * np.outer(K, PHt)
        psd_floor(self.P)
        self.K = K.reshape(-1, 1)
        self.y = np.array([[nu]])
        self.S = np.array([[S]])
        self.scale = scale
        self.weight = w
        self.z_clean = prediction + nu_clean
        self.mahalanobis = abs(nu) / scale
        self._nu_clean, self._PHt, self._pending = nu_clean, PHt, True
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    def _regressor(self, u) -> np.ndarray:
        """``ũ[k]`` (m,) from ``u[k]``, advancing the input buffer (:ref:`theory-real-plant`)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        buf = self._u_buf
        if buf.shape[0] == 0:
            return u
        if math.isnan(buf[0, 0]):  # the first input: held backwards
            buf[:] = u
        lags = self._structure.lags
        reg = np.array([u[j] if lag == 0 else buf[lag - 1, j] for j, lag in enumerate(lags)])
        buf[1:] = buf[:-1].copy()
        buf[0] = u
        return reg

    def _advance(self, u) -> None:
        """Time update ``ŝ[k+1|k]``, ``P[k+1|k]`` with the input ``u[k]`` (:ref:`theory-stochastic`,
        :ref:`theory-robust-plid`)."""
        u_reg = self._regressor(u)
        with np.errstate(all="ignore"):  # overflow is caught by the divergence guard
            F, x_next, P_next = self._time_update(u_reg)
        psd_floor(P_next)
        reason = divergence._diagnose(x_next, P_next)
        if not reason and self.max_rejections and self._n_rejected >= self.max_rejections:
            reason = divergence.REJECTING
        if reason:
            x_next, P_next = self._reset(reason, x_next)
        self.x = x_next.reshape(-1, 1)
        self.P = P_next
        self.F = F
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def _time_update(self, u_reg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``F``, ``ŝ[k+1|k]`` and ``P[k+1|k]`` of the split form (module docstring)."""
        n, R, d = self.order, self.R, self.dim_x
        w = self.weight
        rho = w if self.open_loop_correction else 1.0
        x, P = self.x[:, 0], self.P
        theta_a = x[n : 2 * n]
        F = self._structure.transition_matrix(self.z_clean, u_reg)
        F_cov = F.copy()
        if self.open_loop_correction:
            F_cov[:n] += (1.0 - w) * np.outer(theta_a, self.H[0])
        C = np.zeros(d)
        Q_s = np.zeros((d, d))
        Q_s[:n, :n] = self.Q
        Q_s[n:, n:] = self.Q_theta
        if self.stochastic:
            C[:n] = -rho * R * theta_a
            Q_s[:n, :n] += (np.outer(theta_a, theta_a) + P[n : 2 * n, n : 2 * n]) * (rho * rho * R)
            for j in range(self._structure.dim_u):
                b = slice((2 + j) * n, (3 + j) * n)
                Q_s[:n, :n] += (np.outer(x[b], x[b]) + P[b, b]) * self.R_u
        S = self.S[0, 0]
        FPHt = F_cov @ self._PHt
        cross = np.outer(FPHt, C)
        P_next = F_cov @ P @ F_cov.T + Q_s - w * (cross + cross.T + np.outer(C, C)) / S
        P_next = 0.5 * (P_next + P_next.T)
        if self.fading != 1.0:
            P_next[n:, n:] /= self.fading
        x_next = F @ x + C * (self._nu_clean / S)
        return F, x_next, P_next

    def _reset(self, reason: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Divergence guard: the re-initialised prior ``(ŝ, P0)`` (:mod:`.divergence`)."""
        level = self._z_last if reason == divergence.REJECTING else None
        s = divergence._restart(self._x0[:, 0], x, self.order, level)
        self.n_resets += 1
        self._n_rejected = 0
        self.divergence_events.append((self.n_samples - 1, divergence.REASONS[reason]))
        if self._warns:
            divergence._warn(type(self).__name__, self.divergence_events[-1:], stacklevel=4)
        return s, self._P0.copy()

    #: whether a re-initialisation warns (:class:`~robustid.online.divergence.DivergenceWarning`);
    #: :func:`robustid.identify` turns it off on its own filters and reports
    #: ``divergence_events`` in its result instead
    _warns = True

    # ------------------------------------------------------- the compiled path
    def _kernel_config(self, spec) -> KernelConfig:
        """The constant inputs of :func:`robustid.online._plid_kernel.plid_kernel`."""
        code, params = spec
        return KernelConfig(
            x0=np.array(self._x0, dtype=float).reshape(self.dim_x),
            P0=np.array(self._P0, dtype=float, order="C"),
            Q=np.array(self.Q, dtype=float, order="C"),
            Q_theta=np.array(self.Q_theta, dtype=float, order="C"),
            R=float(self.R),
            R_u=float(self.R_u),
            fading=float(self.fading),
            stochastic=bool(self.stochastic),
            correction=bool(self.open_loop_correction),
            code=int(code),
            params=tuple(float(p) for p in params),
            max_rejections=int(self.max_rejections or 0),
            lags=np.array(self._structure.lags, dtype=np.int64),
            feed_pos=self._structure.feed_positions,
            feed_in=np.array(self._structure.feedthrough, dtype=np.int64),
        )

    def _kernel_state(self) -> KernelState:
        """This filter's state as the kernel's record (fresh arrays, advanced in place)."""
        d, m = self.dim_x, self._structure.dim_u
        return KernelState(
            x=np.array(self.x, dtype=float).reshape(d),
            P=np.array(self.P, dtype=float, order="C"),
            PHt=np.array(self._PHt, dtype=float).reshape(d),
            x_post=np.array(self.x_post, dtype=float).reshape(d),
            P_post=np.array(self.P_post, dtype=float, order="C"),
            u_buf=np.array(self._u_buf, dtype=float, order="C"),
            u_reg=np.zeros(m),
            S=float(self.S[0, 0]),
            scale=float(self.scale),
            nu=float(self.y[0, 0]),
            nu_clean=float(self._nu_clean),
            weight=float(self.weight),
            z_clean=float(self.z_clean),
            log_likelihood=float(self.log_likelihood),
            mahalanobis=float(self.mahalanobis),
            z_last=float(self._z_last),
            n_missing=int(self.n_missing),
            n_resets=int(self.n_resets),
            n_samples=int(self.n_samples),
            n_rejected=int(self._n_rejected),
            reason=0,
        )

    def _load_kernel_state(self, s: KernelState) -> None:
        """Leave on the filter what the reference path leaves after its last ``predict``."""
        self.x, self.P = s.x.reshape(-1, 1), s.P
        self.x_prior, self.P_prior = self.x.copy(), s.P.copy()
        self.x_post, self.P_post = s.x_post.reshape(-1, 1), s.P_post
        self.F = self._structure.transition_matrix(s.z_clean, s.u_reg)
        self.K = (s.PHt / s.S).reshape(-1, 1)
        self.y = np.array([[s.nu]])
        self.S = np.array([[s.S]])
        self.scale, self.weight, self.z_clean = s.scale, s.weight, s.z_clean
        self.log_likelihood, self.mahalanobis = s.log_likelihood, s.mahalanobis
        self._nu_clean, self._PHt, self._pending = s.nu_clean, s.PHt, False
        self._z_last, self._u_buf = s.z_last, s.u_buf
        self.n_missing, self.n_resets = s.n_missing, s.n_resets
        self.n_samples, self._n_rejected = s.n_samples, s.n_rejected

    def _run_compiled(self, zs, us, spec, records: KernelRecords, kernel=plid_kernel) -> None:
        """Advance over validated ``zs`` (N,), ``us`` (N, m) with the compiled recursion
        (``kernel``: :func:`~robustid.online._plid_kernel.plid_kernel` or a fast path of it)."""
        N = zs.shape[0]
        if N == 0:
            return
        config, state = self._kernel_config(spec), self._kernel_state()
        events, done = [], 0
        while done < N:  # the kernel stops after each re-initialisation
            data = KernelData(zs[done:], us[done:])
            rec = KernelRecords(*(r[done:] for r in records))
            before = state.n_samples
            state = kernel(config, state, data, rec)
            done += state.n_samples - before
            if state.reason:
                events.append((state.n_samples - 1, divergence.REASONS[state.reason]))
        self._load_kernel_state(state)
        if self._structure.feedthrough:  # H_k of the last sample, as update() leaves it
            self.H = self._structure.measurement_matrix(us[N - 1])
        self.divergence_events.extend(events)
        if events and self._warns:
            divergence._warn(type(self).__name__, events, stacklevel=3)

    def _records(self, N: int, means=None, covs=None, means_p=None, covs_p=None, scalars=None):
        d = self.dim_x
        none2, none3 = np.zeros((0, d)), np.zeros((0, d, d))
        return KernelRecords(
            none2 if means is None else means,
            none3 if covs is None else covs,
            none2 if means_p is None else means_p,
            none3 if covs_p is None else covs_p,
            np.zeros((0, 4)) if scalars is None else scalars,
        )

    def _compiled_batch(self, zs, us):
        """:meth:`OnlineIdentifier.batch_filter` compiled for the built-in ψ family.

        Same results as the per-sample loop (``update`` then ``predict``), which still runs
        for any other norm (:func:`~robustid.robust.psi.as_kernel_spec` None), for a
        ``saver`` (it needs the object after every step) and for ``update_first=False``.
        """
        spec = as_kernel_spec(self.norm)
        if spec is None:
            return None
        N, d = zs.size, self.dim_x
        means, means_p = np.empty((N, d, 1)), np.empty((N, d, 1))
        covs, covs_p = np.empty((N, d, d)), np.empty((N, d, d))
        records = self._records(N, means.reshape(N, d), covs, means_p.reshape(N, d), covs_p)
        # the fast path of the common sizes (compiled once per machine, robustid._warmup)
        kernel = kernel_for(self._structure)
        self._run_compiled(zs, us, spec, records, kernel)
        return means, covs, means_p, covs_p

    def run(self, zs, us, history: bool = True) -> RunHistory | None:
        """Process whole sequences, keeping per-sample scalars instead of covariances.

        The light-weight counterpart of :meth:`batch_filter` for long streams and for
        :func:`robustid.identify`: the filter advances exactly as with ``update(zs[k])``
        then ``predict(us[k])`` for every ``k``.

        Parameters
        ----------
        zs : array_like (N,)
            Measurements (NaN: missing).
        us : array_like (N,) or (N, m)
            Inputs, one column per input.
        history : bool
            Keep the per-sample history (O(N) memory); False keeps nothing but the
            final state (memory independent of ``N``).

        Returns
        -------
        RunHistory or None
        """
        st = self._structure
        zs, us = check_inputs(zs, us, st.dim_u)
        N, n = zs.size, self.order
        keep = RunHistory.empty(N, st.n_theta) if history else None
        spec = as_kernel_spec(self.norm)
        if spec is not None:
            means = np.empty((N, self.dim_x)) if history else None
            scalars = np.empty((N, 4)) if history else None
            self._run_compiled(zs, us, spec, self._records(N, means=means, scalars=scalars))
            if keep is not None and N:  # (esr.Structure.public cannot reshape (0, ·))
                keep.theta[:] = st.public(means[:, n:])
                keep.weight, keep.scale, keep.innovation, keep.z_clean = scalars.T
            return keep
        u_rows = us[:, 0] if st.dim_u == 1 else us
        for k in range(N):
            self._update_at(zs[k], u_rows[k])
            if keep is not None:
                keep.record(k, self)
            self.predict(u_rows[k])
        return keep

    def __repr__(self) -> str:
        psi = "None" if self.norm is None else repr(self.norm)
        return (
            f"{type(self).__name__}(order={self.order}{self._structure_repr()}, psi={psi}, "
            f"R={self.R:g}, "
            f"stochastic={self.stochastic}, open_loop_correction={self.open_loop_correction}, "
            f"fading={self.fading:g})"
        )


class PLID(RobustPLID):
    """The non-robust (least-squares) PLID: :class:`RobustPLID` with ``psi=None``.

    Takes every argument of :class:`RobustPLID` except ``psi`` (keywords after ``order``).

    See Also
    --------
    RobustPLID : The robust PLID this is the ``psi=None`` case of.
    robustid.RLS : Recursive least squares on the ARX regressors, the classical baseline.

    References
    ----------
    .. [1] M. A. Hopkins and H. F. VanLandingham, the stochastic (bias-compensated)
       pseudo-linear identification, 1994 (cited by the thesis as [6]; :ref:`theory-stochastic`).

    Examples
    --------
    >>> from robustid import PLID
    >>> PLID(2, R=0.1)
    PLID(order=2, psi=None, R=0.1, stochastic=True, open_loop_correction=True, fading=1)
    """

    _checkpoint_config = {k: a for k, a in RobustPLID._checkpoint_config.items() if k != "psi"}

    def __init__(self, order: int | esr.Structure, **kwargs):
        if "psi" in kwargs:
            raise TypeError("PLID takes no psi argument: it is the least-squares PLID")
        super().__init__(order, psi=None, **kwargs)
