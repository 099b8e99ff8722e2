"""The public entry point of the state-space family: :func:`identify_ss`."""

from __future__ import annotations

import math

import numpy as np

from .._blas import one_blas_thread
from .._checks import check_order
from ..likelihood import FOCUS_RATIO
from ._fit import refinement, subspace_start, warn_unconverged
from ._model import StateSpaceModel, as_io
from ._n4sid import block_rows
from ._structure import SSStructure

__all__ = ["FOCUS", "fit_ss", "focus_margin", "identify_ss", "sample_time", "simulation_error",
           "warn_ss"]

#: The ``focus`` values of :func:`identify_ss` (those of :func:`robustid.identify`).
FOCUS = ("auto", "prediction", "simulation")


@one_blas_thread
def identify_ss(
    u,
    y,
    order: int,
    *,
    delay=0,
    offset: bool = True,
    robust: bool = True,
    refine: str | None = "ml",
    huber: float | None = 3.0,
    dt: float | None = None,
    maxiter: int = 50,
    focus: str = "auto",
) -> StateSpaceModel:
    r"""Identify a state-space model with several inputs and outputs, robustly.

    The innovations form ``x[k+1] = A x + B (u − u0) + K e``, ``y = C x + D (u − u0) + y0 + e``
    (:class:`~robustid.subspace.StateSpaceModel`): a robust N4SID start (gross flags per
    output, flagged entries replaced by their one-step prediction, model-based flags at
    3.5 robust standard deviations of each output's innovations), then the
    maximum-likelihood (prediction-error) refinement with the flagged entries missing and a
    Huber bound on the whitened innovations (:mod:`robustid.subspace`), with the
    output-error check of ``focus``.

    Parameters
    ----------
    u : array_like or pandas object, shape (N,) or (N, m)
        Inputs (finite).
    y : array_like or pandas object, shape (N,) or (N, p)
        Outputs (NaN: missing entry).
    order : int
        State dimension ``n >= 1``.
    delay : int or sequence of int (m,)
        MATLAB's ``nk`` per input: 0 (default) estimates the direct feedthrough ``D``
        (the input may act within the sample); 1: ``D = 0``; ``nk >= 2`` also delays the
        input by ``nk − 1`` samples (:attr:`StateSpaceModel.input_delay`).
    offset : bool
        Estimate the operating point ``(u0, y0)`` (means; ``y0`` refined); False: zero.
    robust : bool
        Flag and replace outliers (default); False: plain N4SID and Gaussian likelihood on
        every sample.
    refine : {"ml", None}
        Maximum-likelihood refinement (default) or the subspace start alone.
    huber : float or None
        Huber bound on the whitened innovations in the refinement (``robust`` only).
    dt : float, optional
        Sample time (default: 1, or the step of a pandas time index).
    maxiter : int
        Function evaluations per round of the refinement.
    focus : {"auto", "prediction", "simulation"}
        What the refinement is for, as in :func:`robustid.identify`: ``"prediction"``
        refines the innovations form (free ``K``: the efficient estimate when the
        structure is right); ``"simulation"`` the output-error model (``K = 0``: the best
        free run), refined from the innovations form's estimate or the subspace start,
        whichever simulates the record better; ``"auto"`` (default)
        refines both and keeps the output-error model when its free-run simulation error
        on the estimation data (:func:`simulation_error`, each model's flagged entries
        left out) is :func:`focus_margin` times smaller than the innovations form's (the
        noise model absorbs misfit: the sign of a structure too simple for the plant), as
        :func:`robustid.identify`'s transfer-function route (``FOCUS_RATIO``, 1.25, on a
        record without flags; less where flagged entries make the prediction-error
        criterion partly multi-step).

    Returns
    -------
    StateSpaceModel

    Warns
    -----
    robustid.ConvergenceWarning
        The refinement kept stopped at ``maxiter`` evaluations (:func:`refine_ss`).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import identify_ss
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=(600, 2))
    >>> y = np.zeros((600, 2))
    >>> for k in range(1, 600):
    ...     y[k] = [0.8 * y[k - 1, 0] + u[k - 1, 0], 0.5 * y[k - 1, 1] + u[k - 1, 1]]
    >>> y += 0.05 * rng.normal(size=y.shape)
    >>> spiked = y.copy()
    >>> spiked[::25] += 50.0                              # 4 % gross outliers
    >>> model = identify_ss(u, spiked, 2)
    >>> np.round(np.sort(np.linalg.eigvals(model.A).real), 2)
    array([0.5, 0.8])
    >>> model.compare(u, y).fit.round(0)                  # per output, on the clean record
    array([97., 96.])
    """
    u_arr, y_arr = as_io(u, y)
    structure = SSStructure.of(u_arr, y_arr, check_order(order), delay, offset)
    model = fit_ss(structure, u_arr, y_arr, robust=robust, refine=refine, huber=huber,
                   dt=sample_time(y, dt), maxiter=maxiter, focus=focus)
    warn_ss(model, u_arr, y_arr, stacklevel=3)  # identify_ss, its wrapper: the caller
    return model


