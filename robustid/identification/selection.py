r"""Robust choice of the model order and the input delays (MATLAB's ``selstruc``).

:func:`select_structure` ranks every candidate structure ``(n, nk)`` by an information
criterion of its maximum-likelihood fit (:ref:`theory-ml`),

.. math::

    \mathrm{AIC} = -2\ell + 2p, \qquad \mathrm{BIC} = -2\ell + p \log N_C,

or by the fit on a held-out part of the record. By an information criterion each order
is represented by its delay whose free-run simulation fits the record best (by the
output-error BIC, :func:`_best`: delay 0 has one coefficient more), and the criterion
ranks these orders: the one-step predictor that the likelihood scores hardly
depends on the delay where the output's own past predicts it well (a slow or
integrating plant), while the simulation is driven by the input alone.
:func:`robustid.identify` with ``order="auto"``, ``delay="auto"`` fits the structure this
function chooses with its default candidates.

The criterion is made robust by computing it for every candidate on one common set ``C``
of samples: those not flagged as outliers by one robust identification of a moderate
model (the stages of :func:`robustid.identify`, :mod:`robustid.identification.pipeline`), and past
the longest initial transient of all candidates. Outliers therefore never enter the
likelihood of any candidate, and cannot push the order up.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .._blas import one_blas_thread
from .._checks import as_real_array, check_positive
from ..model import esr
from ..robust.offline.arx import ExcitationWarning
from ._fitcheck import estimation_fit, warn_no_fit
from ._stages import Event, emit, iv_start, ml_fit
from .pipeline import Options, Problem, run

__all__ = ["StructureSelection", "select_structure"]

CRITERIA = ("bic", "aic", "validation")
#: Order of the robust identification that flags the outliers shared by all candidates.
FLAG_ORDER = 4
#: Innovations smaller than this share of the output's spread are rounding error, not
#: information: the criterion floors the innovation variance at ``(RESOLUTION sd(y))²``,
#: so that on noise-free data every order that fits exactly ties and the smallest wins.
RESOLUTION = 1e-8
#: Candidate orders of :func:`select_structure` (and of ``identify(order="auto")``).
ORDERS = range(1, 9)
#: Candidate delays of one input by default (and of ``identify(delay="auto")``).
DELAYS = range(0, 11)
#: Several inputs: the default delays are estimated at the candidate order nearest this.
DELAY_ORDER = 2


class StructureSelection:
    """Result of :func:`select_structure`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per candidate: ``order``, ``delay``, ``n_params`` (of ``a``, ``b``, ``c``
        and the noise model), ``loglike``, ``aic``, ``bic``, ``estimation_fit`` (%, the
        free-run fit on the record, flagged samples left out) and ``chance_fit`` (%, the
        fit its parameters reach on an output unrelated to the input), or with criterion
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
    events : tuple of robustid.identification._stages.Event
        What the fits reported (a candidate's refinement that did not converge, the
        start's fallbacks); only the excitation of the inputs is warned about.
    delay_limit : int or None
        The longest delay tried when the delays were the default (one input), else None.
    offset : bool
        Whether every candidate estimated an operating point.
    structure : robustid.model.esr.Structure
        The chosen structure whole: ``identify(u, y, sel.structure)`` fits it.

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
    >>> sel.structure
    Structure(order=1, dim_u=1, delay=[1], offset=True)
    """

    def __init__(self, table, order, delay, criterion, outliers, nobs, events=(),
                 delay_limit=None, offset: bool = True):
        self.table = table
        self.order = order
        self.delay = delay
        self.criterion = criterion
        self.outliers = outliers
        self.nobs = nobs
        self.events = tuple(events)
        self.delay_limit = delay_limit
        self.offset = offset

    @property
    def structure(self) -> esr.Structure:
        """The chosen structure (order, delay, offset; one delay per input)."""
        dim_u = 1 if np.ndim(self.delay) == 0 else len(self.delay)
        return esr.Structure(self.order, dim_u, self.delay, self.offset)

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


@one_blas_thread
def select_structure(
    u,
    y,
    *,
    orders=ORDERS,
    delays=None,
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
    orders : iterable of int
        Candidate orders ``n >= 1`` (default 1–8).
    delays : iterable of int, optional
        Candidate delays ``nk >= 0`` (0: direct feedthrough; with several inputs every
        combination of one delay per input is tried; a delay given as a tuple of one delay
        per input is tried as it is). Default: 0–10 for one input; for several, the delays
        :func:`~robustid.estimate_delay` finds (input by input, at the candidate order
        nearest ``DELAY_ORDER``).
    criterion : {"bic", "aic", "validation"}
        Information criterion of the maximum-likelihood fit on the common sample set, or
        ``"validation"``: NRMSE fit % of the free-run simulation on the last ``holdout``
        share of the record of a model fitted on the rest.
    offset : bool
        Estimate an operating point in every candidate.
    holdout : float
        Share of the record held out for ``criterion="validation"``.
    random_state : None, int or Generator
        Seed of the robust identification that flags the outliers (None: 0, so that the
        choice is reproducible).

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
    NoFitWarning
        No candidate fits the record above chance: every free-run fit on the record
        (flagged samples left out) is at most its ``chance_fit``, or with
        ``criterion="validation"`` every held-out fit is below 0.
    ExcitationWarning
        The inputs identify none of the candidate orders (a sum of ``s`` sines excites
        the orders ``n <= s``; :func:`~robustid.robust.offline.arx.unidentified_count`): the
        lowest is fitted. Otherwise only the identified orders are tried.

    See Also
    --------
    robustid.identify : Fits the chosen structure (``identify(u, y, "auto",
        delay="auto")`` fits the one ``select_structure(u, y)`` chooses).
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
    sel = select_candidates(u, y, orders=orders, delays=delays, criterion=criterion,
                            offset=offset, holdout=holdout, random_state=random_state)
    # the excitation is the user's to know; a candidate's fit is reported in sel.events
    emit([e for e in sel.events if issubclass(e.category, ExcitationWarning)], stacklevel=3)
    t = sel.table  # the hold-out fit of a model that explains nothing is below 0
    excess = t["fit"] if criterion == "validation" else t["estimation_fit"] - t["chance_fit"]
    best = t.loc[excess.idxmax()] if excess.notna().any() else None
    if best is not None and excess.max() <= 0:
        fit = best["fit" if criterion == "validation" else "estimation_fit"]
        chance = 0.0 if criterion == "validation" else best["chance_fit"]
        warn_no_fit(fit, chance, f"every candidate ({len(t)}; the best, order "
                    f"{best['order']} delay {best['delay']})", stacklevel=3)
    return sel


def select_candidates(u, y, *, orders, delays, criterion, offset, random_state,
                      holdout=1.0 / 3.0) -> StructureSelection:
    """:func:`select_structure` without warnings: what happened is in the result's
    :attr:`~StructureSelection.events`."""
    import pandas as pd

    from ..robust.offline.arx import excitation, unidentified_count
    from ..robust.offline.start import minimum_samples
    from ..validation._compare import fewest_scored

    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    orders = _candidates(orders, "orders")
    y = as_real_array(y, "y").reshape(-1)
    u = as_real_array(u, "u")
    m = 1 if u.ndim == 1 else u.shape[1]
    if u.shape[0] != y.size:
        raise ValueError(f"u and y must have the same length, got {u.shape} and {y.shape}")
    random_state = 0 if random_state is None else random_state
    events: list = []
    limit = max(DELAYS) if delays is None and m == 1 else None
    if delays is None:
        delays, found = _default_delays(u, y, m, orders, offset, random_state)
        events += found
    delays = list(delays) if np.iterable(delays) else [delays]
    fixed = [tuple(int(v) for v in d) for d in delays if np.ndim(d) == 1]  # one per input
    delays = (sorted({v for d in fixed for v in d}) if fixed
              else _candidates(delays, "delays", minimum=0))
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
        need = fewest_scored(esr.Structure(max(feasible), delay=max(delays)))
        measured = int(np.sum(np.isfinite(y[fit_size:])))
        if measured <= need:
            raise ValueError(
                f"the held-out part (the last {N - fit_size} samples) has {measured} measured "
                f"outputs, fewer than the {need + 1} criterion='validation' needs: a larger "
                "holdout, or criterion='bic'"
            )
    # the orders the inputs identify (a sum of s sines excites orders n <= s only; beside
    # a rich input, orders up to 2s); if none, the lowest is fitted with a warning
    orders = [n for n in feasible if not unidentified_count(u, n, offset=offset)]
    if not orders:
        _, thin = excitation(u, feasible[0], offset=offset)  # (a constant u: ValueError)
        events.append(Event("selection", ExcitationWarning, thin))
        orders = feasible[:1]
    # one robust fit of a moderate model flags the outliers for all candidates
    flags, missing, found = common_flags(
        u, y, esr.Structure(min(max(orders), FLAG_ORDER), m, min(delays), offset), random_state
    )
    events += found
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
            row["fit"], found = _holdout_fit(structure, u, y, flags, fit_size)
        else:
            start = iv_start(structure, u, y, flags)
            fit, found = (None, ()) if start is None else _criteria(structure, u, y, start,
                                                                   flags, common)
            if fit is None:
                continue
            row.update(fit)
        events += found
        rows.append(row)
    if not rows:
        raise ValueError("no candidate structure could be fitted to these data")
    table = pd.DataFrame(rows)
    key = "fit" if criterion == "validation" else criterion
    table = table.sort_values(key, ascending=criterion != "validation", kind="stable")
    table = table.reset_index(drop=True)
    best = _best(table, key, criterion != "validation", int(common.sum()))
    delay = int(best["delay"]) if m == 1 else tuple(int(d) for d in best["delay"])
    return StructureSelection(table, int(best["order"]), delay, criterion, flags,
                              int(common.sum()), events, limit, offset)


def _delay_order(orders) -> int:
    """The candidate order nearest ``DELAY_ORDER`` (the lower of two)."""
    return min(orders, key=lambda n: (abs(n - DELAY_ORDER), n))


def _default_delays(u, y, m: int, orders, offset: bool, random_state):
    """``delays=None``: ``DELAYS`` for one input; for several, the one combination that
    :func:`~robustid.estimate_delay` finds at the order :func:`_delay_order` (its quiet
    form), with the events of its trial fits."""
    if m == 1:
        return DELAYS, ()
    from ..validation._delay import _scan_delays

    scan, notes = _scan_delays(u, y, order=_delay_order(orders), offset=offset,
                               random_state=random_state)
    return [tuple(scan.delay)], tuple(Event("selection", UserWarning, note) for note in notes)


def _best(table, key: str, ascending: bool, nobs: int):
    r"""The best row of ``table`` (sorted by ``key``); by an information criterion, each
    order with its delay of the best output-error BIC, and of these the order with the
    best ``key``. The output-error BIC of a candidate with ``p`` parameters whose free run
    fits the record's ``nobs`` common samples by ``F`` % (``estimation_fit``, flagged
    samples left out) is

    .. math::

        \mathrm{BIC}_{OE} = 2 N_C \log(1 - F / 100) + p \log N_C:

    the best free run among the delays ``nk >= 1`` of an order (they have as many
    parameters), and delay 0 (one more, its ``b0``) only if it is better by more than its
    parameter's price.

    The orders are the likelihood's to rank; the delays are not: the one-step predictor
    depends on the delay only through the input's share of the prediction, which is small
    where the output's own past predicts it well (a slow or an integrating plant), so that
    the likelihoods of the delays differ by little more than the flags' noise. Ballbeam
    with 15 % spikes: order 3 with delay 8 had the best BIC, 30 below delay 0's, and a
    free run of 66 % against 68–70 % for delays 0–3 (identify's validation fit at
    ``(3, 8)``: 68 %, at ``(2, 2)``, the choice: 88 %); on the dryer the free run picks
    its dead time, 3, where BIC preferred delay 2 by 4.6 (a free leading coefficient
    mimics one sample of dead time)."""
    best = table.iloc[0]
    if not ascending:
        return best
    miss = np.clip(1.0 - table["estimation_fit"].to_numpy(dtype=float) / 100.0, 1e-300, None)
    oe = 2.0 * nobs * np.log(miss) + table["n_params"].to_numpy(dtype=float) * math.log(nobs)
    if not np.isfinite(oe).any():
        return best
    oe = np.where(np.isfinite(oe), oe, np.inf)
    rows = [idx[np.argmin(oe[idx])] for idx in table.groupby("order").indices.values()]
    return table.iloc[min(rows, key=lambda i: table[key].iloc[i])]


def _criteria(structure, u, y, start, flags, common):
    """The candidate's ``n_params``, ``loglike``, ``aic`` and ``bic``: of its
    maximum-likelihood fit (innovations form), the likelihood on the common samples only
    (None if no common sample has a finite innovation); and the fit's events."""
    ml, events = ml_fit("selection", u, y, structure, start, outliers=flags)
    nu = np.asarray(ml.innovations)[common]
    nu = nu[np.isfinite(nu)]
    if not nu.size:
        return None, events
    variance = max(float(np.mean(nu**2)), (RESOLUTION * float(np.std(y[common]))) ** 2)
    loglike = -0.5 * nu.size * (math.log(2.0 * math.pi * variance) + 1.0)
    p = int(ml.n_params)
    fit, chance = estimation_fit(structure, ml.params, u, y, flags)
    return dict(
        n_params=p,
        loglike=loglike,
        aic=-2.0 * loglike + 2.0 * p,
        bic=-2.0 * loglike + p * math.log(nu.size),
        estimation_fit=fit,
        chance_fit=chance,
    ), events


