r"""Robust choice of the model order and the input delays (MATLAB's ``selstruc``).

:func:`select_structure` ranks every candidate structure ``(n, nk)`` by an information
criterion of its maximum-likelihood fit (:ref:`theory-ml`),

.. math::

    \mathrm{AIC} = -2\ell + 2p, \qquad \mathrm{BIC} = -2\ell + p \log N_C,

or by the fit on a held-out part of the record; near-ties (ΔIC < 2) of the best order
go to the longest delay (a shorter delay with a free leading coefficient mimics it).
The criterion is made robust by computing it for every candidate on one common set ``C``
of samples: those not flagged as outliers by one robust identification of a moderate
model, and past the longest initial transient of all candidates. Outliers therefore
never enter the likelihood of any candidate, and cannot push the order up.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import warnings

import numpy as np

from .._blas import one_blas_thread
from .._checks import as_real_array, check_positive
from ..data._record import hold_inputs
from ..model import esr

__all__ = ["StructureSelection", "select_structure"]

CRITERIA = ("bic", "aic", "validation")
#: Information-criterion differences below this count as ties (Kass & Raftery: "not worth
#: more than a bare mention"); among the best order's ties the longest delay is chosen.
IC_TIE = 2.0
#: Order of the robust identification that flags the outliers shared by all candidates.
FLAG_ORDER = 4
#: Innovations smaller than this share of the output's spread are rounding error, not
#: information: the criterion floors the innovation variance at ``(RESOLUTION sd(y))²``,
#: so that on noise-free data every order that fits exactly ties and the smallest wins.
RESOLUTION = 1e-8


class StructureSelection:
    """Result of :func:`select_structure`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per candidate: ``order``, ``delay``, ``n_params`` (of ``a``, ``b``, ``c``
        and the noise model) and ``loglike``, ``aic``, ``bic``, or with criterion
        ``"validation"`` ``order``, ``delay``, ``n_params`` (of ``a``, ``b``, ``c``) and
        ``fit`` (%); sorted by the criterion.
    order : int
        The chosen order.
    delay : int or tuple of int
        The chosen delay (one per input for several inputs).
    criterion : str
    outliers : ndarray of bool (N,)
        The common flags (samples left out of every candidate's criterion).
    nobs : int
        Size of the common sample set.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(2)
    >>> u = rng.normal(size=400)
    >>> y = np.zeros(400)
    >>> for k in range(1, 400):
    ...     y[k] = 0.5 * y[k - 1] + u[k - 1] + 0.05 * rng.normal()
    >>> sel = select_structure(u, y, orders=[1, 2], delays=[1, 2], random_state=0)
    >>> list(sel.table.columns[:3]), (sel.order, sel.delay)
    (['order', 'delay', 'n_params'], (1, 1))
    """

    def __init__(self, table, order, delay, criterion, outliers, nobs):
        self.table = table
        self.order = order
        self.delay = delay
        self.criterion = criterion
        self.outliers = outliers
        self.nobs = nobs

    def __repr__(self) -> str:
        return (
            f"StructureSelection(order={self.order}, delay={self.delay}, "
            f"criterion={self.criterion!r}, candidates={len(self.table)})"
        )


def _candidates(values, name: str, minimum: int = 1) -> list[int]:
    try:
        out = sorted({int(v) for v in values})
    except TypeError:
        out = [int(values)]
    if not out or out[0] < minimum:
        raise ValueError(f"{name} must hold integers >= {minimum}, got {values!r}")
    for v in values if np.iterable(values) else [values]:
        if isinstance(v, bool) or int(v) != v:
            raise ValueError(f"{name} must hold integers >= {minimum}, got {values!r}")
    return out


#: Instrumental-variable iterations of a candidate's start (:func:`_start`).
IV_STEPS = 2


def _start(structure: esr.Structure, u, y, flags) -> np.ndarray | None:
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

    n = structure.order
    y = np.where(flags, np.nan, y)
    try:
        phi, target, rows = arx_regressors(
            u, y, n, delay=structure.delay, intercept=structure.offset, mask=flags
        )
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

    x_sim = simulation(theta)
    for _ in range(IV_STEPS):
        if x_sim is None:
            break
        Z, _, z_rows = arx_regressors(  # the rows of phi: missing where y is
            u, np.where(np.isnan(y), np.nan, x_sim), n, delay=structure.delay,
            intercept=structure.offset, mask=flags,
        )
        if not np.array_equal(rows, z_rows):
            break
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
    b0[list(structure.feedthrough)] = params[n * (1 + m) : n * (1 + m) + len(structure.feedthrough)]
    c = params[-1] if structure.offset else 0.0
    return structure.public(structure.theta_esr(a, b, c, b0))


@one_blas_thread
def select_structure(
    u,
    y,
    *,
    orders=range(1, 9),
    delays=range(6),
    criterion: str = "bic",
    offset: bool = True,
    holdout: float = 1.0 / 3.0,
    random_state=None,
) -> StructureSelection:
    """Choose ``(order, delay)`` robustly by AIC, BIC or held-out fit.

    Parameters
    ----------
    u : array_like (N,) or (N, m)
        Inputs (NaN: missing).
    y : array_like (N,)
        Output (NaN: missing).
    orders, delays : iterables of int
        Candidate orders ``n >= 1`` and delays ``nk >= 0`` (0: direct feedthrough; with
        several inputs every
        combination of one delay per input is tried; a delay given as a tuple of one
        delay per input is tried as it is).
    criterion : {"bic", "aic", "validation"}
        Information criterion of the maximum-likelihood fit on the common sample set, or
        ``"validation"``: NRMSE fit % of the free-run simulation on the last ``holdout``
        share of the record of a model fitted on the rest.
    offset : bool
        Estimate an operating point in every candidate.
    holdout : float
        Share of the record held out for ``criterion="validation"``.
    random_state : None, int or Generator
        Seed of the robust identification that flags the outliers.

    Returns
    -------
    StructureSelection

    Raises
    ------
    ValueError
        An unknown criterion, bad candidates, a record too short for every candidate, or
        an input without a finite sample or a constant one.

    Warns
    -----
    ExcitationWarning
        The inputs identify none of the candidate orders (a sum of ``s`` sines excites
        the orders ``n <= s``; :func:`~robustid.robust.offline.arx.unidentified_count`): the
        lowest is fitted. Otherwise only the identified orders are tried.

    See Also
    --------
    robustid.identify : Fits the chosen structure (``order="auto"`` calls this function).
    robustid.refine : The maximum-likelihood fit whose AIC/BIC rank the candidates.
    robustid.Model.compare : The validation fit of ``criterion="validation"``.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=600)
    >>> y = np.zeros(600)
    >>> for k in range(3, 600):
    ...     y[k] = 0.7 * y[k - 1] + 1.0 * u[k - 3] + 0.05 * rng.normal()
    >>> sel = select_structure(u, y, orders=[1, 2], delays=[1, 2, 3, 4], random_state=0)
    >>> sel.order, sel.delay
    (1, 3)
    """
    import pandas as pd

    from ..likelihood import refine
    from ..robust.offline.arx import check_excitation, unidentified_count
    from ..robust.offline.screen import model_screen
    from ..robust.offline.start import initial_guess, minimum_samples
    from ..validation._compare import fewest_scored

    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    orders = _candidates(orders, "orders")
    delays = list(delays) if np.iterable(delays) else [delays]
    fixed = [tuple(int(v) for v in d) for d in delays if np.ndim(d) == 1]  # one per input
    delays = (sorted({v for d in fixed for v in d}) if fixed
              else _candidates(delays, "delays", minimum=0))
    y = as_real_array(y, "y").reshape(-1)
    u = as_real_array(u, "u")
    m = 1 if u.ndim == 1 else u.shape[1]
    if u.shape[0] != y.size:
        raise ValueError(f"u and y must have the same length, got {u.shape} and {y.shape}")
    N = y.size
    if criterion == "validation":
        holdout = check_positive(holdout, "holdout")
        if not holdout < 1.0:
            raise ValueError(f"holdout must be a share in (0, 1), got {holdout}")
    fit_size = int(N * (1.0 - holdout)) if criterion == "validation" else N
    feasible = [n for n in orders if minimum_samples(n, 4 * n) + max(delays) <= fit_size]
    if not feasible:
        raise ValueError(
            f"too few samples for order selection: order {orders[0]} needs at least "
            f"{minimum_samples(orders[0], 4 * orders[0]) + max(delays)} samples"
            + (" in the estimation part" if criterion == "validation" else "")
            + f", got {fit_size}"
        )
    if criterion == "validation":
        need = fewest_scored(max(feasible), max(delays))
        measured = int(np.sum(np.isfinite(y[fit_size:])))
        if measured <= need:
            raise ValueError(
                f"the held-out part (the last {N - fit_size} samples) has {measured} measured "
                f"outputs, fewer than the {need + 1} criterion='validation' needs: a larger "
                "holdout, or criterion='bic'"
            )
    # the orders the inputs identify (a sum of s sines excites orders n <= s only; beside
    # a rich input, orders up to 2s); if none, the lowest is fitted with a warning
    # (select_structure, its BLAS wrapper: the caller)
    orders = [n for n in feasible if not unidentified_count(u, n, offset=offset)]
    if not orders:
        check_excitation(u, feasible[0], offset=offset, stacklevel=3)  # or a constant u
        orders = feasible[:1]
    # one robust fit of a moderate model flags the outliers for all candidates
    flags, missing = _common_flags(u, y, min(max(orders), FLAG_ORDER), min(delays), offset,
                                   random_state, refine, initial_guess, model_screen)
    lead = max(orders) + max(delays)
    common = ~(flags | missing)
    common[:lead] = False
    rows = []
    combos = fixed or list(itertools.product(delays, repeat=m))
    for n, nk in itertools.product(orders, combos):
        structure = esr.Structure(n, m, list(nk), offset)
        row = {"order": n, "delay": nk[0] if m == 1 else nk, "n_params": math.nan}
        if criterion == "validation":
            row["n_params"] = structure.n_theta
            row["fit"] = _holdout_fit(structure, u, y, flags, fit_size, refine)
        else:
            start = _start(structure, u, y, flags)
            fit = None if start is None else _criteria(structure, u, y, start, flags, common,
                                                       refine)
            if fit is None:
                continue
            row.update(fit)
        rows.append(row)
    if not rows:
        raise ValueError("no candidate structure could be fitted to these data")
    table = pd.DataFrame(rows)
    key = "fit" if criterion == "validation" else criterion
    table = table.sort_values(key, ascending=criterion != "validation", kind="stable")
    table = table.reset_index(drop=True)
    best = table.iloc[0]
    if criterion != "validation":
        # near-ties (ΔIC < IC_TIE): a shorter delay with a free leading coefficient fits a
        # longer one almost as well, so among the best order's near-ties the longest delay
        tied = table[(table["order"] == best["order"])
                     & (table[criterion] < best[criterion] + IC_TIE)]
        best = tied.iloc[int(np.argmax([np.sum(d) for d in tied["delay"]]))]
    delay = int(best["delay"]) if m == 1 else tuple(int(d) for d in best["delay"])
    return StructureSelection(table, int(best["order"]), delay, criterion, flags,
                              int(common.sum()))


def _criteria(structure, u, y, start, flags, common, refine) -> dict | None:
    """The candidate's ``n_params``, ``loglike``, ``aic`` and ``bic``: of its
    maximum-likelihood fit (innovations form), the likelihood on the common samples only
    (None if no common sample has a finite innovation)."""
    with _quiet():
        ml = refine(u, y, structure, start, outliers=flags)
    nu = np.asarray(ml.innovations)[common]
    nu = nu[np.isfinite(nu)]
    if not nu.size:
        return None
    variance = max(float(np.mean(nu**2)), (RESOLUTION * float(np.std(y[common]))) ** 2)
    loglike = -0.5 * nu.size * (math.log(2.0 * math.pi * variance) + 1.0)
    p = int(ml.n_params)
    return dict(
        n_params=p,
        loglike=loglike,
        aic=-2.0 * loglike + 2.0 * p,
        bic=-2.0 * loglike + p * math.log(nu.size),
    )


@contextlib.contextmanager
def _quiet():
    """Silence robustid's own warnings about a candidate fit (non-convergence, the guard's
    resets, the start's fallbacks) — not numpy's nor the user's."""
    from ..likelihood import ConvergenceWarning
    from ..online.divergence import DivergenceWarning
    from ..robust.offline.arx import ExcitationWarning

    with warnings.catch_warnings():
        for category in (ConvergenceWarning, DivergenceWarning, ExcitationWarning):
            warnings.simplefilter("ignore", category)
        warnings.filterwarnings("ignore", message="initial_guess: ", category=UserWarning)
        with np.errstate(all="ignore"):
            yield