def fit_ss(structure: SSStructure, u_arr: np.ndarray, y_arr: np.ndarray, *,
           robust: bool = True, refine: str | None = "ml", huber: float | None = 3.0,
           dt: float = 1.0, maxiter: int = 50, focus: str = "auto") -> StateSpaceModel:
    """:func:`identify_ss` of ``structure`` on the arrays ``u_arr`` (N, m) and ``y_arr``
    (N, p), without its warnings: the kept refinement's ``converged`` and ``message`` say
    whether it converged, and :func:`warn_ss` issues them at the caller's surface.

    Returns
    -------
    StateSpaceModel
    """
    n, (N, m), p = structure.order, u_arr.shape, y_arr.shape[1]
    i = block_rows(n)
    need = 2 * i + 2 * (m + p) * i
    if N < need:
        raise ValueError(
            f"y {y_arr.shape} and u {u_arr.shape}: order {n} needs at least {need} samples "
            f"(block Hankel matrices of {i} block rows)"
        )
    if refine not in ("ml", None):
        raise ValueError(f"refine must be 'ml' or None, got {refine!r}")
    if focus not in FOCUS:
        raise ValueError(f"focus must be one of {FOCUS}, got {focus!r}")
    model = subspace_start(structure, u_arr, y_arr, robust=robust, dt=dt)
    if refine is not None:
        options = dict(huber=huber if robust else None, maxiter=maxiter)
        start, model = model, refinement(structure, model, u_arr, y_arr, **options)
        if focus != "prediction":
            model = _either_focus(structure, model, start, u_arr, y_arr, focus, options)
    return model


def warn_ss(model: StateSpaceModel, u_arr: np.ndarray, y_arr: np.ndarray,
            stacklevel: int) -> None:
    """The warnings of :func:`identify_ss` for its ``model`` (:func:`fit_ss`'s): the
    :class:`~robustid.ConvergenceWarning` of a kept refinement that did not converge and
    the :class:`~robustid.NoFitWarning` of outputs it does not fit; ``stacklevel`` as for
    :func:`warnings.warn` called where :func:`warn_ss` is."""
    warn_unconverged(model, stacklevel=stacklevel + 2)  # warn_unconverged, warn_ss
    _warn_no_fit(model, u_arr, y_arr, stacklevel=stacklevel + 1)


def sample_time(y, dt: float | None) -> float:
    """``dt``, or when None the step of ``y``'s regular pandas time index (seconds), else 1."""
    return _index_step(getattr(y, "index", None)) if dt is None else dt


def _either_focus(structure: SSStructure, ml, start, u_arr, y_arr, focus, options):
    """The output-error refinement from whichever of the prediction-error estimate ``ml``
    and the subspace ``start`` simulates the record better (either ``A`` may be unstable,
    the innovations form's too, and a free run from it diverge: on the clean CD-player arm
    the start's at order 5, a pole at 1.013, the innovations form's at order 8, 1.18),
    returned for ``focus="simulation"``; for ``"auto"`` only where it simulates the record
    better by :func:`focus_margin` (the kept model carries its own ``converged`` and
    ``message``)."""
    first = min((ml, start), key=lambda m: simulation_error(m, u_arr, y_arr))
    oe = refinement(structure, first, u_arr, y_arr, output_error=True, **options)
    if focus == "simulation":
        return oe
    margin = focus_margin(ml.flags)
    if margin * simulation_error(oe, u_arr, y_arr) < simulation_error(ml, u_arr, y_arr):
        return oe
    return ml


