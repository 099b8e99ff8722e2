r"""The robust pseudo-linear identifier, with the filterpy ``predict``/``update`` API.

:class:`RobustPLID` is a Kalman-filter-type joint estimator of the observable-canonical
state *and* the transfer-function parameters of a SISO plant (spec §2–4, thesis
T 13–138). Each sample is processed in the split form of spec §4::

    update(z):   S = H P Hᵀ + R,  scale = √S,  r = (z − H ŝ) / scale
                 ν̃ = scale ψ(r),  w = ψ(r) / r
                 ŝ⁺ = ŝ + P Hᵀ ν̃ / S,   P⁺ = P − w P Hᵀ H P / S,   z̃ = H ŝ + ν̃
    predict(u):  F = F(z̃, u),  F̃ = F + (1 − w) [θ̂a; 0; 0] H,  ρ = w
                 C = [−ρ R θ̂a; 0; 0]
                 Q_s = blockdiag(Q + (θ̂a θ̂aᵀ + P⁺_aa) ρ² R + (θ̂b θ̂bᵀ + P⁺_bb) R_u,  Q_θ)
                 ŝ = F ŝ⁺ + C ν̃ / S
                 P = F̃ P⁺ F̃ᵀ + Q_s − w (F̃ P Hᵀ Cᵀ + C H P F̃ᵀ + C Cᵀ) / S
                 P_θθ ← P_θθ / λ

With ``open_loop_correction=False`` (the thesis exactly) ``F̃ = F`` and ``ρ = 1``; with
``stochastic=False`` (the deterministic PLID of spec §2) ``C = 0`` and ``Q_s`` keeps only
``Q`` and ``Q_θ``; with ``psi=None`` (least squares) ``w = 1`` and the filter is Hopkins'
stochastic PLID of spec §3.

A missing sample (``z`` NaN, ±inf or None, or a finite ``z`` so absurd that the normalised
innovation ``r`` overflows) is handled as a fully rejected one: ``w = 0``, ``ν̃ = 0``, the
posterior equals the prior and the prediction ``H ŝ`` drives ``F``.

Numerical hygiene: ``S = max(P_nn, 0) + R >= R > 0``; ``P`` is symmetrised after every
predict, and whenever a diagonal entry of the posterior or the prior comes out negative
(round-off, e.g. the deterministic PLID with a tiny ``R`` on noise-free data, where ``P``
collapses by 14 orders of magnitude) ``P`` is replaced by its projection onto the positive
semi-definite cone (eigenvalues clipped at 0, :func:`robustid._kernels.psd_floor`). On
ordinary data that branch is never taken, so results are unchanged.

Divergence guard (:mod:`robustid.divergence`): after every predict the prior is checked
and re-initialised (``P = P0``, the last sane ``θ̂`` kept) when it is non-finite or
exploding, or optionally after ``max_rejections`` consecutive rejections; each event is
counted in ``n_resets``, recorded in ``divergence_events`` and warned about.

The methods below are the readable reference path of the recursion;
:meth:`RobustPLID.batch_filter` and :meth:`RobustPLID.run` run the same recursion over
whole sequences, compiled (:mod:`robustid._plid_kernel`) for the built-in ψ family.
"""

from __future__ import annotations

import math

import numpy as np

from . import divergence, esr
from ._kernels import psd_floor
from ._plid_kernel_bridge import run_compiled
from ._validation import (
    MAX_ORDER,
    as_covariance,
    as_measurement,
    as_vector,
    check_fraction,
    check_nonnegative,
    check_order,
    check_positive,
)
from .history import RunHistory
from .online import OnlineIdentifier, check_sequences
from .psi import as_kernel_spec, as_norm, psi_weight

__all__ = ["RobustPLID", "PLID"]

_LOG_2PI = math.log(2.0 * math.pi)


