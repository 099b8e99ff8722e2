r"""Maximum-likelihood (prediction-error) refinement of an identified model (:ref:`theory-ml`).

:func:`refine` maximises the exact Gaussian likelihood of the parameter-fixed
state-space model of :ref:`theory-conventions`, :ref:`theory-real-plant`,

.. math::

    \ell(\theta, \eta) = -\tfrac12 \sum_{k \in \mathcal O}
        \bigl[\log(2\pi S_k) + \nu_k^2 / S_k\bigr],\qquad
    \nu_k = y[k] - C\hat x[k|k-1],\quad S_k = C P[k|k-1] C^T + R,

computed by a Kalman filter in which every flagged (``outliers``) or missing sample is
left out of the sum and skips the measurement update (:math:`\mathcal O` the samples
used). It starts from the robust PLID's estimate and returns an :class:`MLResult` with
standard errors, confidence intervals and AIC/BIC (statsmodels style).

Noise models
------------
``noise="innovations"`` (default)
    The innovations form :math:`x[k+1] = A x + B\tilde u + c e_1 + K\nu[k]`,
    :math:`y = C x + \nu`, :math:`\nu \sim N(0, R_\nu)`, with a free gain ``K``
    (``n`` parameters: the ARMAX ``C`` polynomial, ``C(z) = det(zI − A + K C)``).
    ``K = θa`` is the ARX (equation-error) predictor, ``K = 0`` the output-error one.
    Every covariance is proportional to :math:`R_\nu` (``Q = K R Kᵀ``, cross covariance
    ``K R``), so the filter runs with :math:`P = R_\nu p`, :math:`S_k = R_\nu s_k`, and
    :math:`R_\nu` is concentrated out exactly:
    :math:`-2\ell = N\log(\sum \nu_k^2/s_k) + \sum\log s_k + \text{const}
    = N \log \sum e_k^2 + \text{const}` with
    :math:`e_k = \nu_k s_k^{-1/2} \bar s^{1/2}` (:math:`\bar s` the geometric mean of
    :math:`s_k`), minimised by :func:`scipy.optimize.least_squares` (stopped, too, where
    the Gauss–Newton step left is below a tenth of a standard error:
    ``likelihood._problem.SETTLED``). With ``P[0] = 0``
    and no gap ``P`` stays 0 and the gain is ``K``; after a gap ``P`` grows and the gain
    is the exact time-varying one.
``noise="state"``
    Given ``R`` and state noise ``Q``: :math:`x[k+1] = A x + B\tilde u + c e_1 + w`,
    :math:`z = C x + v`, ``P`` by the Riccati recursion; only ``θ`` is estimated
    (:func:`scipy.optimize.minimize`, ``trust-exact``, with the exact gradient and the
    Fisher information as Hessian). The efficiency reference of :ref:`theory-efficiency`.
    With ``R=None``, ``Q`` is the state noise *relative to* ``R`` (``Q = 1``: the
    ``Q = R`` of :func:`~robustid.identify`) and ``R`` is concentrated out exactly as in
    the innovations form (one noise parameter; the estimate does not depend on the scale
    of a guessed ``R``, which with known noise it does through ``Σ log S_k``).

What is exact
-------------
* The likelihood and its derivatives: the numba-compiled filter of
  :mod:`robustid.likelihood._kernel` propagates the forward sensitivities
  ``∂x̂/∂φ`` and ``∂P/∂φ`` in the same pass (no finite differences).
* The initial state ``x̂[0]`` is a free parameter with ``P[0] = 0`` (the "estimate"
  initial state of MATLAB's ``pem``), equivalent to concentrating it out by least squares;
  it is not counted in ``n_params``. With input delays the first ``max(nk) − 1`` outputs
  are left out of ``ℓ`` (the inputs from before the record still reach them through the
  delay) and ``x̂[0]`` is the state at sample ``max(nk) − 1``, where the filter starts:
  the delay states are then free too (MATLAB estimates them).
* A missing *output* is exact (the update is skipped). A missing *input* is not modelled:
  it is held at its previous value and the ``n`` outputs it reaches through the
  one-step predictor are treated as missing too (exact for the ARX predictor, whose
  memory is ``n`` samples; an approximation otherwise).
* The covariance of ``θ̂`` is the inverse of the Gauss–Newton (Fisher) information at the
  optimum: :math:`\hat\sigma^2 (J^TJ)^{-1}` in the innovations form, :math:`(\sum
  \partial\nu\partial\nu^T/S + \tfrac12 \partial S\partial S^T/S^2)^{-1}` with known
  noise; with the Huber bound multiplied by Huber's factor
  :math:`\overline{\psi^2}/\overline{\psi'}^2`.

Huber bound
-----------
``huber=c`` bounds the influence of the normalised innovations: ``least_squares`` with
``loss="huber"`` and ``f_scale = c σ`` (σ the MAD scale of the normalised innovations,
re-estimated once after the fit) in the innovations form, :math:`\rho_H` in place of
:math:`r^2/2` inside :math:`-\ell` with known noise. ``llf`` (and AIC/BIC) are always
the Gaussian log-likelihood at the estimate.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from statsmodels.tools import sm_exceptions

from .._blas import one_blas_thread
from ..exceptions import RobustIDWarning
from ..robust.offline.arx import unidentified_count
from ._problem import (
    _best_gain,
    _data,
    _fit_x0,
    _mask,
    _optimise_innovations,
    _optimise_state,
    _Problem,
    _samples,
    _state_noise,
    _structure,
    _vector,
)
from ._result import MLResult, _fallback, _result

__all__ = ["refine", "loglike", "MLResult", "ConvergenceWarning", "NOISE_MODELS"]

NOISE_MODELS = ("innovations", "state", "auto")
#: ``focus="auto"`` of :func:`robustid.identify`: the output-error model replaces the
#: noise model when the noise model's free-run simulation error on the estimation data is
#: this many times larger (the state-space family's margin,
#: :func:`robustid.subspace._identify.focus_margin`, is this without flagged samples).
FOCUS_RATIO = 1.25


class ConvergenceWarning(RobustIDWarning, sm_exceptions.ConvergenceWarning):
    """An iterative estimate did not converge; the start was kept.

    A :class:`~robustid.RobustIDWarning` and statsmodels' ``ConvergenceWarning`` (a
    ``UserWarning``): filters written for statsmodels catch it too.

    Examples
    --------
    >>> import warnings
    >>> from robustid import ConvergenceWarning
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("no convergence", ConvergenceWarning)
    >>> caught[0].category.__name__
    'ConvergenceWarning'
    """


# --------------------------------------------------------------------------------------
# the public function


@one_blas_thread
def refine(
    u,
    y,
    structure,
    theta0,
    *,
    outliers=None,
    noise: str = "innovations",
    R=None,
    Q=None,
    huber: float | None = 3.0,
    K0=None,
    x0=None,
    maxiter: int = 200,
    dt: float = 1.0,
) -> MLResult:
    r"""Maximum-likelihood (prediction-error) refinement of ``theta0`` (:ref:`theory-ml`).

    See the module docstring for the model, the noise forms and what is exact.

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
        Inputs (NaN: missing, see the module docstring).
    y : array_like, shape (N,)
        Measured output (NaN: missing).
    structure : robustid.model.esr.Structure or int
        Model structure (an int is the SISO order ``n``, delay 1, no offset).
    theta0 : array_like, shape (n_theta,)
        Start, public order ``[a1 … an, b_1, …, b_m, (c)]`` (the robust PLID's estimate).
    outliers : array_like of bool, shape (N,), optional
        Flagged samples, treated as missing.
    noise : {"innovations", "state", "auto"}
        Free innovations gain ``K`` and variance ``R_ν`` (default), or the state noise
        ``Q`` with the given (or estimated) ``R``; ``"auto"`` fits the innovations form and
        the state-noise form with ``Q`` relative to an estimated ``R`` (default ``Q = R``)
        and returns the one with the smaller BIC (``candidates``: both BICs; see
        :ref:`theory-noise-models`).
    R : float, optional
        Measurement-noise variance (``noise="state"`` only); None: estimated
        (concentrated out), ``Q`` then relative to ``R``.
    Q : float or array_like (n, n), optional
        State-noise covariance, a scalar meaning ``Q I`` (``noise="state"`` only,
        required there); relative to ``R`` when ``R`` is None.
    huber : float or None
        Bound ``c`` on the normalised innovations (Huber's ρ); None: plain Gaussian.
    K0 : array_like (n,), optional
        Start of ``K``. Default: the best (smallest concentrated criterion, stable
        predictor) of ``θa`` (the ARX predictor's gain), ``θa / 2`` and ``0`` (output
        error); on both equation-error and output-error data this needs fewer
        evaluations than a fixed start.
    x0 : array_like (n,), optional
        Start of the initial state (default: least squares given ``theta0``), the state at
        sample ``max(nk) − 1`` (module docstring, "What is exact").
    maxiter : int
        Most function evaluations (``least_squares``) / iterations (``trust-exact``).
    dt : float
        Sample time of ``MLResult.tf``.

    Returns
    -------
    MLResult

    Raises
    ------
    ValueError
        Wrong shapes, non-finite ``theta0`` / ``K0`` / ``x0``, bad ``noise`` / ``R`` /
        ``Q`` / ``huber``, too few usable samples; the message names the argument.

    Warns
    -----
    ConvergenceWarning
        The optimiser did not converge (or would return non-finite values); ``theta0``
        is kept and ``converged`` is False. With ``noise="auto"`` once, about the fit
        returned (one that did not converge only when neither form did).

    See Also
    --------
    robustid.identify : Runs this refinement as its last stage, on the flagged samples.
    robustid.select_structure : Ranks orders and delays by the criteria of this fit.
    robustid.Model.compare : The validation fit of the refined model on new data.

    References
    ----------
    .. [1] L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import refine
    >>> rng = np.random.default_rng(1)
    >>> u = rng.normal(size=500)
    >>> x = np.zeros(500)
    >>> for k in range(499):                      # output error: y = G u + white noise
    ...     x[k + 1] = 0.9 * x[k] + 0.5 * u[k]
    >>> y = x + 0.2 * rng.normal(size=500)
    >>> fit = refine(u, y, 1, [-0.85, 0.45], outliers=np.arange(500) % 50 == 7)
    >>> np.round(fit.params, 2), bool(abs(fit.K[0]) < 0.1), fit.nobs
    (array([-0.9,  0.5]), True, 490)
    """
    fit = _estimate(u, y, structure, theta0, outliers=outliers, noise=noise, R=R, Q=Q,
                    huber=huber, K0=K0, x0=x0, maxiter=maxiter, dt=dt)
    message = nonconvergence(fit)
    if message is not None:  # refine, its BLAS-thread wrapper: the caller's line
        warnings.warn(message, ConvergenceWarning, stacklevel=3)
    return fit


def nonconvergence(fit: MLResult) -> str | None:
    """The :class:`ConvergenceWarning` that :func:`refine` issues for ``fit`` (None when
    it converged): what a caller reports about a fit of :func:`_estimate`.

    Examples
    --------
    >>> import numpy as np
    >>> u = np.random.default_rng(0).normal(size=200)
    >>> y = np.convolve(u, [0.0, 1.0])[:200]
    >>> nonconvergence(_estimate(u, y, 1, [-0.5, 1.0], maxiter=1))  # doctest: +ELLIPSIS
    'refine did not converge (...); theta0 is kept'
    """
    if fit.converged:
        return None
    return f"refine did not converge ({fit.message}); theta0 is kept"


def _estimate(u, y, structure, theta0, *, outliers=None, noise: str = "innovations", R=None,
              Q=None, huber: float | None = 3.0, K0=None, x0=None, maxiter: int = 200,
              dt: float = 1.0) -> MLResult:
    """:func:`refine` without its warning: whether the fit converged, and why not, are
    ``converged`` and ``message`` of the result (:func:`nonconvergence` words them)."""
    st = _structure(structure)
    n, nt = st.order, st.n_theta
    if noise not in NOISE_MODELS:
        raise ValueError(f"noise must be one of {NOISE_MODELS}, got {noise!r}")
    if noise == "auto":
        return _auto(u, y, st, theta0, outliers=outliers, Q=Q, R=R, huber=huber, K0=K0,
                     x0=x0, maxiter=maxiter, dt=dt)
    innov = noise == "innovations"
    uu, yy = _data(st, u, y)
    N = yy.size
    theta0 = _vector(theta0, "theta0", nt)
    flagged = _mask(outliers, N)
    if huber is not None:
        huber = float(huber)
        if not math.isfinite(huber) or huber <= 0.0:
            raise ValueError(f"huber must be None or a positive bound, got {huber!r}")
    if isinstance(maxiter, bool) or not isinstance(maxiter, int | np.integer) or maxiter < 1:
        raise ValueError(f"maxiter must be an integer >= 1, got {maxiter!r}")
    if dt is None or not (float(dt) > 0.0 and math.isfinite(float(dt))):
        raise ValueError(f"dt must be a positive sample time, got {dt!r}")
    if innov:
        if R is not None or Q is not None:
            raise ValueError("R and Q are given with noise='state' only (innovations: estimated)")
        Qm = None
        Rv = None
    else:
        Rv = None
        if R is not None:
            Rv = float(R)
            if not math.isfinite(Rv) or Rv <= 0.0:
                raise ValueError(f"R must be a positive variance, got {R!r}")
        Qm = _state_noise(Q, n)
        if K0 is not None:
            raise ValueError("K0 is used with noise='innovations' only")
    theta_esr0 = st.from_public(theta0)
    K_start = theta_esr0[:n].copy() if K0 is None else _vector(K0, "K0", n)

    ur, y_used, obs, missing = _samples(st, uu, yy, flagged)
    n_flag = int(np.sum(flagged & ~missing))
    nobs = int(obs.sum())
    n_params = nt + (n + 1 if innov else int(Rv is None))
    if nobs < n_params + n + 1:
        raise ValueError(
            f"y has {nobs} usable samples (not flagged, not missing, not before the "
            f"delay); at least "
            f"{n_params + n + 1} are needed for {n_params} parameters and the initial state"
        )
    problem = _Problem(st, ur, y_used, obs, innov, Qm, Rv)
    problem.unidentified = unidentified_count(ur[:, : st.dim_u], n, offset=st.offset)

    parts = [theta_esr0] + ([K_start] if innov else [])
    x_start = np.zeros(n) if x0 is None else _vector(x0, "x0", n)
    phi0 = np.concatenate(parts + [x_start])
    if x0 is None:
        phi0 = _fit_x0(problem, phi0)
    if innov and K0 is None:
        phi0 = _best_gain(problem, phi0, x0 is None)

    with np.errstate(all="ignore"):  # a trial point may overflow the predictor
        if problem.concentrated:
            res, message, nfev = _optimise_innovations(problem, phi0, huber, maxiter)
            converged = res is not None and res.status > 0
        else:
            res, message, nfev = _optimise_state(problem, phi0, huber, maxiter)
            converged = res is not None and bool(res.success)
        phi = res.x if res is not None else phi0
        if converged and not (np.all(np.isfinite(phi)) and problem.stable(phi)):
            converged, message = False, "the optimum is not finite or not a stable predictor"
        if not converged:
            phi = phi0
        result = _result(problem, phi, huber, res if converged else None)
    if result is None:  # the statistics at the estimate are not finite: keep the start
        if converged:
            converged, message = False, "non-finite statistics at the optimum"
        with np.errstate(all="ignore"):
            result = _result(problem, phi0, huber, None)
    if result is None:  # not even the start gives finite statistics
        result = _fallback(problem, phi0)
    result.update(
        structure=st, noise=noise, huber=huber, converged=bool(converged),
        message=str(message), n_iter=int(nfev), nobs=nobs, n_flagged=n_flag,
        n_missing=int(missing.sum()), n_params=n_params, dt=float(dt),
    )
    return MLResult(**result)


def _auto(u, y, st, theta0, *, outliers, Q, R, K0, **options) -> MLResult:
    """Both noise forms (state noise: ``Q`` relative to an estimated ``R``, default
    ``Q = R``); the one with the smaller BIC, ``candidates`` holding both BICs.

    The state-noise form is fitted first; its steady-state predictor (``θ`` and the
    Kalman gain) starts the innovations form, which nearly nests it: that fit then needs
    fewer evaluations and no search of the start of ``K``, and ends within the
    optimiser's tolerance of the fit from ``theta0``. A form that did not converge is
    chosen only when neither did (then :func:`refine` warns once, about the one returned)."""
    if R is not None:
        raise ValueError("R must be None with noise='auto' (it is estimated)")
    fits = {}
    for form in ("state", "innovations"):
        start = theta0
        extra = {"K0": K0} if form == "innovations" else {"Q": 1.0 if Q is None else Q}
        if form == "innovations" and K0 is None and fits["state"].converged:
            state = fits["state"]
            gain = state.predictor_gain
            if gain is not None:
                start, extra = state.params, {"K0": gain}
        fits[form] = _estimate(u, y, st, start, outliers=outliers, noise=form, **extra,
                               **options)
    fits = {form: fits[form] for form in ("innovations", "state")}  # ties: innovations
    usable = {k: f for k, f in fits.items() if f.converged} or fits
    best = min(usable.values(), key=lambda f: f.bic)
    best.candidates = {k: f.bic for k, f in fits.items()}
    return best


def loglike(
    u,
    y,
    structure,
    theta,
    *,
    K=None,
    R=None,
    Q=None,
    x0=None,
    outliers=None,
    noise: str = "innovations",
) -> float:
    r"""The exact Gaussian log-likelihood ``ℓ`` of :func:`refine` at fixed parameters.

    Flagged and missing samples skip the update and do not enter ``ℓ``; ``P[0] = 0``.

    Parameters
    ----------
    u, y, structure
        As in :func:`refine`.
    theta : array_like (n_theta,)
        Public order ``[a, b_1, …, b_m, (c)]``.
    K : array_like (n,), optional
        Innovations gain (default ``θa``, the ARX predictor).
    R : float, optional
        Innovation / measurement variance; in the innovations form None gives the
        concentrated ``ℓ`` (``R`` at its ML value ``mean(ν²/s)``), required with
        ``noise="state"``.
    Q : float or (n, n)
        State noise (``noise="state"``).
    x0 : array_like (n,), optional
        Initial state ``x̂[0]`` (default 0), at sample ``max(nk) − 1`` where the filter
        starts.
    outliers, noise
        As in :func:`refine`.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import loglike
    >>> y = np.array([0.0, 1.0, 0.5, np.nan, 0.2])
    >>> u = np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    >>> ll = loglike(u, y, 1, [-0.5, 1.0], R=1.0)   # ν = [0, 0, 0, ·, 0.075], S_4 = 1.25
    >>> bool(np.isclose(ll, -0.5 * (4 * np.log(2 * np.pi) + np.log(1.25) + 0.075**2 / 1.25)))
    True
    """
    st = _structure(structure)
    n = st.order
    if noise not in NOISE_MODELS[:2]:
        raise ValueError(f"noise must be one of {NOISE_MODELS[:2]}, got {noise!r}")
    innov = noise == "innovations"
    uu, yy = _data(st, u, y)
    flagged = _mask(outliers, yy.size)
    theta_esr = st.from_public(_vector(theta, "theta", st.n_theta))
    ur, y_used, obs, _ = _samples(st, uu, yy, flagged)
    if not obs.any():
        raise ValueError("y has no usable sample")
    if innov:
        Qm, Rv = None, None
        if R is not None:
            Rv = float(R)
            if not math.isfinite(Rv) or Rv <= 0.0:
                raise ValueError(f"R must be a positive variance, got {R!r}")
        gain = [theta_esr[:n].copy() if K is None else _vector(K, "K", n)]
    else:
        Rv = None
        if R is not None:
            Rv = float(R)
            if not math.isfinite(Rv) or Rv <= 0.0:
                raise ValueError(f"R must be a positive variance, got {R!r}")
        Qm, gain = _state_noise(Q, n), []
    problem = _Problem(st, ur, y_used, obs, innov, Qm, Rv)
    x_start = np.zeros(n) if x0 is None else _vector(x0, "x0", n)
    ok, nu, s, _, _ = problem.run(np.concatenate([theta_esr, *gain, x_start]), False)
    if not ok:
        return -math.inf
    if Rv is None:  # concentrated: R at its ML value
        S = float(np.mean(nu * nu / s)) * s
    else:
        S = s if not innov else Rv * s
    return float(-0.5 * np.sum(np.log(2.0 * math.pi * S) + nu * nu / S))