def common_flags(u, y, structure: esr.Structure, random_state):
    """The flags shared by every candidate: those of :func:`robustid.identify`'s stages
    (:func:`robustid.identification.pipeline.run`, default options) on one moderate model,
    ``structure``. Returns the flags, the missing samples (both (N,)) and the stages'
    events."""
    problem = Problem.of(structure, u, y)
    out = run(problem, Options(random_state=random_state))
    guess = out.start.guess
    # a sample that the gross pre-screen and the start's cleaner both call an outlier
    # stays flagged: the moderate model may be mis-structured for the record (its
    # delay is the shortest candidate), and its one-step predictions can then let an
    # absurd value through, which would dominate every candidate's likelihood
    kept = guess.gross_outliers & guess.outliers
    return (out.refined.outliers | kept) & ~problem.missing, problem.missing, out.events


def _holdout_fit(structure, u, y, flags, fit_size) -> tuple[float, tuple]:
    """Fit % on the held-out tail of a model refined on the head (flagged samples out),
    and the refinement's events."""
    from .. import validation

    y_est = np.where(flags, np.nan, y)
    start = iv_start(structure, u[:fit_size], y[:fit_size], flags[:fit_size])
    if start is None:
        return -math.inf, ()
    ml, events = ml_fit("selection", u[:fit_size], y[:fit_size], structure, start,
                        outliers=flags[:fit_size])
    try:
        tail = validation.compare(structure, ml.params, u[fit_size:], y_est[fit_size:])
    except ValueError:  # the flags leave too few (or constant) held-out samples
        return -math.inf, events
    return float(tail.fit), events
