r"""The stages of :func:`robustid.identify`, each a small object with one job.

:func:`run` fits one structure by the sequence

1. :class:`GrossScreen` — the samples far from the output's local median
   (:func:`~robustid.robust.offline.arx.gross_screen`), shared by the start and the model screens;
2. :class:`OfflineStart` — robust ARX regression (:func:`~robustid.robust.offline.initial_guess`)
   or the thesis' start ``s(0) = 0, P(0) = 10³`` (``init=None``): a :class:`Start`;
3. :class:`RobustPass` — :class:`~robustid.RobustPLID` (``psi``) over the record from the
   start, the start's flagged samples missing; its prediction errors beyond
   ``FLAG_SIGMAS`` robust standard deviations are suspect;
4. :class:`ModelScreen` — the model-based screen
   (:func:`~robustid.robust.offline.model_screen`) of the robust pass's model;
5. a :class:`Refinement` — :class:`MaximumLikelihood` (``refine="ml"``) or
   :class:`LeastSquaresPass` (``refine=None``); any object with the same call is one.

Every stage reads one :class:`Options` record and returns what happened: its result and
its :class:`~robustid.identification._stages.Event` records; :func:`robustid.identify` emits those
once. :func:`robustid.select_structure` flags the outliers shared by all candidates by
:func:`run` on one moderate model (:func:`robustid.identification.selection.common_flags`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from ..data._record import hold_inputs
from ..model import esr
from ..online.plid import RobustPLID
from ..robust._scale import GROSS_SIGMAS, mad_scale
from ..robust.offline.arx import gross_screen
from ..robust.offline.screen import ScreenRecord
from ..robust.offline.start import Fallback, InitialGuess, _initial_guess, fallback_warnings
from ..robust.psi import HardRejection
from ._stages import Event, _flag, _refine, _rest_state

__all__ = ["GrossScreen", "LeastSquaresPass", "MaximumLikelihood", "ModelScreen",
           "OfflineStart", "Options", "Outcome", "Problem", "Refined", "Refinement",
           "RobustPass", "Start", "run"]

#: Hard-rejection threshold (innovation standard deviations) of the ``refine=None`` pass.
FINAL_REJECTION = GROSS_SIGMAS
#: Parameter block of P0 when ``init`` is None (the thesis' s(0) = 0, P(0) = 10³).
THESIS_P0 = 1e3
#: Parameter block of the final pass's P0 when ``init`` is None (T 5.3: close guess, P(0)=10).
CLOSE_P0 = 10.0


@dataclass(frozen=True)
class Options:
    """The settings every stage reads (those of :func:`robustid.identify`).

    ``refine`` is ``"ml"``, None or a :class:`Refinement`; ``plid`` holds the further
    :class:`~robustid.RobustPLID` options; ``x0``, ``P0`` replace the robust pass's start.

    Examples
    --------
    >>> Options(init="mm").init, Options().known_noise
    ('mm', False)
    """

    psi: Any = "hampel_tanh"
    init: str | None = "lts"
    refine: Any = "ml"
    focus: str = "auto"
    window: int | None = None
    R: float | None = None
    Q: float | None = None
    dt: float = 1.0
    random_state: Any = None
    instruments: int | None = None
    x0: Any = None
    P0: Any = None
    plid: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def known_noise(self) -> bool:
        """``Q`` given (``R`` then given or the start's): the refinement keeps the noise."""
        return self.Q is not None


@dataclass(frozen=True)
class Problem:
    """One structure on one record: ``u`` (N, m) the inputs, ``held`` (N, m) the inputs
    with missing samples held (zero-order hold), ``z`` (N,) the output with NaN where a
    sample is ``missing`` (NaN in the output or in an input)."""

    structure: esr.Structure
    u: np.ndarray
    held: np.ndarray
    z: np.ndarray
    missing: np.ndarray

    @classmethod
    def of(cls, structure: esr.Structure, u, y) -> Problem:
        """The problem of ``structure`` on the record ``(u, y)``; ValueError when every
        sample is missing or the present outputs are constant."""
        uu = structure.inputs(u)
        missing = ~(np.isfinite(y) & np.all(np.isfinite(uu), axis=1))
        if missing.all():
            raise ValueError("every sample is missing (NaN in y or in an input)")
        if np.ptp(y[~missing]) == 0.0:
            raise ValueError("y is constant (a dead sensor, or the wrong column?): it "
                             "carries nothing to identify")
        return cls(structure, uu, hold_inputs(uu), np.where(missing, np.nan, y), missing)

    @functools.cached_property
    def screen(self) -> ScreenRecord:
        """The model screen of this record (:class:`ModelScreen`), prepared once."""
        return ScreenRecord(self.structure, self.held, self.z)

    def input_argument(self, u: np.ndarray) -> np.ndarray:
        """``u`` (N, m) as the filters take it: (N,) for one input."""
        return u[:, 0] if self.structure.dim_u == 1 else u

    def plid(self, options: Options, **kwargs) -> RobustPLID:
        """A :class:`~robustid.RobustPLID` of the structure with the options' extras."""
        return RobustPLID(self.structure, dt=options.dt, **kwargs, **options.plid)


@dataclass(frozen=True)
class Start:
    """The start of the robust pass: ``theta`` and ``P_theta`` (ESR order), the noise
    variance ``R``, the samples it flagged (``outliers``, (N,)), the gross flags for the
    later screens (``gross``), the offline fit (``guess``; None with ``init=None``), and
    the events of its fallbacks (the ``UserWarning`` messages of
    :func:`~robustid.robust.offline.initial_guess`, :func:`fallback_warnings
    <robustid.robust.offline._fallbacks.fallback_warnings>`, emitted at the surface)."""

    theta: np.ndarray
    P_theta: np.ndarray
    R: float | None
    outliers: np.ndarray
    gross: np.ndarray
    guess: InitialGuess | None
    events: tuple[Event, ...] = ()

    @property
    def method(self) -> str | None:
        """The regression that made the start (``"lts"``, …, ``"ls"``; None: no fit)."""
        return None if self.guess is None else self.guess.regression

    @property
    def iv(self) -> bool:
        """Whether the 2SLS step refined it."""
        return self.guess is not None and self.guess.iv

    @property
    def fallbacks(self) -> tuple[Fallback, ...]:
        """Where the start left its default path (empty: nowhere, or no offline fit)."""
        return () if self.guess is None else self.guess.fallbacks


class GrossScreen:
    """Stage 1: the gross screen of ``z`` (:func:`~robustid.robust.offline.arx.gross_screen`)."""

    def __call__(self, problem: Problem) -> np.ndarray:
        z = problem.z
        return gross_screen(z, min(51, max(3, z.size // 5)))


class OfflineStart:
    """Stage 2: the offline start (:func:`~robustid.robust.offline.initial_guess`) or, with
    ``init=None``, the thesis' start."""

    def __call__(self, problem: Problem, options: Options, gross: np.ndarray) -> Start:
        st, z = problem.structure, problem.z
        if options.init is None:
            return Start(np.zeros(st.n_theta), THESIS_P0 * np.eye(st.n_theta), options.R,
                         np.zeros(z.size, bool), gross, None)
        # the input's excitation is checked on the whole record by identify (the window's
        # diagnosis, the second value, is not reported)
        guess, _ = _initial_guess(
            problem.input_argument(problem.u), z, st, options.init, window=options.window,
            random_state=options.random_state, instruments=options.instruments,
            Q=options.Q, dt=options.dt, gross=None if options.window else gross,
        )
        screened = np.zeros(z.size, bool)
        screened[: guess.outliers.size] = guess.outliers
        if not guess.screened:  # step responses withdrawn from its flags
            gross = gross.copy()
            gross[: guess.start] = guess.gross_outliers
        n = st.order
        events = tuple(Event("start", UserWarning, message)
                       for message in fallback_warnings(guess.fallbacks))
        return Start(guess.x0[n:], guess.P0[n:, n:],
                     guess.R if options.R is None else options.R, screened, gross, guess,
                     events)


@dataclass(frozen=True)
class PassResult:
    """A recursive pass: its filter after the last sample, its history, its samples
    suspected from the prediction errors, and the prior of the plant states
    (``x_state`` at rest, variance ``scale_y``) that later passes start from."""

    plid: RobustPLID
    history: Any
    suspect: np.ndarray
    x_state: np.ndarray
    scale_y: float

    def state(self, theta: np.ndarray, P_theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The extended state ``[x; θ]`` and its covariance for a pass from ``theta``."""
        return _extended(self.x_state, self.scale_y, theta, P_theta)


def _extended(x_state, scale_y: float, theta, P_theta) -> tuple[np.ndarray, np.ndarray]:
    """``[x; θ]`` and its block-diagonal covariance ``diag(scale_y I, sym(P_theta))``."""
    n = x_state.size
    P = np.zeros((n + theta.size, n + theta.size))
    P[:n, :n] = scale_y * np.eye(n)
    P[n:, n:] = 0.5 * (P_theta + P_theta.T)
    return np.concatenate([x_state, theta]), P


def _run(plid: RobustPLID, z: np.ndarray, u: np.ndarray):
    """``plid.run`` without its :class:`~robustid.online.divergence.DivergenceWarning`:
    the re-initialisations are data, ``plid.divergence_events``, which the result reports
    (:attr:`Identification.divergence_events <robustid.Identification>`)."""
    plid._warns = False
    try:
        return plid.run(z, u)
    finally:
        del plid._warns  # the filter the result hands out warns again


class RobustPass:
    """Stage 3: the robust PLID over the record from the start."""

    def __call__(self, problem: Problem, options: Options, start: Start) -> PassResult:
        st, z = problem.structure, problem.z
        z1 = np.where(start.outliers, np.nan, z)
        finite = np.isfinite(z1)
        first = int(np.flatnonzero(finite)[0]) if finite.any() else 0
        x_state = _rest_state(st, start.theta, problem.held[first],
                              z1[first] if first < z.size else 0.0)
        # the plant states' prior spread: of the sample-to-sample change, or (no two
        # consecutive samples present) of the output itself
        spread = mad_scale(np.diff(z1))
        spread = spread if math.isfinite(spread) else mad_scale(z1, empty=0.0)
        scale_y = spread**2 + start.R
        s1, P1 = _extended(x_state, scale_y, start.theta, start.P_theta)
        robust = problem.plid(
            options, psi=options.psi, R=start.R, Q=start.R if options.Q is None else options.Q,
            x0=s1 if options.x0 is None else options.x0,
            P0=P1 if options.P0 is None else options.P0,
        )
        history = _run(robust, z1, problem.input_argument(problem.held))
        suspect = start.outliers | (finite & _flag(np.where(finite, history.innovation, np.nan)))
        return PassResult(robust, history, suspect, x_state, scale_y)


class ModelScreen:
    """Stage 4: the model-based screen of ``theta`` (public order) from ``prior`` flags."""

    def __call__(self, problem: Problem, theta, prior: np.ndarray, gross) -> np.ndarray:
        return problem.screen(theta, prior, gross) & ~problem.missing


@dataclass(frozen=True)
class Refined:
    """What a refinement returns: ``theta`` (public order) and its covariance, the
    predictor gain ``K`` (None: none), the noise variance ``R``, the final ``outliers``,
    the pass that :attr:`Identification.theta_history <robustid.Identification>` shows
    (``plid``, ``history``), the maximum-likelihood result (``ml``, or None), its
    divergence events by pass, its events, and the free-run fit (%) of ``theta`` on the
    unflagged samples when the refinement computed it (``free_run_fit``; None: not)."""

    theta: np.ndarray
    cov: np.ndarray
    K: np.ndarray | None
    R: float
    outliers: np.ndarray
    plid: RobustPLID
    history: Any
    ml: Any = None
    divergence: Mapping[str, list] = field(default_factory=dict)
    events: tuple[Event, ...] = ()
    free_run_fit: float | None = None


class Refinement(Protocol):
    """Stage 5: the last stage of :func:`run` (``identify(refine=…)``). ``name`` is what
    :attr:`Identification.refine <robustid.Identification>` reports."""

    name: str | None

    def __call__(self, problem: Problem, options: Options, start: Start,
                 robust: PassResult, flags: np.ndarray) -> Refined: ...


class MaximumLikelihood:
    """``refine="ml"``: the Kalman-filter likelihood with the flags missing
    (:func:`~robustid.likelihood.refine`, the noise model by
    :mod:`robustid.identification._stages`), the
    flags re-judged against the refined model and the refinement repeated once."""

    name = "ml"

    def __call__(self, problem, options, start, robust, flags) -> Refined:
        st, screen = problem.structure, ModelScreen()
        noise = (start.R, options.Q) if options.known_noise else None
        alternative = None if start.guess is None else start.guess.theta

        def fit(theta, flagged, form=None):
            return _refine(st, problem.u, problem.held, problem.z, theta, flagged, noise,
                           options.focus, form, alternative=alternative if form is None else None)

        ml, form, events, scores = fit(robust.plid.theta, flags)
        new = screen(problem, ml.params, flags, start.gross)
        if not np.array_equal(new, flags):
            flags = new
            ml, _, events, scores = fit(ml.params, flags, form)
        K = ml.predictor_gain
        return Refined(ml.params, ml.cov_params(mask=False), K, ml.R, flags, robust.plid,
                       robust.history, ml, {"robust": list(robust.plid.divergence_events)},
                       events, scores.get(ml.params.tobytes()))


class LeastSquaresPass:
    """``refine=None``: a least-squares PLID pass (hard rejection beyond
    ``FINAL_REJECTION`` standard deviations) from the robust pass's estimate, the flagged
    samples missing, and the model screen of its estimate."""

    name = None

    def __call__(self, problem, options, start, robust, flags) -> Refined:
        st = problem.structure
        n = st.order
        P_final = CLOSE_P0 * np.eye(st.n_theta) if options.init is None else start.P_theta
        s2, P2 = robust.state(robust.plid.x[n:, 0], P_final)
        final = problem.plid(options, psi=HardRejection(FINAL_REJECTION), R=start.R,
                             Q=start.R if options.Q is None else options.Q, x0=s2, P0=P2)
        history = _run(final, np.where(flags, np.nan, problem.z),
                       problem.input_argument(problem.held))
        flags = ModelScreen()(problem, final.theta, flags, start.gross)
        events = {"robust": list(robust.plid.divergence_events),
                  "final": list(final.divergence_events)}
        return Refined(final.theta, final.theta_cov, None, start.R, flags, final, history,
                       divergence=events)


#: The refinements by their ``refine=`` name.
REFINEMENTS: dict[str | None, Refinement] = {"ml": MaximumLikelihood(), None: LeastSquaresPass()}


@dataclass(frozen=True)
class Outcome:
    """The stages' results: the start, the robust pass, the refinement, and every event."""

    start: Start
    robust: PassResult
    refined: Refined

    @property
    def events(self) -> tuple[Event, ...]:
        return self.start.events + self.refined.events


def refinement(refine) -> Refinement:
    """The :class:`Refinement` that ``refine`` names (or ``refine`` itself)."""
    return REFINEMENTS[refine] if refine in REFINEMENTS else refine


def run(problem: Problem, options: Options) -> Outcome:
    """The five stages on ``problem`` (module docstring).

    Examples
    --------
    >>> from robustid import esr
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 800, epsilon=0.1, magnitude=1000.0, random_state=0)
    >>> out = run(Problem.of(esr.Structure(3), data.u, data.z), Options(random_state=0))
    >>> out.start.method, bool(out.refined.outliers[data.outliers].all())
    ('lts', True)
    """
    gross = GrossScreen()(problem)
    start = OfflineStart()(problem, options, gross)
    robust = RobustPass()(problem, options, start)
    flags = ModelScreen()(problem, robust.plid.theta, robust.suspect, start.gross)
    refined = refinement(options.refine)(problem, options, start, robust, flags)
    return Outcome(start, robust, refined)
