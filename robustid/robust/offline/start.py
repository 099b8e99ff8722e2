r"""The robust initial guess of the robust PLID (:ref:`theory-start`, :ref:`theory-real-plant`, T
4.3, T 139–142).

:func:`initial_guess` fits the ARX model of a plant with ``m`` inputs, input delays
``nk_j`` and optionally an offset ``c`` (:ref:`theory-real-plant`),

.. math::

    y[k+1] = -\sum_i a_i y[k+1-i] + \sum_j \sum_i b_{j,i} \tilde u_j[k+1-i] + c + e[k+1],
    \qquad \tilde u_j[k] = u_j[k - nk_j + 1],

on a first window of the data, judging outliers by what the model predicts, not by the
level of ``y`` (a step response is dynamics, not an outlier):

1. **gross pre-screen** (:func:`~robustid.robust.offline.arx.gross_screen`): only samples absurd
   for the whole record (beyond ``4`` times the larger of the local and the record's
   robust spread) are left out of the fitting rows (:func:`arx_regressors`). Where too
   few usable rows remain it is relaxed (threshold doubled, then off) with a warning;
2. **robust regression** of those rows (LTS by default, :func:`fit_robust`). A method
   that fails falls back along ``lts → mm → huber → least squares`` with a warning, and
   :attr:`InitialGuess.method` says what was used;
3. **2SLS** on the rows the regression kept: the ARX equation error

   .. math:: e[k+1] = v[k+1] + \sum_i a_i v[k+1-i] + \sum_i w_{n-i}[k-i]

   is coloured, so least squares and LTS are biased (on the thesis plant about
   ``10^-0.6`` away from the truth) while two-stage least squares with the lagged
   delayed inputs :math:`\tilde u_j[k] \dots \tilde u_j[k-L+1]` of every input (and the
   constant with an offset) as instruments is consistent in open loop; iterated three
   times on the rows whose 2SLS residual is within ``IV_CUTOFF = 3.5`` robust standard
   deviations (:mod:`.iv`);
4. **model-based cleaner** (:func:`._kernels.sequential_clean`): walk forward, predict
   ``y[k+1]`` from the *cleaned* past, flag it when
   :math:`|y[k+1] - \hat y[k+1]| > 3.5\,σ_e \sqrt{1 + α^T C α}` (``C`` the error
   covariance of earlier replaced values, so the threshold grows like the multi-step
   prediction error inside a run of flags) and replace a flagged value by its
   prediction, so that one outlier spoils one row, not ``n + 1``;
5. **refit and re-clean once**: 2SLS (or the robust regression when ``instruments=0``)
   on the rows of the unflagged samples of the cleaned signal, then the cleaner again.
   Its flags are :attr:`InitialGuess.outliers`;
6. the observable-canonical state after the window from its last ``n`` cleaned samples
   (:meth:`robustid.model.esr.Structure.reconstruct_state`).

Noise levels: ``σ_e`` (:attr:`InitialGuess.residual_scale`) is the robust (MAD) scale of
the cleaner's one-step prediction errors over all accepted samples (not the best half of
the rows). Under the filter's model (measurement noise ``R``, state noise ``Q I``) the
one-step ARX error has variance :math:`R (1 + \lVert a\rVert^2) + n Q`, so ``R`` is chosen
to make that equal to ``σ_e²``: :math:`\hat R = (σ_e^2 - nQ) / (1 + \lVert a\rVert^2)` when
``Q`` is known, :math:`\hat R = σ_e^2 / (1 + \lVert a\rVert^2 + n)` under the default
``Q = R``.
"""

from __future__ import annotations

import warnings

import numpy as np
from statsmodels.tools.sm_exceptions import SingularMatrixWarning

from ..._checks import as_signal, check_nonnegative, check_order
from ...model import esr
from .._scale import GROSS_SIGMAS, MAD_TO_SIGMA
from ._fallbacks import Fallback, fallback_warnings
from ._guess import P0_FLOOR as P0_FLOOR
from ._guess import InitialGuess
from ._results import reweighting_notes
from .arx import (
    ExcitationWarning,
    _rolling_median_mad,
    arx_regressors,
    as_inputs,
    excitation,
    gross_screen,
)
from .iv import IV_CUTOFF as IV_CUTOFF
from .iv import SVD_RCOND as SVD_RCOND
from .iv import instrument_lags as instrument_lags
from .iv import instrument_matrix, iv_fit
from .lts import SubsetError
from .mm import METHODS, fit_robust
from .screen import CLEAN_CUTOFF as CLEAN_CUTOFF
from .screen import _Cleaner, _robust_scale, _scale_floor, model_screen

