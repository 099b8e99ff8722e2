"""The optimisation problem of :func:`robustid.likelihood.refine` (:ref:`theory-ml`).

The input checks, the data of the likelihood (which samples enter ``ℓ``), the index map of
``φ = [θ_esr, (K), x0]`` and its kernel calls (:class:`_Problem`), the starts of ``x̂[0]``
and ``K``, the Huber bound and the two optimisers.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from .._checks import as_real_array
from ..model import esr
from ..robust._scale import mad_scale
from ._kernel import filter_pass

# relative tolerance of the optimisers' cost and step: at 1e-6 the log-likelihood of the
# thesis plant's records (N = 2000) agreed with 1e-8 to 1e-4, the parameters to 5e-5
# (standard errors ≈ 1e-2), in one or two evaluations fewer
_TOL = 1e-6
#: Levenberg–Marquardt of the concentrated criterion (:func:`_optimise_innovations`) also
#: stops at a point where the Gauss-Newton step left (:func:`gauss_newton_decrease`) would
#: lower ``−ℓ`` by less than this: a step of a tenth of the estimate's standard error (a
#: step of ``s`` standard errors lowers ``−ℓ`` by ``s² / 2``), far within its noise; never
#: where the information ``JᵀJ`` is numerically singular (no standard error: a high order
#: on the heating record's staircase input). The
#: relative tolerance needs one more evaluation, at the step that confirms it: on the
#: thesis plant (2000 samples) this stop saves one of the three to five evaluations of a
#: fit and moves the estimate by a few hundredths of its standard error. The state-space
#: refinement (:mod:`robustid.subspace`) judges a round at its cap by the same bound.
SETTLED = 0.5 * 0.1**2
#: The stop of SETTLED trusts the Gauss-Newton model's prediction only where the step that
#: reached the point realised at least this share of the decrease the model predicted for
#: the full Gauss-Newton step there (the ratio by which trust-region methods call their
#: model good, Nocedal & Wright 2006, Algorithm 4.1): a damped step (a curved valley, where
#: the model misjudges what is left) realises less, and the fit goes on.
TRUSTED = 0.75


# --------------------------------------------------------------------------------------
# input checks


def _structure(structure) -> esr.Structure:
    if isinstance(structure, esr.Structure):
        return structure
    if isinstance(structure, int | np.integer) and not isinstance(structure, bool):
        return esr.Structure(int(structure))
    raise TypeError(
        f"structure must be a robustid.model.esr.Structure or an order, got {structure!r}"
    )


def _vector(value, name: str, size: int) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array of {size} entries") from None
    if v.size != size:
        raise ValueError(f"{name} must have {size} entries, got {v.size}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def _held(u: np.ndarray) -> np.ndarray:
    """NaN inputs held at the previous finite value (the first finite one at the start)."""
    out = u.copy()
    for j in range(u.shape[1]):
        col = out[:, j]
        ok = np.isfinite(col)
        if not ok.any():
            raise ValueError(f"u has no finite sample in input {j}")
        idx = np.where(ok, np.arange(col.size), 0)
        np.maximum.accumulate(idx, out=idx)
        first = np.argmax(ok)
        idx[:first] = first
        out[:, j] = col[idx]
    return out


def _data(st, u, y):
    """Validated ``(u (N, m), y (N,))``."""
    uu = st.inputs(u)
    yy = as_real_array(y, "y", "a 1-D numeric array")
    if yy.ndim == 2 and yy.shape[1] == 1:
        yy = yy[:, 0]
    if yy.ndim != 1:
        raise ValueError(f"y must have shape (N,), got {yy.shape}")
    if uu.shape[0] != yy.size:
        raise ValueError(f"u must have as many samples as y ({yy.size}), got {uu.shape[0]}")
    return uu, yy


def _mask(outliers, N: int) -> np.ndarray:
    if outliers is None:
        flagged = np.zeros(N, dtype=bool)
    else:
        flagged = np.asarray(outliers)
        if flagged.shape != (N,):
            raise ValueError(
                f"outliers must be a boolean mask of shape ({N},), got {flagged.shape}"
            )
        if flagged.dtype != bool:
            if not np.all(np.isin(flagged, (0, 1))):
                raise ValueError("outliers must be a boolean mask")
            flagged = flagged.astype(bool)
    return flagged


def _samples(st, uu, yy, flagged):
    """``(ũ held [, u_j held for nk_j = 0], y with 0 where unused, obs, missing)``: which
    samples enter ℓ."""
    n, N = st.order, yy.size
    y_missing = ~np.isfinite(yy)
    u_missing = ~np.all(np.isfinite(uu), axis=1)
    reg_nan = ~np.all(np.isfinite(esr.delay_inputs(uu, st.delay)), axis=1)
    reached = np.zeros(N, dtype=bool)
    for lag in range(1, min(n, N - 1) + 1):
        reached[lag:] |= reg_nan[:-lag]
    missing = y_missing | u_missing | reg_nan | reached
    obs = ~missing & ~flagged
    # the inputs from before the record reach the state through the delay: the outputs
    # before they have all entered are left out, and the filter starts after them with a
    # free state (_Problem.lead), which frees the delay states
    obs[: max(st.lags)] = False
    held = _held(uu)
    # the regressors, then the current inputs of the direct feedthroughs (filter_pass)
    ur = np.ascontiguousarray(np.column_stack([st.regressors(held), held[:, list(st.feedthrough)]]))
    y_used = np.ascontiguousarray(np.where(obs, yy, 0.0))
    return ur, y_used, obs, missing


def _state_noise(Q, n: int) -> np.ndarray:
    if Q is None:
        raise ValueError("Q must be given with noise='state' (a scalar or an (n, n) matrix)")
    Qa = np.asarray(Q, dtype=float)
    if Qa.ndim == 0:
        Qa = float(Qa) * np.eye(n)
    if Qa.shape != (n, n) or not np.all(np.isfinite(Qa)):
        raise ValueError(f"Q must be a finite scalar or an ({n}, {n}) matrix, got {Q!r}")
    Qa = 0.5 * (Qa + Qa.T)
    if np.linalg.eigvalsh(Qa).min() < -1e-12 * max(1.0, np.abs(Qa).max()):
        raise ValueError("Q must be positive semi-definite")
    return Qa


# --------------------------------------------------------------------------------------
# the problem


def _schur_stable(kappa: np.ndarray) -> bool:
    """All roots of ``z^n − κ_n z^(n−1) − … − κ_1`` (the characteristic polynomial of
    ``J + κ e_nᵀ``) inside the unit circle: the Schur–Cohn step-down test."""
    a = [1.0, *(-float(v) for v in kappa[::-1])]
    for i in range(len(a) - 1, 0, -1):
        k = a[i]
        if not abs(k) < 1.0:
            return False
        d = 1.0 - k * k
        a = [(a[j] - k * a[i - j]) / d for j in range(i)]
    return True


_FAILED = (False, None, None, None, None)


def _normalised(nu, s, dnu, ds, jac: bool, unit_variance: bool):
    """``(ok, e, ∂e, ν, s)`` of :meth:`_Problem.residuals`: ``e = ν √(s̄ / s)``, ``s̄``
    the geometric mean of ``s``, and its Jacobian (``jac``). With ``unit_variance``
    (every ``s`` exactly 1 and ``∂s`` 0) that is ``e = ν``, ``∂e = ∂ν``, taken as such."""
    if unit_variance:
        if not jac:
            return True, nu, None, nu, s
        return (True, nu, dnu, nu, s) if np.all(np.isfinite(dnu)) else _FAILED
    sq = np.sqrt(s)
    rg = math.sqrt(math.exp(float(np.mean(np.log(s)))))
    e = nu / sq * rg
    if not np.all(np.isfinite(e)):
        return _FAILED
    if not jac:
        return True, e, None, nu, s
    inv_s = 1.0 / s
    dlog = (inv_s @ ds) / s.size  # mean of ∂s/s
    J = dnu * (rg / sq)[:, None]
    J -= ds * (0.5 * e * inv_s)[:, None]
    J += (0.5 * e)[:, None] * dlog[None, :]
    return (True, e, J, nu, s) if np.all(np.isfinite(J)) else _FAILED


class _Problem:
    """The data, the index map of ``φ = [θ_esr, (K), x0]`` and the kernel calls."""

    def __init__(self, st, ur, y, obs, innov, Q, R):
        self.st, self.ur, self.y, self.obs = st, ur, y, obs
        # the filter starts where every input has entered through its delay (the outputs
        # before are left out by _samples): x0 is the state there, not a state max(nk) - 1
        # steps earlier seen through A^(max(nk) - 1) (ill-conditioned for a near-zero a_n)
        self.lead = min(max(st.lags), max(y.size - 1, 0))
        self.innov = innov
        self.n, self.m, self.nt = st.order, st.dim_u, st.n_theta
        self.nk = self.n if innov else 0
        self.npar = self.nt + self.nk + self.n
        self.Q = np.zeros((self.n, self.n)) if Q is None else Q
        # R concentrated out (innovations form, or state noise given relative to R)
        self.concentrated = innov or R is None
        self.R = 1.0 if self.concentrated else float(R)
        N = y.size
        self.nobs = int(np.count_nonzero(obs))
        # the output-error model (Q = 0: P stays exactly 0, K = 0) runs the kernel of the
        # innovations form with K = 0, which skips the P recursion: the same ν, s and
        # derivatives, the K columns dropped (half the time of the state-noise kernel)
        self._oe = not innov and not np.any(self.Q)
        # concentrated, the output-error model's variances are exactly s = 0 + R = 1 and
        # their derivatives 0: its residuals are the innovations, its Jacobian theirs
        self._unit_variance = self._oe and self.concentrated
        width = self.npar + (self.n if self._oe else 0)
        self._cols = np.r_[: self.nt, self.nt + self.n : width] if self._oe else slice(None)
        self._nu = np.empty(N)
        self._s = np.empty(N)
        self._dnu = np.empty((N, width))
        self._ds = np.empty((N, width))
        self._zeroK = np.zeros(self.n)
        self._cache = {}
        self.nfev = 0
        #: directions of θ the input leaves unidentified (set by refine)
        self.unidentified = 0

    def split(self, phi):
        nt, nk = self.nt, self.nk
        K = phi[nt : nt + nk] if self.innov else self._zeroK
        return phi[:nt], K, phi[nt + nk :]

    def stable(self, phi) -> bool:
        """The innovations predictor ``A − K C`` is stable (always true with known noise)."""
        if not self.innov:
            return True
        theta, K, _ = self.split(phi)
        return _schur_stable(theta[: self.n] - K)

    def run(self, phi, jac: bool, x0_only: bool = False):
        """``(ok, ν, s, ∂ν, ∂s)`` on the used samples (``x0_only``: only the ``x0``
        columns of the derivatives; ``∂ν``, ``∂s`` are views, overwritten by the next
        run)."""
        self.nfev += 1
        theta, K, x0 = self.split(np.ascontiguousarray(phi))
        status = filter_pass(
            np.ascontiguousarray(theta), self.n, self.m, np.ascontiguousarray(K),
            np.ascontiguousarray(x0), self.Q, self.R, self.innov or self._oe, self.ur[self.lead :],
            self.y[self.lead :], self.obs[self.lead :], jac, self._nu, self._s, self._dnu,
            self._ds, x0_only,
        )
        c = self.nobs  # the kernel writes the used samples' rows first, in order
        nu, s = self._nu[:c].copy(), self._s[:c].copy()
        if jac:  # views of the buffers (copies for the output-error model): valid until
            # the next run
            return status == 0, nu, s, self._dnu[:c, self._cols], self._ds[:c, self._cols]
        return status == 0, nu, s, None, None

    # ---- innovations form: e_k = ν_k √(s̄ / s_k) ----
    def residuals(self, phi, jac: bool = False):
        """``(ok, e, ∂e)``; the last two full evaluations are cached (MINPACK asks for
        the Jacobian at the last accepted point, which it has just evaluated)."""
        key = phi.tobytes()
        cache = self._cache
        hit = cache.get(key)
        if hit is not None and (hit[2] is not None or not jac or not hit[0]):
            return hit[:3]
        ok, nu, s, dnu, ds = self.run(phi, jac)
        # a wild trial point can overflow the predictor or its variance (the kernel stops
        # at s_k <= 0)
        ok = ok and bool(np.all(np.isfinite(nu)) and np.all(np.isfinite(s)))
        out = _normalised(nu, s, dnu, ds, jac, self._unit_variance) if ok else _FAILED
        if len(cache) >= 2:
            cache.pop(next(iter(cache)))
        cache[key] = out
        return out[:3]

    def innovations(self, phi):
        """``(ν, s)`` on the used samples at ``φ`` (after :meth:`residuals` there)."""
        self.residuals(phi)
        return self._cache[phi.tobytes()][3:]

    # ---- known noise: f = Σ log s + 2 ρ(ν/√s) ----
    def objective(self, phi, c):
        ok, nu, s, dnu, ds = self.run(phi, True)
        if not ok or not np.all(np.isfinite(nu)) or np.any(s <= 0.0):
            return None
        r = nu / np.sqrt(s)
        a = np.abs(r)
        if c is None:
            rho, psi, w = 0.5 * r * r, r, np.ones_like(r)
        else:
            inside = a <= c
            rho = np.where(inside, 0.5 * r * r, c * a - 0.5 * c * c)
            psi = np.clip(r, -c, c)
            w = np.where(inside, 1.0, c / np.maximum(a, 1e-300))
        f = float(np.sum(np.log(s)) + 2.0 * np.sum(rho))
        dr = dnu / np.sqrt(s)[:, None] - (r / (2.0 * s))[:, None] * ds
        grad = np.sum(ds / s[:, None], axis=0) + 2.0 * (psi @ dr)
        A = dnu / np.sqrt(s)[:, None]
        B = ds / (math.sqrt(2.0) * s[:, None])
        hess = 2.0 * ((A * w[:, None]).T @ A + B.T @ B)
        return f, grad, hess, nu, s, dnu, ds


def _fit_x0(problem: _Problem, phi: np.ndarray) -> np.ndarray:
    """The initial state by least squares (the residuals are affine in ``x̂[0]``)."""
    nx = problem.nt + problem.nk
    ok, nu, s, dnu, _ = problem.run(phi, True, x0_only=True)
    if not ok:
        return phi
    w = 1.0 / np.sqrt(s)
    Z = dnu[:, nx:] * w[:, None]
    rhs = -nu * w
    if not (np.all(np.isfinite(Z)) and np.all(np.isfinite(rhs))):
        return phi  # a predictor that blows up: no least-squares initial state
    step, *_ = np.linalg.lstsq(Z, rhs, rcond=None)
    out = phi.copy()
    out[nx:] += step
    return out


def _best_gain(problem: _Problem, phi0: np.ndarray, fit_x0: bool) -> np.ndarray:
    """The start among ``K = θa`` (ARX predictor), ``θa / 2`` and ``0`` (output error)
    with the smallest concentrated criterion ``Σ e²`` (one pass each; stable ones only)."""
    nt, n = problem.nt, problem.n
    best, best_cost, best_factor = phi0, math.inf, 1.0
    for factor in (1.0, 0.5, 0.0):
        phi = phi0.copy()
        phi[nt : nt + n] = factor * phi0[:n]
        if not problem.stable(phi):
            continue
        ok, e, _ = problem.residuals(phi)
        if ok:
            cost = float(e @ e)
            if cost < best_cost:
                best, best_cost, best_factor = phi, cost, factor
    if fit_x0 and best_factor != 1.0:
        best = _fit_x0(problem, best)
    return best


def _mad(x: np.ndarray) -> float:
    """The uncentred MAD scale of residuals, :func:`robustid.robust._scale.mad_scale`."""
    return mad_scale(x, center=False)


def _robust_scale(e: np.ndarray) -> float:
    """The MAD scale of ``e``, or its RMS where more than half of ``e`` is exactly 0 (a
    noise-free record); 0 only for a perfect fit, where a Huber bound means nothing."""
    sigma = _mad(e)
    return sigma if not sigma == 0.0 else float(np.sqrt(np.mean(e * e)))


def _huber_factor(r: np.ndarray, c) -> float:
    """``mean ψ² / (mean ψ')²`` of Huber's ψ at ``r`` (1 for least squares and ``r²`` = 1)."""
    if c is None:
        return float(np.mean(r * r))
    psi = np.clip(r, -c, c)
    dpsi = np.mean(np.abs(r) <= c)
    if dpsi <= 0.0:
        return math.inf
    return float(np.mean(psi * psi) / dpsi**2)


def _safe_inv(F: np.ndarray) -> np.ndarray:
    try:
        return np.linalg.inv(F)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(F)


# --------------------------------------------------------------------------------------
# the optimisers


def _huberise(e, J, tau):
    """Residuals ``f`` with ``Σ f² = Σ ρ_H(e)`` (scipy's Huber ρ, scale ``tau``) and ``∂f``.

    ``f = e`` for ``|e| <= tau``, ``sign(e) √(2 tau |e| − tau²)`` beyond: the bounded
    criterion written as a sum of squares, so MINPACK's Levenberg–Marquardt minimises
    it exactly (``f`` is C¹ at ``|e| = tau``).
    """
    a = np.abs(e)
    out = a > tau
    if not np.any(out):
        return e, J
    f = e.copy()
    f[out] = np.sign(e[out]) * np.sqrt(2.0 * tau * a[out] - tau * tau)
    if J is None:
        return f, None
    scale = np.ones_like(e)
    scale[out] = tau / np.abs(f[out])
    return f, J * scale[:, None]


#: Weight of the damping towards the start along a thin input's unidentified directions,
#: relative to each parameter's own curvature (adds ``RIDGE² × diag`` to the information).
#: On 4-line periodic records of 1000 samples at order 6, 3e-4 halved the drift along the
#: unidentified directions at a cost below 0.2 in ℓ; 1e-3 cut it 3–7 times but cost up to
#: 11 in ℓ (the noise does tell those directions a little).
RIDGE = 3e-4


def _ridge(problem, phi0, diagonal) -> np.ndarray:
    """Weights ``w`` of the damping residuals ``w (φ − φ0)`` on the ``θ`` entries of ``φ``
    (0 for a persistently exciting input, so that nothing changes there)."""
    w = np.zeros(phi0.size)
    if problem.unidentified:
        w[: problem.nt] = RIDGE * np.sqrt(np.clip(diagonal[: problem.nt], 0.0, None))
    return w


def gauss_newton_decrease(g: np.ndarray, J: np.ndarray, *, pseudo: bool = False) -> float:
    r"""The decrease of the cost ``½ Σ f²`` that the Gauss-Newton step predicts from the
    gradient ``g = Jᵀ f`` (p,) and the Jacobian ``J`` (M, p): ``½ gᵀ (JᵀJ)⁻¹ g``. Where
    ``JᵀJ`` is numerically singular (an eigenvalue below numpy's ``pinv`` cut-off:
    directions without a standard error) it is ``inf``, along which the prediction means
    nothing; with ``pseudo`` the pseudo-inverse instead (the state-space refinement's
    local coordinates, :func:`robustid.subspace._fit.remaining_decrease`).

    With the concentrated criterion ``−ℓ = (N / 2) log Σ f² + const`` (``N`` samples) the
    step lowers ``−ℓ`` by about ``N ½ gᵀ (JᵀJ)⁻¹ g / Σ f²``, half the step's squared length
    in standard errors (``cov θ = σ² (JᵀJ)⁻¹``, ``σ² = Σ f² / N``).

    Examples
    --------
    >>> import numpy as np
    >>> J = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    >>> f = np.array([1.0, 2.0, 3.0])     # the step removes the first two residuals
    >>> float(gauss_newton_decrease(J.T @ f, J)), gauss_newton_decrease(f[:2], J[:, [0, 0]])
    (2.5, inf)
    >>> round(gauss_newton_decrease(J[:, [0, 0]].T @ f, J[:, [0, 0]], pseudo=True), 12)
    0.5
    """
    gram = J.T @ J
    if pseudo:
        return float(0.5 * g @ np.linalg.pinv(gram, hermitian=True) @ g)
    w, V = np.linalg.eigh(gram)
    if not w[0] > max(J.shape) * np.finfo(float).eps * w[-1]:
        return math.inf
    c = V.T @ g
    return float(0.5 * np.sum(c**2 / w))


def _settled(achieved: float, predicted: float, left: float) -> bool:
    """Whether an accepted step ends the fit: the Gauss-Newton step left would lower ``−ℓ``
    by less than :data:`SETTLED` (``left``), and the quadratic model that predicts it is
    trusted because the step just taken realised at least :data:`TRUSTED` of the decrease
    the model predicted for the full Gauss-Newton step there (``achieved`` against
    ``predicted``). Otherwise the fit goes on to MINPACK's relative tolerance.

    Examples
    --------
    >>> _settled(1.2, 1.3, 1e-4), _settled(0.3, 1.3, 1e-4), _settled(1.2, 1.3, 0.1)
    (True, False, False)
    """
    return left < SETTLED and achieved >= TRUSTED * predicted


class _Settled(Exception):  # noqa: N818 (a stop, not an error)
    """Raised by the Jacobian callback to end MINPACK's iterations at the point ``x``."""

    def __init__(self, x: np.ndarray):
        super().__init__()
        self.x = x.copy()


def _optimise_innovations(problem, phi0, huber, maxiter):
    """MINPACK's Levenberg–Marquardt on the residuals, damped towards the start along a
    thin input's unidentified directions (:data:`RIDGE`: Tikhonov residuals, the
    "Regularization" of MATLAB's ``pem``), where the likelihood is flat and the steps
    would otherwise wander with the noise."""
    ok, e0, J0 = problem.residuals(phi0, True)  # cached for the optimiser's first call
    if not ok or not problem.stable(phi0):
        return None, "the start is not a stable predictor (A − K C unstable or diverged)", 0
    w = _ridge(problem, phi0, np.sum(J0 * J0, axis=0))
    big = np.full(e0.size + w.size, 1e6 * (np.sqrt(np.mean(e0 * e0)) + 1.0))
    tau = None

    calls = [0]  # evaluations of fun, as least_squares counts them
    last = {}  # −ℓ and its Gauss-Newton prediction at the last point the Jacobian was asked at

    def fun(phi):
        calls[0] += 1
        if problem.stable(phi):
            ok, e, _ = problem.residuals(phi, True)  # the Jacobian is asked for next
            if ok:
                f = e if tau is None else _huberise(e, None, tau)[0]
                return np.concatenate([f, w * (phi - phi0)])
        return big

    def jac(phi):
        # MINPACK asks for the Jacobian at each point it accepts and has not stopped at
        _, e, J = problem.residuals(phi, True)
        f, J = (e, J) if tau is None else _huberise(e, J, tau)
        f = np.concatenate([f, w * (phi - phi0)])
        J = np.vstack([J, np.diag(w)])
        cost = float(f @ f)
        if not cost > 0.0:  # an exact fit: MINPACK's own tests end it
            return J
        nll = 0.5 * e.size * math.log(cost)  # −ℓ up to a constant
        # the decrease of −ℓ that the Gauss-Newton step predicts
        left = e.size * gauss_newton_decrease(J.T @ f, J) / cost
        if last and _settled(last["nll"] - nll, last["left"], left):
            raise _Settled(phi)
        last.update(nll=nll, left=left)
        return J

    def solve(x):
        """``least_squares`` from ``x``, or its result at the point it settled."""
        first = calls[0]
        last.clear()  # a new bound τ: a new criterion
        try:
            return optimize.least_squares(fun, x, **options)
        except _Settled as stop:
            return optimize.OptimizeResult(
                x=stop.x, status=2, nfev=calls[0] - first, message=(
                    "the Gauss-Newton step left is below a tenth of a standard error"))

    options = dict(
        jac=jac, method="lm", x_scale="jac", max_nfev=maxiter, ftol=_TOL, xtol=_TOL
    )
    if huber is None:
        res = solve(phi0)
        return res, res.message, res.nfev
    sigma = _robust_scale(e0)
    if not sigma > 0.0:  # a perfect fit: nothing to bound
        res = solve(phi0)
        return res, res.message, res.nfev
    res, nfev, x = None, 0, phi0
    for _ in range(3):  # σ re-estimated from the fit's innovations
        tau = huber * sigma
        res = solve(x)
        nfev += res.nfev
        x = res.x
        ok, e, _ = problem.residuals(x)
        sigma_new = _robust_scale(e) if ok else sigma
        if res.status <= 0 or not sigma_new > 0.0 or abs(sigma_new / sigma - 1.0) < 0.1:
            break
        sigma = sigma_new
    res.sigma = sigma
    return res, res.message, nfev


def _optimise_state(problem, phi0, huber, maxiter):
    cache = {}

    def get(phi):
        key = phi.tobytes()
        if key not in cache:
            cache.clear()
            out = problem.objective(phi, huber)
            cache[key] = out
        return cache[key]

    start = get(phi0)
    if start is None:
        return None, "the filter diverged at the start", 0
    fbig = abs(start[0]) * 10.0 + 1e6
    w2 = _ridge(problem, phi0, 0.5 * np.diag(start[2])) ** 2  # damping as in the innovations

    def fun(phi):
        out = get(phi)
        if out is None:
            return fbig, np.zeros_like(phi)
        step = phi - phi0
        return out[0] + float(w2 @ step**2), out[1] + 2.0 * w2 * step

    def hess(phi):
        out = get(phi)
        return np.eye(phi.size) if out is None else out[2] + np.diag(2.0 * w2)

    res = optimize.minimize(
        fun, phi0, jac=True, hess=hess, method="trust-exact",
        options={"maxiter": maxiter, "gtol": 1e-6 * max(1, problem.obs.sum())},
    )
    return res, res.message, res.nfev