def _common_flags(u, y, order, delay, offset, random_state, refine, initial_guess, screen):
    """Flags of a robust fit of one moderate model: start, refinement, model-based screen."""
    u2 = u if u.ndim == 2 else u[:, None]
    missing = ~(np.isfinite(y) & np.all(np.isfinite(u2), axis=1))
    structure = esr.Structure(order, u2.shape[1], delay, offset)
    with _quiet():  # a mis-structured flagging model may warn
        guess = initial_guess(u, np.where(missing, np.nan, y), order, delay=delay,
                              offset=offset, random_state=random_state)
        flags = guess.outliers & ~missing
        held = hold_inputs(u2)
        ml = refine(u, y, structure, guess.theta, outliers=flags, noise="innovations")
        # a sample that the gross pre-screen and the start's cleaner both call an outlier
        # stays flagged: the moderate model may be mis-structured for the record (its
        # delay is the shortest candidate), and its one-step predictions can then let an
        # absurd value through, which would dominate every candidate's likelihood
        kept = guess.gross_outliers & guess.outliers
        gross = None if guess.screened else guess.gross_outliers
        flags = (screen(structure, ml.params, held, y, prior=flags, gross=gross) | kept) & ~missing
    return flags, missing


def _holdout_fit(structure, u, y, flags, fit_size, refine) -> float:
    """Fit % on the held-out tail of a model refined on the head (flagged samples out)."""
    from .. import validation

    y_est = np.where(flags, np.nan, y)
    start = _start(structure, u[:fit_size], y[:fit_size], flags[:fit_size])
    if start is None:
        return -math.inf
    with _quiet():
        ml = refine(u[:fit_size], y[:fit_size], structure, start, outliers=flags[:fit_size])
    try:
        tail = validation.compare(structure, ml.params, u[fit_size:], y_est[fit_size:])
    except ValueError:  # the flags leave too few (or constant) held-out samples
        return -math.inf
    return float(tail.fit)

