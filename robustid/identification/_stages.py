"""Shared pieces of the stages of :func:`robustid.identify`
(:mod:`robustid.identification.pipeline`) and
of :func:`robustid.select_structure`: the events a stage reports, the flags from robust
prediction errors, the state at rest, the instrumental-variable ARX start of a candidate,
and the maximum-likelihood refinement with its choice of noise model and focus.

No stage warns: a stage calls the quiet form of a lower layer (the offline start's
``_initial_guess``, whose fallbacks are :class:`~robustid.robust.offline.start.Fallback`
records of the guess; the likelihood's ``_estimate``, whose non-convergence is the
result's ``converged`` and ``message``; the delay scan's ``_scan_delays``, whose trial
fits' rank-deficient reweightings are its notes) and turns what it returns into :class:`Event`
records that travel up with the stage's result; the public functions emit each once
(:func:`emit`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..data._record import hold_inputs
from ..likelihood import FOCUS_RATIO
from ..model import esr
from ..robust._scale import GROSS_SIGMAS, mad_scale, median

#: A sample is flagged when its prediction error exceeds this many robust standard
#: deviations of the prediction errors.
FLAG_SIGMAS = GROSS_SIGMAS
#: refine options of the output-error model (no state noise, ``R`` estimated)
OUTPUT_ERROR = {"noise": "state", "Q": 0.0}
#: Instrumental-variable iterations of a candidate's start (:func:`iv_start`).
IV_STEPS = 2


@dataclass(frozen=True)
class Event:
    """Something a stage reports to the user: at the public surface, one warning of
    ``category`` with ``message`` (``stage`` names where it happened).

    Examples
    --------
    >>> Event("start", UserWarning, "initial_guess: …").stage
    'start'
    """

    stage: str
    category: type[Warning]
    message: str


def ml_fit(stage: str, u, z, structure: esr.Structure, start, **options):
    """The maximum-likelihood fit of ``start`` (:func:`robustid.likelihood.refine`'s quiet
    form, ``options`` its keywords) and its events: the :class:`ConvergenceWarning
    <robustid.ConvergenceWarning>` that ``refine`` would issue, as an event of ``stage``,
    when the fit did not converge (its ``converged`` and ``message`` say so).

    Examples
    --------
    >>> import numpy as np
    >>> u = np.random.default_rng(0).normal(size=200)
    >>> y = np.convolve(u, [0.0, 1.0])[:200]
    >>> ml, events = ml_fit("refine", u, y, esr.Structure(1), [-0.5, 1.0], maxiter=1)
    >>> ml.converged, [(e.stage, e.category.__name__) for e in events]
    (False, [('refine', 'ConvergenceWarning')])
    """
    from ..likelihood import ConvergenceWarning, _estimate, nonconvergence

    ml = _estimate(u, z, structure, start, **options)
    message = nonconvergence(ml)
    return ml, () if message is None else (Event(stage, ConvergenceWarning, message),)


def emit(events: Iterable[Event], stacklevel: int) -> None:
    """Warn once per distinct ``(category, message)``; ``stacklevel`` as for
    :func:`warnings.warn` called where :func:`emit` is."""
    seen = set()
    for event in events:
        key = (event.category, event.message)
        if key not in seen:
            seen.add(key)
            warnings.warn(event.message, event.category, stacklevel=stacklevel + 1)


def _flag(errors: np.ndarray) -> np.ndarray:
    """Prediction errors beyond ``FLAG_SIGMAS`` robust standard deviations."""
    scale = mad_scale(errors)
    if not scale > 0.0:
        return np.zeros(errors.size, bool)
    centre = median(errors[~np.isnan(errors)])  # np.nanmedian's value (a scale: not empty)
    with np.errstate(invalid="ignore"):
        return np.abs(errors - centre) > FLAG_SIGMAS * scale


def _rest_state(structure: esr.Structure, theta_esr, u0, y0) -> np.ndarray:
    """Plant state at rest at ``(u0, y0)``: the partial sums of the steady state,
    ``x_n = y0 − Σ b0_j u0_j`` (the output less a direct feedthrough)."""
    n, m = structure.order, structure.dim_u
    u0 = np.asarray(u0, float)
    inc = theta_esr[:n] * y0 + u0 @ theta_esr[n : n * (1 + m)].reshape(m, n)
    if structure.offset:
        inc[0] += theta_esr[-1]
    x = np.cumsum(inc)
    x[-1] = y0 - float(u0 @ structure.b0(theta_esr))
    return x


def iv_start(structure: esr.Structure, u, y, flags) -> np.ndarray | None:
    """Start of a candidate's refinement (public order): least-squares ARX on the rows of
    unflagged samples, then ``IV_STEPS`` instrumental-variable steps whose instruments are
    the regressors with the output replaced by the previous model's free-run simulation
    (the auxiliary-model IV, Ljung 1999 § 15.3). Least squares is biased when the noise
    is not white equation error, and a refinement started there may end in a local
    optimum; the IV estimate is consistent for any noise uncorrelated with the input.
    An IV step whose simulation diverges or whose system is singular is not taken; None
    without enough complete rows."""
    from ..robust.offline import arx_regressors
    from ..validation import simulate

    y = np.where(flags, np.nan, y)
    try:
        phi, target, rows = arx_regressors(u, y, structure, mask=flags)
    except ValueError:  # no complete row (e.g. every other sample missing)
        return None
    if phi.shape[0] <= phi.shape[1]:
        return None
    params = np.linalg.lstsq(phi, target, rcond=None)[0]
    theta = _public(structure, params)
    bound = 1e3 * (np.nanmax(np.abs(y)) + 1.0)
    u_held = hold_inputs(u.reshape(u.shape[0], -1))

    def simulation(theta):
        with np.errstate(all="ignore"):
            x = simulate(structure, theta, u_held)
        return x if np.all(np.abs(x) < bound) else None

    # the instruments: phi with the simulated output, missing where y is, in its output
    # columns (its first n); a simulation that is kept is finite, so phi's rows are theirs
    lags = rows[:, None] - np.arange(structure.order)
    missing = np.isnan(y)
    x_sim = simulation(theta)
    for _ in range(IV_STEPS):
        if x_sim is None:
            break
        Z = phi.copy()
        Z[:, : structure.order] = np.where(missing, np.nan, x_sim)[lags]
        try:
            step = _public(structure, np.linalg.solve(Z.T @ phi, Z.T @ target))
        except np.linalg.LinAlgError:
            break
        x_sim = simulation(step)
        if x_sim is not None:
            theta = step
    return theta


def _public(structure: esr.Structure, params: np.ndarray) -> np.ndarray:
    """ARX coefficients ``[-a, b_1, …, b_m, (b0_j …), (c)]`` in the public order."""
    n, m = structure.order, structure.dim_u
    a = -params[:n]
    b = params[n : n * (1 + m)].reshape(m, n)
    b0 = np.zeros(m)
    feed = list(structure.feedthrough)
    b0[feed] = params[n * (1 + m) : n * (1 + m) + len(feed)]
    c = params[-1] if structure.offset else 0.0
    return structure.public(structure.theta_esr(a, b, c, b0))


def _refine(structure, u, u_held, z, theta0, flagged, noise, focus: str, form=None,
            alternative=None):
    """The maximum-likelihood stage: known noise, or the noise model chosen by BIC (state
    noise ``Q ∝ R`` or a free innovations gain), checked against the output-error model for
    the simulation ``focus`` (module docstring of :mod:`robustid.identification`).
    Returns the result, the refine options it used (``form``: repeat those instead of
    choosing again), the events of the fit returned and the free-run fit (%) on the
    unflagged samples of each model it scored (``compare(…).fit``, keyed by
    ``params.tobytes()``: :func:`~robustid.identification._fitcheck.estimation_fit` of
    the one returned need not simulate it again). A given noise model and the
    output-error check are also fitted from ``alternative`` (the offline start), the
    converged fit of higher likelihood kept: their local optimisers can stay where a start
    biased by a wrong ``Q`` left them, and the output-error likelihood has local optima."""
    def fit(start, options):
        return ml_fit("refine", u, z, structure, start, outliers=flagged, **options)

    def kept(fits):
        """The converged fit of the highest likelihood, with its own events."""
        return max(fits, key=lambda fe: (fe[0].converged, fe[0].llf))

    if form is None and noise is not None:
        form = {"noise": "state", "R": noise[0], "Q": noise[1]}
    if form is None and focus == "simulation":
        form = OUTPUT_ERROR
    scores: dict[bytes, float] = {}
    if form is not None:
        ml, events = kept([fit(start, form) for start in (theta0, alternative)
                           if start is not None])
        return ml, form, events, scores
    ml, events = fit(theta0, {"noise": "auto"})
    # the form chosen, to repeat: the state-noise candidate of "auto" has Q = R (relative)
    chosen = {"noise": "state", "Q": 1.0} if ml.noise == "state" else {"noise": ml.noise}
    if focus == "prediction":
        return ml, chosen, events, scores
    from ..validation import compare

    z_used = np.where(flagged, np.nan, z)

    def simulation_error(params) -> float:
        with np.errstate(all="ignore"):
            try:
                score = compare(structure, params, u_held, z_used).fit
            except ValueError:  # too few unflagged samples, or constant ones: no score
                return math.inf
        scores[params.tobytes()] = score
        error = 100.0 - score
        return error if math.isfinite(error) else math.inf

    fits = [fit(ml.params, OUTPUT_ERROR)]
    first = simulation_error(fits[0][0].params) if fits[0][0].converged else math.inf
    # the output-error likelihood has local optima: a start that simulates better already,
    # before any refinement, than the fit from the noise model's estimate is refined too
    for start in (alternative, iv_start(structure, u, z, flagged)):
        if start is not None and simulation_error(start) < first:
            fits.append(fit(start, OUTPUT_ERROR))
    oe, oe_events = kept(fits)
    if not oe.converged:
        return ml, chosen, events, scores
    e_oe = first if oe is fits[0][0] else simulation_error(oe.params)
    if FOCUS_RATIO * e_oe < simulation_error(ml.params):
        return oe, OUTPUT_ERROR, oe_events, scores
    return ml, chosen, events, scores