class RobustPLID(OnlineIdentifier):
    r"""Robust pseudo-linear identification of a SISO plant of order ``n`` (spec §2–4).

    Parameters
    ----------
    order : int
        Plant order ``n`` >= 1; the extended state has ``dim_x = 3n`` entries
        ``[x; θa; θb]`` (spec §2).
    psi : None, str or statsmodels RobustNorm, optional
        Influence function: None (least squares, the non-robust PLID), ``"huber"``,
        ``"hampel"``, ``"reject"``, a robustid ψ or any
        :class:`statsmodels.robust.norms.RobustNorm` instance (spec §4, T 136–138).
    R : float
        Measurement-noise variance ``E[v²]`` (> 0).
    Q : float or array_like (n, n)
        State-noise covariance ``E[w wᵀ]``; a scalar means that multiple of ``I``.
    Q_theta : float or array_like (2n, 2n)
        Parameter random-walk covariance ``Q_θ`` (default 0: constant parameters).
    R_u : float
        Input-noise variance ``E[η²]`` (spec §3; default 0).
    x0 : array_like (3n,), optional
        Initial extended state ``ŝ_0`` in ESR order ``[x; θa; θb]``; zeros by default.
    P0 : float or array_like (3n, 3n)
        Initial covariance ``P_0``: a positive scalar (times ``I``, T 31) or a positive
        definite matrix.
    dt : float
        Sample time of the identified :attr:`tf`.
    stochastic : bool
        Hopkins' bias-compensated PLID (spec §3, T 33–73) if True, else the
        deterministic PLID (spec §2).
    open_loop_correction : bool
        Propagate the covariance of the cleaned regressor (spec §4, "beyond the
        thesis"). False reproduces the thesis exactly; with ``w = 1`` it changes nothing.
    fading : float
        Block-fading factor ``λ ∈ (0, 1]`` on the parameter covariance (T 17).
    max_rejections : int or None
        Divergence guard: re-initialise after this many consecutive rejected
        (``w = 0``) non-missing samples; None (default) switches this check off, so
        that a long burst of outliers is ridden out rather than learnt.

    Attributes
    ----------
    x : ndarray (3n, 1)
        Current extended state estimate (prior after :meth:`predict`, posterior after
        :meth:`update`), as in filterpy.
    P : ndarray (3n, 3n)
        Its covariance.
    x_prior, P_prior, x_post, P_post : ndarray
        Copies after the last predict and update.
    F : ndarray (3n, 3n)
        Last transition matrix ``F(z̃, u)``.
    H : ndarray (1, 3n)
        Measurement matrix.
    K : ndarray (3n, 1)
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
        ``"non-finite"``, ``"exploding"`` and ``"rejecting"``.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RobustPLID
    >>> from robustid.simulate import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 1000, epsilon=0.05, magnitude=1000.0, rng=1)
    >>> plid = RobustPLID(3, psi="hampel", R=0.02, Q=0.02)
    >>> for u, z in zip(data.u, data.z):
    ...     plid.update(z)
    ...     plid.predict(u)
    >>> bool(np.allclose(plid.a, [-1.8, 1.3, -0.4], atol=0.1))
    True
    """

    _checkpoint_config = {
        "order": "order",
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
        *("_pending", "_nu_clean", "_PHt", "_n_rejected", "_z_last"),
    )

    def __init__(
        self,
        order: int,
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
        n = check_order(order, maximum=MAX_ORDER)
        self.order = n
        self.dim_x = 3 * n
        self.dim_z = 1
        self.norm = as_norm(psi)
        self.R = check_positive(R, "R")
        self.Q = as_covariance(Q, n, "Q")
        self.Q_theta = as_covariance(Q_theta, 2 * n, "Q_theta")
        self.R_u = check_nonnegative(R_u, "R_u")
        x = np.zeros(3 * n) if x0 is None else as_vector(x0, 3 * n, "x0")
        self.x = x.reshape(3 * n, 1).copy()
        self.P = as_covariance(P0, 3 * n, "P0", definite=True)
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
        self.max_rejections = divergence.check_max_rejections(max_rejections)

        self.H = esr.measurement_matrix(n)
        self.F = np.eye(3 * n)
        self.K = np.zeros((3 * n, 1))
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

    # ------------------------------------------------------------------ results
    @property
    def likelihood(self) -> float:
        """``exp(log_likelihood)`` of the last innovation (filterpy's attribute)."""
        return math.exp(self.log_likelihood)

    def _ab(self) -> tuple[np.ndarray, np.ndarray]:
        return esr.ab_from_theta(self.x[self.order :, 0])

    # ------------------------------------------------------------ the recursion
    def update(self, z) -> None:
        """Measurement update with the robust innovation (spec §4, T 125–135).

        Parameters
        ----------
        z : float or None
            The measurement ``z[k]``; None, NaN or ±inf (or a value whose normalised
            innovation overflows) is a missing sample.
        """
        z = as_measurement(z)
        n = self.order
        x, P = self.x[:, 0], self.P
        PHt = P[:, n - 1].copy()
        S = max(PHt[n - 1], 0.0) + self.R  # S >= R > 0 even when round-off makes P_nn < 0
        scale = math.sqrt(S)
        prediction = float(x[n - 1])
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

    def _advance(self, u: float) -> None:
        """Time update ``ŝ[k+1|k]``, ``P[k+1|k]`` with the input ``u[k]`` (spec §3–4)."""
        with np.errstate(all="ignore"):  # overflow is caught by the divergence guard
            F, x_next, P_next = self._time_update(u)
        psd_floor(P_next)
        reason = divergence.diagnose(x_next, P_next)
        if reason is None and self.max_rejections and self._n_rejected >= self.max_rejections:
            reason = divergence.REJECTING
        if reason is not None:
            x_next, P_next = self._reset(reason, x_next)
        self.x = x_next.reshape(-1, 1)
        self.P = P_next
        self.F = F
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def _time_update(self, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``F``, ``ŝ[k+1|k]`` and ``P[k+1|k]`` of the split form (module docstring)."""
        n, R = self.order, self.R
        w = self.weight
        rho = w if self.open_loop_correction else 1.0
        x, P = self.x[:, 0], self.P
        theta_a, theta_b = x[n : 2 * n], x[2 * n :]
        F = esr.transition_matrix(self.z_clean, u, n)
        F_cov = F.copy()
        if self.open_loop_correction:
            F_cov[:n, n - 1] += (1.0 - w) * theta_a
        C = np.zeros(3 * n)
        Q_s = np.zeros((3 * n, 3 * n))
        Q_s[:n, :n] = self.Q
        Q_s[n:, n:] = self.Q_theta
        if self.stochastic:
            C[:n] = -rho * R * theta_a
            Q_s[:n, :n] += (np.outer(theta_a, theta_a) + P[n : 2 * n, n : 2 * n]) * (rho * rho * R)
            Q_s[:n, :n] += (np.outer(theta_b, theta_b) + P[2 * n :, 2 * n :]) * self.R_u
        S = self.S[0, 0]
        FPHt = F_cov @ self._PHt
        cross = np.outer(FPHt, C)
        P_next = F_cov @ P @ F_cov.T + Q_s - w * (cross + cross.T + np.outer(C, C)) / S
        P_next = 0.5 * (P_next + P_next.T)
        if self.fading != 1.0:
            P_next[n:, n:] /= self.fading
        x_next = F @ x + C * (self._nu_clean / S)
        return F, x_next, P_next

    def _reset(self, reason: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Divergence guard: the re-initialised prior ``(ŝ, P0)`` (:mod:`.divergence`)."""
        level = self._z_last if reason == divergence.REJECTING else None
        s = divergence.restart(self._x0[:, 0], x, self.order, level)
        self.n_resets += 1
        self._n_rejected = 0
        self.divergence_events.append((self.n_samples - 1, reason))
        divergence.warn(type(self).__name__, self.divergence_events[-1:], stacklevel=4)
        return s, self._P0.copy()

    def batch_filter(self, zs, us, saver=None):
        """:meth:`OnlineIdentifier.batch_filter`, compiled for the built-in ψ family.

        Same arguments, returns and results as the per-sample loop (``update`` then
        ``predict``), which still runs for any other norm (:func:`~robustid.psi.as_kernel_spec`
        None) and for a ``saver`` (it needs the object after every step).
        """
        spec = as_kernel_spec(self.norm)
        if saver is not None or spec is None:
            return super().batch_filter(zs, us, saver)
        zs, us = check_sequences(zs, us)
        N, d = zs.size, self.dim_x
        means, means_p = np.empty((N, d, 1)), np.empty((N, d, 1))
        covs, covs_p = np.empty((N, d, d)), np.empty((N, d, d))
        flat = {"means": means.reshape(N, d), "means_p": means_p.reshape(N, d)}
        run_compiled(self, zs, us, spec, covs=covs, covs_p=covs_p, **flat)
        return means, covs, means_p, covs_p

    def run(self, zs, us, history: bool = True) -> RunHistory | None:
        """Process whole sequences, keeping per-sample scalars instead of covariances.

        The light-weight counterpart of :meth:`batch_filter` for long streams and for
        :func:`robustid.identify`: the filter advances exactly as with ``update(zs[k])``
        then ``predict(us[k])`` for every ``k``.

        Parameters
        ----------
        zs, us : array_like (N,)
            Measurements (NaN: missing) and inputs.
        history : bool
            Keep the per-sample history (O(N) memory); False keeps nothing but the
            final state (memory independent of ``N``).

        Returns
        -------
        RunHistory or None
        """
        zs, us = check_sequences(zs, us)
        N, n = zs.size, self.order
        keep = RunHistory.empty(N, n) if history else None
        spec = as_kernel_spec(self.norm)
        if spec is not None:
            means = np.empty((N, self.dim_x)) if history else None
            scalars = np.empty((4, N)) if history else None
            run_compiled(self, zs, us, spec, means=means, scalars=scalars)
            if keep is not None:
                keep.theta[:, :n] = -means[:, 2 * n - 1 : n - 1 : -1]
                keep.theta[:, n:] = means[:, : 2 * n - 1 : -1]
                keep.weight, keep.scale, keep.innovation, keep.z_clean = scalars
            return keep
        for k in range(N):
            self.update(zs[k])
            if keep is not None:
                keep.record(k, self)
            self.predict(us[k])
        return keep

    def __repr__(self) -> str:
        psi = "None" if self.norm is None else repr(self.norm)
        return (
            f"{type(self).__name__}(order={self.order}, psi={psi}, R={self.R:g}, "
            f"stochastic={self.stochastic}, open_loop_correction={self.open_loop_correction}, "
            f"fading={self.fading:g})"
        )


class PLID(RobustPLID):
    """The non-robust (least-squares) PLID: :class:`RobustPLID` with ``psi=None``.

    Takes every argument of :class:`RobustPLID` except ``psi``.

    Examples
    --------
    >>> from robustid import PLID
    >>> PLID(2, R=0.1)
    PLID(order=2, psi=None, R=0.1, stochastic=True, open_loop_correction=True, fading=1)
    """

    _checkpoint_config = {k: a for k, a in RobustPLID._checkpoint_config.items() if k != "psi"}

    def __init__(self, order: int, **kwargs):
        if "psi" in kwargs:
            raise TypeError("PLID takes no psi argument: it is the least-squares PLID")
        super().__init__(order, psi=None, **kwargs)
