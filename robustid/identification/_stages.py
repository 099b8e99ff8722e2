"""The stages of :func:`robustid.identify` (:mod:`robustid.identification`): the flags
from robust prediction errors, the state at rest, the maximum-likelihood refinement with
its choice of noise model and focus, and the steady-state predictor gain.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..model import esr
from ..robust._scale import GROSS_SIGMAS, mad_scale

#: A sample is flagged when its prediction error exceeds this many robust standard
#: deviations of the prediction errors.
FLAG_SIGMAS = GROSS_SIGMAS
#: ``focus="auto"``: the output-error model replaces the noise model when the noise
#: model's free-run simulation error on the estimation data is this many times larger.
FOCUS_RATIO = 1.25
#: refine options of the output-error model (no state noise, ``R`` estimated)
OUTPUT_ERROR = {"noise": "state", "Q": 0.0}


def _flag(errors: np.ndarray) -> np.ndarray:
    """Prediction errors beyond ``FLAG_SIGMAS`` robust standard deviations."""
    scale = mad_scale(errors)
    if not scale > 0.0:
        return np.zeros(errors.size, bool)
    with np.errstate(invalid="ignore"):
        return np.abs(errors - np.nanmedian(errors)) > FLAG_SIGMAS * scale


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


def _refine(structure, u, u_held, z, theta0, flagged, noise, focus: str, form=None,
            alternative=None):
    """The maximum-likelihood stage: known noise, or the noise model chosen by BIC (state
    noise ``Q ∝ R`` or a free innovations gain), checked against the output-error model for
    the simulation ``focus`` (module docstring). Returns the result and the refine options
    it used (``form``: repeat those instead of choosing again). A given noise model and
    the output-error check are also fitted from ``alternative`` (the offline start), the
    converged fit of higher likelihood kept: their local optimisers can stay where a start
    biased by a wrong ``Q`` left them, and the output-error likelihood has local optima."""
    from ..likelihood import refine as ml_refine

    def fit(start, options):
        return ml_refine(u, z, structure, start, outliers=flagged, **options)

    def quiet_fit(start, options):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            return fit(start, options), caught

    def kept(fits):
        """The converged fit of the highest likelihood; only its own warnings are shown."""
        result, caught = max(fits, key=lambda fc: (fc[0].converged, fc[0].llf))
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return result

    def best(starts, options):
        return kept([quiet_fit(start, options) for start in starts if start is not None])

    if form is None and noise is not None:
        form = {"noise": "state", "R": noise[0], "Q": noise[1]}
    if form is None and focus == "simulation":
        form = OUTPUT_ERROR
    if form is not None:
        return best((theta0, alternative), form), form
    ml = fit(theta0, {"noise": "auto"})
    # the form chosen, to repeat: the state-noise candidate of "auto" has Q = R (relative)
    chosen = {"noise": "state", "Q": 1.0} if ml.noise == "state" else {"noise": ml.noise}
    if focus == "prediction":
        return ml, chosen
    from ..validation import compare
    from .selection import _start  # the instrumental-variable fit: consistent for OE data

    z_used = np.where(flagged, np.nan, z)

    def simulation_error(params) -> float:
        with np.errstate(all="ignore"):
            try:
                error = 100.0 - compare(structure, params, u_held, z_used).fit
            except ValueError:  # too few unflagged samples, or constant ones: no score
                return math.inf
        return error if math.isfinite(error) else math.inf

    fits = [quiet_fit(ml.params, OUTPUT_ERROR)]
    first = simulation_error(fits[0][0].params) if fits[0][0].converged else math.inf
    # the output-error likelihood has local optima: a start that simulates better already,
    # before any refinement, than the fit from the noise model's estimate is refined too
    for start in (alternative, _start(structure, u, z, flagged)):
        if start is not None and simulation_error(start) < first:
            fits.append(quiet_fit(start, OUTPUT_ERROR))
    oe = kept(fits)
    if not oe.converged:
        return ml, chosen
    e_oe = first if oe is fits[0][0] else simulation_error(oe.params)
    if FOCUS_RATIO * e_oe < simulation_error(ml.params):
        return oe, OUTPUT_ERROR
    return ml, chosen