__all__ = ["Fallback", "InitialGuess", "initial_guess", "minimum_samples", "model_screen"]

#: Thresholds of the gross pre-screen, tried in turn while too few usable rows remain.
GROSS_THRESHOLDS = (GROSS_SIGMAS, 8.0)
#: Order in which the regressions are tried after the requested one fails.
FALLBACKS = ("lts", "mm", "huber")
#: ``confidence`` of the LTS search (:meth:`robustid.robust.offline.LTS.fit`): its elemental
#: starts stop, at most 500, once one of them is free of outliers with this probability.
START_CONFIDENCE = 0.999


def minimum_samples(structure: esr.Structure | int, instruments: int) -> int:
    """Fewest samples :func:`initial_guess` accepts: ``max(n, L) + max(nk) - 1 + 2p + 1``.

    Rows ``k`` need ``y[k-n+1 … k+1]`` and the delayed inputs ``ũ[k-L+1 … k]`` (which
    exist from sample ``max(nk) - 1`` on), and the robust regression more than ``2p``
    rows, ``p = n (1 + m) + m0 + offset`` (``m0``: inputs with ``nk_j = 0``, whose
    regressors are those of ``nk_j = 1``). For one input, delay 1 and no offset:
    ``max(n, L) + 4n + 1``. ``structure``: an int is the order of that structure.

    Examples
    --------
    >>> minimum_samples(3, 12), minimum_samples(esr.Structure(2, 2, delay=3, offset=True), 8)
    (25, 25)
    """
    st = structure if isinstance(structure, esr.Structure) else esr.Structure(structure)
    return max(st.order, int(instruments)) + max(st.lags) + 2 * st.n_theta + 1


def _esr_index(structure: esr.Structure) -> np.ndarray:
    """Index map from ARX order ``[-a1 … -an, b_1 …, …, b_m …, (b0_j …), (c)]`` to ESR order."""
    n, m = structure.order, structure.dim_u
    rev = np.arange(n)[::-1]
    idx = [rev + j * n for j in range(1 + m)]
    idx.append(np.arange(n * (1 + m), structure.n_theta))  # b0 (and c): in place
    return np.concatenate(idx)


def _reason(err: Exception) -> str:
    """Why a regression method failed, in :attr:`Fallback.reason`'s words."""
    if isinstance(err, SubsetError):
        return "found no nonsingular subset"
    msg = str(err).split("\n")[0]
    return f"failed: {msg[:80]}"