def focus_margin(flags: np.ndarray) -> float:
    r"""The ratio of free-run simulation errors (innovations form over output-error model)
    above which ``focus="auto"`` keeps the output-error model: ``1 + (FOCUS_RATIO − 1) s``.

    ``s`` is the share of the prediction-error criterion's terms (the unflagged entries
    ``(k, j)``) that are one-step predictions, those after a row ``k − 1`` with no flagged
    entry. After a flagged entry the predictor runs partly open loop: its errors are
    multi-step, like the output-error model's, so the prediction-error estimate moves
    toward the output-error one and the simulation error a noise model gains by
    absorbing misfit shrinks in proportion (on the CD-player arm with 30 % spikes per
    output, ``s ≈ 0.45``: the ratio fell from 1.46 clean to 1.17–1.19 while the
    output-error model still validated 3.4–3.8 points better on the first output). Without
    flags ``s = 1``: the margin of :func:`robustid.identify`'s transfer-function route.

    Parameters
    ----------
    flags : ndarray of bool, shape (N, p)

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> flags = np.zeros((4, 1), dtype=bool)
    >>> focus_margin(flags), focus_margin(np.array([[False], [True], [False], [False]]))
    (1.25, 1.125)
    """
    measured = ~flags[1:]
    complete = ~np.any(flags[:-1], axis=1)
    share = np.sum(measured & complete[:, None]) / max(int(measured.sum()), 1)
    return 1.0 + (FOCUS_RATIO - 1.0) * float(share)


def _warn_no_fit(model: StateSpaceModel, u: np.ndarray, y: np.ndarray,
                 stacklevel: int) -> None:
    """A :class:`~robustid.NoFitWarning` naming the outputs whose free-run fit on the
    estimation record (flagged entries left out) is not above the chance bound of
    :func:`~robustid.identification._fitcheck.chance_fit` for ``k = n(m + p) + pm + p + n``
    (the input-output map's parameters, the offsets and the initial state);
    ``stacklevel`` as for :func:`warnings.warn` called where this is."""
    from ..identification._fitcheck import chance_fit, warn_no_fit

    n, m, p = model.A.shape[0], u.shape[1], y.shape[1]
    y_used = y if model.flags is None else np.where(model.flags, np.nan, y)
    with np.errstate(all="ignore"):
        fits = np.asarray(model.compare(u, y_used).fit, float).reshape(-1)
    scored = np.sum(np.isfinite(y_used), axis=0)
    chances = np.array([chance_fit(n * (m + p) + p * m + p + n, int(s)) for s in scored])
    bad = np.flatnonzero(~(fits > chances) & np.isfinite(fits) & np.isfinite(chances))
    if bad.size:
        j = bad[np.argmax(fits[bad] - chances[bad])]
        which = "" if p == 1 else f", output{'s' if bad.size > 1 else ''} " + ", ".join(
            f"y{i + 1}" for i in bad) + f" (the best of them, y{j + 1})"
        warn_no_fit(fits[j], chances[j], f"the state-space model (order {n}{which})",
                    stacklevel=stacklevel + 1)


def simulation_error(model: StateSpaceModel, u: np.ndarray, y: np.ndarray) -> float:
    """Free-run simulation error on the estimation record: the mean over the outputs of
    ``100 − fit`` (:meth:`StateSpaceModel.compare`, the model's flagged entries left out);
    ``inf`` where it cannot be scored.

    Returns
    -------
    float
    """
    y_used = np.where(model.flags, np.nan, y)
    with np.errstate(all="ignore"):
        error = float(np.mean(100.0 - model.compare(u, y_used).fit))
    return error if math.isfinite(error) else math.inf


def _index_step(index) -> float:
    """The step of a regular pandas time index (seconds), else 1."""
    if index is None or len(index) < 2:
        return 1.0
    from ..data._record import regular_grid

    step, _ = regular_grid(index)
    return 1.0 if step is None else float(step)