def _leading_directions(phi: np.ndarray, rank: int) -> np.ndarray:
    """``(p, rank)`` map ``B`` onto the ``rank`` leading right singular directions of the
    unit-scaled columns of ``phi``: ``phi @ B`` is well conditioned, and a fit ``β`` of it
    is the truncated-SVD (minimum-norm) fit ``θ = B β`` of ``phi``."""
    scale = np.max(np.abs(phi), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    vt = np.linalg.svd(phi / scale, full_matrices=False)[2]
    return vt[:rank].T / scale[:, None]


def _regression(target, phi, method, random_state, fit_options, thin: int = 0):
    """The robust regression with fallbacks: ``(params, cov, inliers, result, used,
    fallbacks)``.

    ``method`` first, then the others of :data:`FALLBACKS`, then least squares (minimum
    norm, for a singular design); ``fallbacks`` holds a ``"regression"``
    :class:`Fallback` per failure, ``by`` the method ``used``. With ``thin`` directions
    unidentified (a thin input, :func:`~robustid.robust.offline.arx.unidentified_count`) the
    regression is made on the leading directions of the rows (:func:`_leading_directions`):
    the noise makes the rows nonsingular, but the elemental fits of LTS along the
    unidentified directions are arbitrary (coefficients of 10⁷ were seen); ``result`` is
    then that of the reduced regression.
    """
    if thin:
        basis = _leading_directions(phi, phi.shape[1] - thin)
        params, cov, keep, result, used, why = _regression(
            target, phi @ basis, method, random_state, fit_options
        )
        return basis @ params, basis @ cov @ basis.T, keep, result, used, why
    failed: list[tuple[str, str]] = []  # (method, reason)

    def fallbacks(used: str) -> list[Fallback]:
        return [Fallback("regression", m, used, reason) for m, reason in failed]

    for m in (method, *(f for f in FALLBACKS if f != method)):
        try:
            # the quiet form of the LTS / LMS fits: collinear rows kept (a staircase
            # input) are the 2SLS step's concern, so their reweighting notes are dropped
            with np.errstate(all="ignore"), warnings.catch_warnings(), reweighting_notes():
                warnings.simplefilter("ignore", SingularMatrixWarning)  # statsmodels' RLM
                opts = fit_options if m == method else {}
                if m == "lts":
                    opts = {"confidence": START_CONFIDENCE, **opts}
                res = fit_robust(target, phi, m, random_state=random_state, **opts)
        except (ValueError, np.linalg.LinAlgError) as err:
            failed.append((m, _reason(err)))
            continue
        cov = res.cov_params()
        if np.all(np.isfinite(res.params)) and np.all(np.isfinite(cov)):
            return res.params, cov, ~res.outliers, res, m, fallbacks(m)
        failed.append((m, "gave a non-finite fit"))
    params, *_ = np.linalg.lstsq(phi, target, rcond=None)
    resid = target - phi @ params
    dof = max(target.size - phi.shape[1], 1)
    cov = float(resid @ resid) / dof * np.linalg.pinv(phi.T @ phi)
    return params, cov, np.ones(target.size, dtype=bool), None, "ls", fallbacks("ls")


def _usable(phi: np.ndarray, p: int) -> bool:
    """More than ``2p`` rows of full column rank (columns scaled to a unit maximum)."""
    if phi.shape[0] <= 2 * p:
        return False
    scale = np.max(np.abs(phi), axis=0)
    return int(np.linalg.matrix_rank(phi / np.where(scale > 0, scale, 1.0))) == p


def _step_responses(flags: np.ndarray, u: np.ndarray, y: np.ndarray,
                    structure: esr.Structure) -> np.ndarray:
    """The samples of ``flags`` that answer an input step, not outliers.

    The runs of flags (gaps of at most ``n`` samples merged) that meet
    ``[c, c + nk_j + n]`` for a change ``c`` of an input ``j`` (``|Δu_j| > 5 × 1.4826
    median |Δu_j|``: every change of a clean step or staircase input, the steps of a noisy
    one; never a white input's) are candidates; of these, the samples within the range of
    the record's levels widened by its width on either side (an overshoot as large as the
    step) are responses. The levels are the centred rolling median (51 samples) of the
    record without the other flags, so that neither a burst nor a local majority of
    outliers moves them. A burst away from the input's steps, or a value beyond that
    range, is not a response.
    """
    n, nk = structure.order, structure.delay
    N = flags.size
    near = np.zeros(N, dtype=bool)
    for j in range(u.shape[1]):
        du = np.abs(np.diff(u[:, j]))
        du = np.where(np.isfinite(du), du, 0.0)
        tol = 5.0 * MAD_TO_SIGMA * float(np.median(du)) if du.size else 0.0
        for c in np.flatnonzero(du > tol) + 1:
            near[c : c + int(nk[j]) + n + 1] = True
    candidates = np.zeros(N, dtype=bool)
    idx = np.flatnonzero(flags)
    if idx.size == 0 or not near.any():
        return candidates
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > n + 1) + 1):
        span = slice(run[0], run[-1] + 1)
        if near[span].any():
            candidates[span] = flags[span]
    others = np.where(flags & ~candidates, np.nan, y)
    levels = _rolling_median_mad(others, min(51, max(3, N // 5)))[0]
    levels = levels[np.isfinite(levels)]
    if levels.size == 0:
        return np.zeros(N, dtype=bool)
    lo, hi = float(levels.min()), float(levels.max())
    with np.errstate(invalid="ignore"):
        return candidates & (y >= 2.0 * lo - hi) & (y <= 2.0 * hi - lo)


def _interpolated(y: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """``y`` with the flagged samples linearly interpolated between unflagged neighbours."""
    good = ~flags & np.isfinite(y)
    out = y.copy()
    if good.sum() >= 2:
        t = np.arange(y.size)
        out[flags] = np.interp(t[flags], t[good], y[good])
    return out


def _screened_rows(u, y, structure: esr.Structure, flags_for):
    """ARX rows without the gross outliers, relaxing the screen while too few remain.

    For each threshold of :data:`GROSS_THRESHOLDS` (``flags_for(threshold)`` gives the
    screen's flags): first the rows that touch no flagged sample; if they are too few
    or rank deficient (heavy contamination of a staircase input, where the rows around
    the few input steps carry all the information), the rows whose *target* is
    unflagged, with the flagged samples interpolated in the regressors; then every row,
    with the flagged samples interpolated (targets too). Then no screen. First of all, at
    the first threshold, the step responses among the flags (:func:`_step_responses`) are
    withdrawn: the pre-screen judges a sample by its neighbours' level, so in a record
    mostly at one level (a step test, whose MAD is the noise's) it flags the transient
    after an input step, the record's only excitation, which interpolation would erase;
    the model judges those samples later. Returns ``phi, target, rows, flags, threshold,
    mode``.
    """
    p = structure.n_theta
    last = "no complete row"
    for threshold in GROSS_THRESHOLDS:
        flags = flags_for(threshold)
        for mode in ("responses", "strict", "regressors", "all"):
            if mode == "responses":  # the first threshold only
                if threshold != GROSS_THRESHOLDS[0]:
                    continue
                responses = _step_responses(flags, u, y, structure)
                if not responses.any():
                    continue
                kept = flags & ~responses
            try:
                if mode == "responses":
                    phi, target, rows = arx_regressors(u, y, structure, mask=kept)
                    if _usable(phi, p):
                        return phi, target, rows, kept, threshold, mode
                    continue
                if mode == "strict":
                    phi, target, rows = arx_regressors(u, y, structure, mask=flags)
                else:
                    phi, target, rows = arx_regressors(u, _interpolated(y, flags), structure)
                    if mode == "regressors":
                        ok = ~flags[rows + 1]
                        phi, target, rows = phi[ok], target[ok], rows[ok]
            except ValueError as err:
                last = str(err)
                continue
            if _usable(phi, p):
                return phi, target, rows, flags, threshold, mode
            last = f"{rows.size} rows of rank {np.linalg.matrix_rank(phi)} for p = {p}"
    flags = np.zeros(y.size, dtype=bool)
    try:
        phi, target, rows = arx_regressors(u, y, structure)
    except ValueError as err:
        raise ValueError(
            f"no usable ARX rows: {err} (the offline start needs runs of n + 1 present "
            "samples; identify(..., init=None, R=...) runs the online filter without it)"
        ) from None
    if rows.size <= p:
        raise ValueError(f"no usable ARX rows: {last}")
    return phi, target, rows, flags, None, "strict"


def initial_guess(
    u,
    y,
    order: int | esr.Structure,
    method: str = "lts",
    *,
    delay=1,
    offset: bool = False,
    window: int | None = None,
    random_state=None,
    instruments: int | None = None,
    Q: float | None = None,
    screen_window: int = 51,
    dt: float = 1.0,
    gross=None,
    **fit_options,
) -> InitialGuess:
    r"""Robust start ``(x0, P0, R)`` of the robust PLID from a first window (:ref:`theory-start`,
    :ref:`theory-real-plant`).

    Gross pre-screen, robust ARX regression (``method``, with fallbacks), 2SLS,
    model-based cleaning, refit and re-clean, state reconstruction: see the module
    docstring for the steps and equations.

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
        Inputs (``m`` inferred from the shape); NaN marks a missing sample.
    y : array_like, shape (N,)
        Measured output; NaN marks a missing sample.
    order : int or robustid.model.esr.Structure
        Model order ``n >= 1``, or the whole structure (``initial_guess(u, y,
        Structure(3, delay=2, offset=True))``); ``delay`` and ``offset`` left at their
        defaults are then the structure's, given as well they must agree with it, and its
        ``dim_u`` with the columns of ``u``.
    method : {"lts", "lms", "mm", "huber"}
        Robust regression of the first fit (:func:`fit_robust`).
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0`` (samples before input ``j`` acts; 0: direct
        feedthrough, the column ``u_j[k+1]`` in the ARX row).
    offset : bool
        Estimate the constant ``c`` (an intercept column): use it for raw records with an
        operating point; the fit of ``(u + u0, y + y0)`` then equals that of ``(u, y)``
        in ``a`` and ``b``.
    window : int, optional
        Use the first ``window`` samples (default: all).
    random_state : None, int, SeedSequence or numpy.random.Generator
        Seed of the randomised LTS / LMS search.
    instruments : int, optional
        Number ``L >= 2n`` of lagged inputs per input for the 2SLS steps; default
        ``4n``; 0 skips them (the robust regression is refitted instead).
    Q : float, optional
        Known state-noise variance (per state) for the estimate of ``R``; default
        ``Q = R``.
    screen_window : int
        Local window of the gross pre-screen.
    dt : float
        Sample time of :attr:`InitialGuess.tf`.
    gross : array_like of bool, shape (window,), optional
        The gross pre-screen at its first threshold, ``gross_screen(y[:window],
        min(screen_window, max(3, window // 5)))``, when already computed
        (:func:`~robustid.identify` shares it with its model screens).
    **fit_options
        Passed to :func:`fit_robust` for ``method`` (e.g. ``n_starts``).

    Returns
    -------
    InitialGuess

    Raises
    ------
    ValueError
        Only for data that cannot identify the model: mismatched lengths, fewer than
        :func:`minimum_samples` samples (``"order n needs at least … samples"``), all-NaN
        data, an input without a finite sample or a constant one; and for bad arguments
        (``method``, ``instruments``, ``delay``).

    Warns
    -----
    ExcitationWarning
        The input is not persistently exciting of order ``2n``
        (:func:`~robustid.robust.offline.arx.check_excitation`): the fit is made (the 2SLS step
        minimum-norm), some directions of ``θ`` are not identified.
    UserWarning
        When a fallback was taken: the pre-screen relaxed, a regression method replaced
        by the next one, or the 2SLS step skipped.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 1000, epsilon=0.15, random_state=0)
    >>> guess = initial_guess(data.u, data.z, 3, random_state=0)
    >>> bool(np.allclose(guess.a, [-1.8, 1.3, -0.4], atol=0.15))
    True

    An operating point and a delay (:ref:`theory-real-plant`):

    >>> g = initial_guess(data.u + 5.0, data.z + 10.0, 3, offset=True, random_state=0)
    >>> bool(np.allclose(g.a, guess.a, atol=0.02)), g.structure
    (True, Structure(order=3, dim_u=1, delay=[1], offset=True))

    The structure whole, in place of the order:

    >>> whole = initial_guess(data.u + 5.0, data.z + 10.0, g.structure, random_state=0)
    >>> bool(np.array_equal(whole.a, g.a))
    True
    """
    guess, thin = _initial_guess(
        u, y, order, method, delay=delay, offset=offset, window=window,
        random_state=random_state, instruments=instruments, Q=Q,
        screen_window=screen_window, dt=dt, gross=gross, **fit_options,
    )
    if thin is not None:
        warnings.warn(thin, ExcitationWarning, stacklevel=2)
    for message in fallback_warnings(guess.fallbacks):
        warnings.warn(message, UserWarning, stacklevel=2)
    return guess


def _initial_guess(u, y, order, method="lts", *, delay=1, offset=False, window=None,
                   random_state=None, instruments=None, Q=None, screen_window=51, dt=1.0,
                   gross=None, **fit_options) -> tuple[InitialGuess, str | None]:
    """:func:`initial_guess` without warnings: the guess, its fallbacks in
    :attr:`InitialGuess.fallbacks` (:func:`fallback_warnings` words them), and the
    window's excitation, the :class:`ExcitationWarning`'s message (None: persistently
    exciting; :func:`~robustid.robust.offline.arx.excitation`)."""
    n = check_order(order.order if isinstance(order, esr.Structure) else order)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    lags = instrument_lags(instruments, n)
    u = as_inputs(u)
    y = as_signal(y, "y")
    if u.shape[0] != y.size:
        raise ValueError(f"u and y must have the same length, got {u.shape[0]} and {y.size}")
    structure = esr.as_structure(order, u.shape[1], delay, offset,
                                 defaults={"delay": 1, "offset": False})
    size = y.size if window is None else check_order(window, "window")
    if size > y.size:
        raise ValueError(f"window must be <= the {y.size} samples, got {size}")
    need = minimum_samples(structure, lags)
    if size < need:
        raise ValueError(
            f"order {n} needs at least {need} samples ({structure.n_theta} parameters"
            + (f", {lags} instruments" if lags else "")
            + (f"), got {size}" if window is None else f"), got window={size}")
        )
    u, y = u[:size], y[:size]
    if np.all(np.isnan(u)):
        raise ValueError("u is all NaN")
    if np.all(np.isnan(y)):
        raise ValueError("y is all NaN")
    thin, thin_message = excitation(u, structure)
    screen_window = min(screen_window, max(3, size // 5))
    shared = None if gross is None else np.asarray(gross)
    if shared is not None and (shared.shape != (size,) or shared.dtype != bool):
        raise ValueError(
            f"gross must be a boolean mask of shape ({size},), got {shared.dtype} {shared.shape}"
        )

    def gross_flags(threshold: float) -> np.ndarray:
        if shared is not None and threshold == GROSS_THRESHOLDS[0]:
            return shared.copy()
        return gross_screen(y, screen_window, threshold)

    # 1. gross pre-screen, relaxed while too few usable rows remain
    why: list[Fallback] = []
    phi, target, rows, gross, threshold, mode = _screened_rows(u, y, structure, gross_flags)
    if threshold != GROSS_THRESHOLDS[0] or mode not in ("strict", "responses"):
        what = "fitting all rows" if threshold is None else f"screen at {threshold} sd"
        if mode == "regressors":
            what += ", flagged samples interpolated in the regressors"
        elif mode == "all":
            what += ", flagged samples interpolated"
        why.append(Fallback("screen", f"screen at {GROSS_THRESHOLDS[0]} sd", what,
                            "too few clean rows"))
    # 2. robust regression with fallbacks
    params, cov, keep, result, used, failed = _regression(
        target, phi, method, random_state, fit_options, thin
    )
    why += failed
    # 3. candidates: the robust fit refined by 2SLS on the rows it kept, and 2SLS (least
    # squares without instruments) on all screened rows, trimmed iteratively
    ut = structure.regressors(u)
    first_input = max(structure.lags)
    first = n - 1 + first_input
    feed = structure.feedthrough
    floor = _scale_floor(y)
    Z = instrument_matrix(ut, rows, lags, first_input, structure.offset, feed) if lags else None
    cand1, iv = (params, cov), False
    steps = {}  # the 2SLS of each row selection, shared by the two fits with instruments Z
    if Z is not None:
        fitted = iv_fit(Z, phi, target, keep, thin, steps)
        if fitted is not None:
            cand1, iv = fitted[:2], True
    name = used

    def cleaner(params, others=()) -> _Cleaner:
        """The cleaner of ``params``: one of ``others`` if it has the same."""
        for other in others:
            if np.array_equal(other.params, params):
                return other
        return _Cleaner(structure, params, y, ut, gross, first)

    def scale(params) -> float:
        return _robust_scale(target - phi @ params)

    clean, sigma = cleaner(cand1[0]), None
    fitted = iv_fit(phi if Z is None else Z, phi, target, np.ones(rows.size, dtype=bool),
                     thin, None if Z is None else steps)
    if fitted is not None:
        # keep the one whose cleaner accepts clearly more samples at a common threshold
        # (a consensus criterion): on a staircase input the robust fit can take the few
        # rows after the input steps, which carry the dynamics, for outliers
        cleaners = [clean, cleaner(fitted[0], [clean])]
        scales = [scale(cand1[0])]
        scales.append(scales[0] if cleaners[1] is clean else scale(fitted[0]))
        ref = max(min(scales), floor)
        counts = [int(c(ref)[0].sum()) for c in cleaners]
        choice = 0
        if counts[0] - counts[1] > max(3, 0.01 * size):
            other = f"{'2SLS' if Z is not None else 'least squares'} on the screened rows"
            why.append(Fallback("candidates", used + "+iv" if iv else used, other,
                                f"flagged {counts[0]} samples, {other} {counts[1]}"))
            cand1, iv, name = fitted[:2], Z is not None, "ls"
            result = None
            choice = 1
        clean, sigma = cleaners[choice], max(scales[choice], floor)
    params, cov = cand1
    if sigma is None:
        sigma = max(scale(params), floor)
    # 4.-5. model-based cleaning, refit on the cleaned rows, clean again
    flags, y_clean, err = clean(sigma)
    sigma = max(_robust_scale(err[~flags]), floor)
    phi2, target2, rows2 = arx_regressors(u, y_clean, structure)
    keep2 = ~flags[rows2 + 1] & np.isfinite(y[rows2 + 1])
    refit = None
    if lags:
        Z2 = instrument_matrix(ut, rows2, lags, first_input, structure.offset, feed)
        refit = iv_fit(Z2, phi2, target2, keep2, thin)
        if refit is None:  # rank deficient without the flagged targets: the cleaned signal
            keep2 = np.ones(rows2.size, dtype=bool)
            refit = iv_fit(Z2, phi2, target2, keep2, thin)
            if refit is not None:
                why.append(Fallback("refit", "2SLS on the unflagged rows",
                                    "2SLS on the cleaned signal",
                                    "rank deficient without the flagged targets"))
        iv = refit is not None
        if not iv:
            why.append(Fallback("2sls", "2SLS", name, "instruments unusable"))
    elif name != "ls" and keep2.sum() > 2 * structure.n_theta:
        p2, c2, k2, res2, _, why2 = _regression(
            target2[keep2], phi2[keep2], used, random_state,
            fit_options if used == method else {}, thin,
        )
        if not why2:
            refit = p2, c2, None
            keep2[keep2] = k2
            result = res2 if res2 is not None else result
    elif name == "ls":
        refit = iv_fit(phi2, phi2, target2, keep2, thin)
    if refit is not None:
        params, cov = refit[0], refit[1]
        flags, y_clean, err = _Cleaner(structure, params, y, ut, gross, first)(sigma)
        rows_used = rows2[keep2]
    else:
        rows_used = rows[keep]
    sigma_e = max(_robust_scale(err[~flags]), floor)
    idx = _esr_index(structure)
    theta_esr = params[idx]
    a = -params[:n]
    denom = 1.0 + float(a @ a)
    if Q is None:
        R = sigma_e**2 / (denom + n)
        Q = R
    else:
        Q = check_nonnegative(Q, "Q")
        R = (sigma_e**2 - n * Q) / denom
    R = max(R, 1e-6 * sigma_e**2, np.finfo(float).tiny)
    u_past = np.column_stack([_last_filled(ut[:, j], n) for j in range(structure.dim_u)])
    y_past = _last_filled(np.where(np.isfinite(y_clean), y_clean, np.where(flags, np.nan, y)), n)
    state = structure.reconstruct_state(theta_esr, u_past, y_past)
    cov = 0.5 * (cov + cov.T)
    return InitialGuess(
        structure=structure,
        theta_esr=theta_esr,
        P_theta=cov[np.ix_(idx, idx)],
        state=state,
        sigma_e=sigma_e,
        R=R,
        Q=Q,
        outliers=flags,
        gross=gross,
        result=result,
        rows=rows_used,
        regression=name,
        iv=iv,
        fallbacks=why,
        dt=dt,
        screen=screen_window,
        screened=mode != "responses",
    ), thin_message


def _last_filled(v: np.ndarray, n: int) -> np.ndarray:
    """The last ``n`` samples with missing ones filled by the previous finite value."""
    finite = np.flatnonzero(np.isfinite(v))
    if finite.size == 0:
        return np.zeros(n)
    pos = np.searchsorted(finite, np.arange(v.size - n, v.size), side="right") - 1
    return v[finite[np.maximum(pos, 0)]]

