r"""Robust identification of a real plant: robust start, robust PLID, maximum likelihood.

:func:`identify` is the one call most users make. The model is the general structure of
:class:`robustid.model.esr.Structure` (several inputs, input delays ``nk``, an operating point
``c``); every stage works on it. Each stage is a small object of
:mod:`robustid.identification.pipeline`
reading one options record and returning what happened (the lower layers' warnings become
events, which :func:`identify` emits once):

0. **screen**: the gross screen of the output, shared by the start and the flags;
1. **start** (:func:`~robustid.robust.offline.initial_guess`): robust ARX regression (LTS by
   default, with fallbacks) on the rows of a model-based outlier screen, 2SLS refinement,
   a noise level consistent with the one-step prediction errors;
2. **robust pass**: :class:`~robustid.RobustPLID` (``psi``, Hampel by default) over the
   whole record from the start, the start's flagged samples treated as missing;
3. **flags** (:func:`~robustid.robust.offline.model_screen`): a sample is an outlier
   when its one-step prediction error from the cleaned past exceeds a cutoff of robust
   standard deviations of the prediction errors; a long run of flags that are not gross
   is withdrawn as an unmodelled transient, so model misfit and informative transients
   are not mistaken for outliers;
4. **refinement** (``refine="ml"``, :func:`~robustid.likelihood.refine`): the maximum of
   the Gaussian likelihood of the model, computed by a Kalman filter with the flagged
   samples missing and a Huber bound on the normalised innovations; it estimates the
   noise (an innovations-form gain ``K`` and the innovation variance, unless ``R`` and
   ``Q`` are given; ``focus`` chooses between the noise model and the output-error model)
   and the covariance of the parameters. The flags are then re-judged against the refined
   model (the same model-based screen) and the refinement repeated once.
   ``refine=None`` runs the least-squares PLID instead (the flagged samples missing,
   hard rejection beyond ``FINAL_REJECTION`` standard deviations); any
   :class:`~robustid.identification.pipeline.Refinement` can be given instead.

Missing data: NaN in ``y`` is a missing measurement; NaN in any input makes the whole
sample missing and the filters hold the last finite input (zero-order hold).
"""

from __future__ import annotations

import functools
import warnings
from types import MappingProxyType

import numpy as np

from .._blas import one_blas_thread
from .._checks import check_nonnegative, check_order, check_positive
from ..data._record import as_record
from ..exceptions import RobustIDWarning
from ..model import esr
from ..online.plid import RobustPLID
from ..robust.offline import METHODS
from ..robust.offline.arx import check_excitation
from ..robust.offline.start import instrument_lags
from ..robust.psi import as_norm
from ._fitcheck import estimation_fit, warn_no_fit
from ._result import Identification as Identification
from ._stages import FLAG_SIGMAS as FLAG_SIGMAS
from ._stages import FOCUS_RATIO as FOCUS_RATIO
from ._stages import OUTPUT_ERROR as OUTPUT_ERROR
from ._stages import emit
from .pipeline import CLOSE_P0 as CLOSE_P0
from .pipeline import FINAL_REJECTION as FINAL_REJECTION
from .pipeline import THESIS_P0 as THESIS_P0
from .pipeline import Options, Problem, refinement, run

__all__ = ["Identification", "OutlierWarning", "identify"]

#: More flagged samples than this share triggers an :class:`OutlierWarning`.
FLAGGED_WARNING = 0.2
REFINE = ("ml", None)
FOCUS = ("auto", "prediction", "simulation")


class OutlierWarning(RobustIDWarning, UserWarning):
    """More samples flagged as outliers than a model should need (see :func:`identify`).

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", OutlierWarning)   # make it an error
    ...     issubclass(OutlierWarning, UserWarning)
    True
    """


def _check_options(order, model, init, psi, refine, dt, R, Q, focus, window, instruments):
    """identify's options that do not depend on the data, checked before any fit (the
    family choice of ``model="auto"`` fits both families and must not take a bad option
    for a failed fit; the RobustPLID keywords, which need the structure, by
    :func:`_check_plid_options`); returns ``init`` (``"none"`` read as None)."""
    if focus not in FOCUS:
        raise ValueError(f"focus must be one of {FOCUS}, got {focus!r}")
    if window is not None:
        check_order(window, "window")
    if instruments is not None:
        instrument_lags(instruments, order if isinstance(order, int) else 1)
    if isinstance(init, str) and init.lower() == "none":
        init = None
    if init is not None and init not in METHODS:
        raise ValueError(f"init must be None or one of {METHODS}, got {init!r}")
    if refine not in REFINE and not callable(refine):
        raise ValueError(f"refine must be 'ml', None or a pipeline.Refinement, got {refine!r}")
    as_norm(psi)
    if dt is not None:
        check_positive(dt, "dt")
    if R is not None:
        check_positive(R, "R")
    if Q is not None:
        check_nonnegative(Q, "Q")
    if init is None and R is None and model != "ss":  # (for "ss", init is refused itself)
        raise ValueError("R must be given when init is None (it is estimated by the start)")
    return init


def _check_plid_options(options: dict, structure: esr.Structure) -> None:
    """identify's ``**plid_options`` checked on the transfer-function ``structure`` before
    any fit: ``model="auto"`` gives them to its family choice's transfer-function fit,
    which must not take a bad keyword for a failed fit (and choose the other family).

    Examples
    --------
    >>> _check_plid_options({"fading": 2.0}, esr.Structure(2))
    Traceback (most recent call last):
    ...
    ValueError: fading must be in (0, 1], got 2.0
    """
    RobustPLID(structure, **options)


@one_blas_thread
def identify(
    data=None,
    y=None,
    order=None,
    *,
    u=None,
    delay=1,
    offset: bool = True,
    psi="hampel_tanh",
    init: str | None = "lts",
    refine: str | None = "ml",
    focus: str = "auto",
    window: int | None = None,
    R: float | None = None,
    Q: float | None = None,
    dt: float | None = None,
    random_state=None,
    instruments: int | None = None,
    criterion: str = "bic",
    model: str = "tf",
    **plid_options,
) -> Identification:
    r"""Identify a plant robustly: robust start, robust PLID, maximum likelihood.

    See the module docstring for the stages (:ref:`theory-identify`; T 125–142).

    Parameters
    ----------
    data : array_like (N,) / (N, m), or pandas.DataFrame
        The input ``u`` (then ``y`` is the output; a DataFrame of input columns too), or a
        DataFrame whose columns ``u`` (a name or a list of names) and ``y`` (a name) are
        used.
    y : array_like (N,) or (N, 1), or str
        The measured output (NaN marks a missing sample), or its column name.
    order : int, "auto" or robustid.model.esr.Structure
        Model order ``n >= 1``; ``"auto"``: the order (1–8) that
        :func:`~robustid.select_structure` chooses (``criterion``); or the structure
        whole (``identify(u, y, Structure(3, delay=2, offset=True))``), whose ``delay``
        and ``offset`` are used (``offset=False`` unless it says so): ``delay`` and
        ``offset`` left at their defaults are the structure's, given as well they must
        agree with it (a ValueError otherwise), and its ``dim_u`` with the inputs.
    u : str, list of str or array_like, optional
        Input column(s) with a DataFrame, or the input itself (``identify(u=…, y=…)``).
    delay : int, sequence of int or "auto"
        Input delay ``nk >= 0`` per input (MATLAB's ``nk``; 1: the input acts after one
        sample, 0: in the same sample, a direct feedthrough ``b0``); ``"auto"``: the delay
        :func:`~robustid.select_structure` chooses among its default delays (one input:
        0–10; several inputs: :func:`~robustid.estimate_delay`'s, input by input) for
        ``order``. With both ``"auto"``, the structure is the one ``select_structure(u, y,
        criterion=…, offset=…, random_state=…)`` chooses: one call, one choice.
    offset : bool
        Estimate the operating point (``A(q) y = Σ B_j(q) u_j + c``); False for data
        already in deviation form.
    psi : None, str or RobustNorm
        The ψ of the robust pass (:class:`~robustid.RobustPLID`); None: least squares.
    init : {"lts", "lms", "mm", "huber"} or None
        Regression of the start; None starts from ``s(0) = 0``, ``P(0) = 10³`` (then
        ``R`` must be given).
    refine : {"ml", None} or robustid.identification.pipeline.Refinement
        The last stage: maximum likelihood (default), the least-squares PLID pass, or any
        object with the call of :class:`~robustid.identification.pipeline.Refinement`.
    focus : {"auto", "prediction", "simulation"}
        What the refinement is for (MATLAB's ``Focus``) when the noise is not given:
        ``"prediction"`` keeps the noise model chosen by BIC (state noise ``Q ∝ R`` or a
        free innovations gain ``K``: the efficient estimate when the model structure is
        right); ``"simulation"`` fits the output-error model (``K = 0``: the best free-run
        simulation, what a controller designer compares); ``"auto"`` keeps the noise
        model unless its free-run simulation error on the estimation data is more than
        ``FOCUS_RATIO`` (1.25) times that of the output-error model — the sign of a
        model too simple for the plant, whose noise model then absorbs misfit.
    window : int, optional
        Samples of the offline start (default: all).
    R, Q : float, optional
        Measurement- and state-noise variances. Give both when they are known (the
        refinement then fits the parameters of the Kalman filter with this noise);
        by default the refinement estimates the noise (innovations form) and the robust
        pass uses ``R`` of the start and ``Q = R``.
    dt : float, optional
        Sample time in seconds. Default: from the index of pandas data (a
        ``DatetimeIndex`` / ``TimedeltaIndex``, or floats or integers in seconds), else 1
        (the model counts samples: :attr:`~robustid.identification.results.Model.time_unit`
        ``"sample"``); with an integer index, ``dt`` is the time of one sample number
        (row ``k`` at ``k dt``). A ``RangeIndex`` (pandas' default) carries no time.
    random_state : None, int, SeedSequence or numpy.random.Generator
        Seed of the LTS / LMS search.
    instruments : int, optional
        Lagged inputs of the 2SLS step of :func:`~robustid.robust.offline.initial_guess`.
    criterion : {"bic", "aic", "validation"}
        Of the structure selection with ``order="auto"`` / ``delay="auto"``.
    model : {"tf", "ss", "auto"}
        The model family: ``"tf"`` (default) the transfer function of this page, one
        output; ``"ss"`` the state-space family with several outputs,
        :func:`~robustid.identify_ss` (``order``, ``delay``, ``offset``, ``dt``, ``focus``
        are passed on; it returns a :class:`~robustid.subspace.StateSpaceModel`; the
        options of this family alone, ``psi``, ``init``, ``window``, ``R``, ``Q``,
        ``instruments``, ``criterion`` and ``**plid_options``, raise a ``ValueError``
        naming them unless left at their defaults);
        ``"auto"`` the family of the better hold-out fit on the estimation data
        (:mod:`robustid.subspace._family`; several outputs: ``"ss"``); its
        transfer-function fits take every option. identify's own options are checked
        before any fit, for each family (with ``"auto"`` the RobustPLID keywords too).
    **plid_options
        Passed to the :class:`~robustid.RobustPLID` passes (``stochastic``,
        ``open_loop_correction``, ``fading``, ``Q_theta``, ``R_u``; ``x0`` and ``P0``
        replace the start of the robust pass).

    Returns
    -------
    Identification

    Raises
    ------
    ValueError
        Mismatched lengths (both shapes named), too few samples for the structure, an
        input without a finite sample or a constant one, all-NaN data, a bad
        ``order``/``delay``/``refine``, ``init=None`` without ``R``.

    Warns
    -----
    ExcitationWarning
        The input is not persistently exciting of order ``2n`` (a periodic input with
        few lines, a staircase): the model is fitted, the rank found and the order it
        supports are named, and the unidentified directions get NaN standard errors.
    UserWarning
        The data hold a time that gives no sample time (an index of strings, say, or a
        column of datetimes that is not the index: ``dt = 1`` is assumed), or a time index
        whose step disagrees with the given ``dt`` (``dt`` is used).
    NoFitWarning
        The model's free-run fit on its own estimation data (flagged samples left out)
        is not above 0 % (nor above the fit its parameters reach on an output unrelated
        to the input, :func:`~robustid.identification._fitcheck.estimation_fit`): no
        linear structure of this order and delay fits the record. Not judged when the
        OutlierWarning below fires (the unflagged rest is then no fair judge).
    OutlierWarning
        More than 20 % of the samples flagged (likely a wrong offset setting, order,
        delay or column).
    robustid.ConvergenceWarning
        The refinement did not converge (the robust PLID's estimate is kept).

    See Also
    --------
    select_structure : Choose the order and the delay (``order="auto"``, ``delay="auto"``).
    Model.compare : Validation fit on new data.
    refine : The maximum-likelihood stage on its own.
    robustid.identify_many : Many records, in parallel.

    References
    ----------
    .. [1] *Statistically Robust Pseudo Linear Identification*, master's thesis (the method this
       package implements; its equation numbers are the (T n) tags of :doc:`/theory`).
    .. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 2000, epsilon=0.1, magnitude=1000.0, random_state=0)
    >>> result = identify(data.u, data.z, 3, random_state=0)   # 10 % outliers
    >>> bool(np.allclose(result.a, [-1.8, 1.3, -0.4], atol=0.05))
    True
    >>> bool(0.09 < result.outliers.mean() < 0.12)             # flagged: the outliers
    True

    The structure whole, in place of the order and its keywords:

    >>> whole = identify(data.u, data.z, esr.Structure(3, offset=True), random_state=0)
    >>> bool(np.array_equal(whole.params, result.params))
    True
    """
    whole = order if isinstance(order, esr.Structure) else None
    if whole is not None:  # the structure whole: its parts, those given as well agreeing
        esr.as_structure(whole, None, delay, offset, defaults={"delay": 1, "offset": True})
        order, delay, offset = whole.order, list(whole.delay), whole.offset
    checked_init = _check_options(order, model, init, psi, refine, dt, R, Q, focus, window,
                                  instruments)
    if model != "tf" or np.ndim(y) == 2 and np.shape(y)[1] > 1:  # the state-space family
        from ..subspace._family import dispatch

        return dispatch(model, data, y, order, fit_tf=identify,
                        check_tf=functools.partial(_check_plid_options, plid_options),
                        u=u, delay=delay,
                        offset=offset, dt=dt, focus=focus, random_state=random_state,
                        psi=psi, init=init, refine=refine, window=window, R=R, Q=Q,
                        instruments=instruments, criterion=criterion, **plid_options)
    init = checked_init
    if data is not None and hasattr(data, "columns") and (u is not None or isinstance(y, str)):
        rec = as_record(data, u, y, dt)
    else:  # arrays, Series, or the inputs as a DataFrame: identify(df[["u1", "u2"]], df.y)
        rec = as_record(None, data if u is None else u, y, dt)
    if rec.note is not None:
        fallback = "; dt = 1 (one sample) is assumed" if rec.dt is None else ""
        warnings.warn(rec.note + fallback, UserWarning, stacklevel=3)  # the caller's line
    if order is None:
        raise TypeError("identify() needs the model order (an int, 'auto' or a Structure)")
    if order != "auto":
        order = check_order(order)
    dim_u = 1 if rec.u.ndim == 1 else rec.u.shape[1]
    if whole is not None and whole.dim_u != dim_u:
        raise ValueError(f"the structure has dim_u={whole.dim_u} inputs, u has {dim_u}")
    if order == "auto" or isinstance(delay, str) and delay == "auto":
        structure = _auto_structure(rec, order, delay, offset, criterion, random_state)
    else:
        structure = esr.Structure(order, dim_u, delay, offset)
    problem = Problem.of(structure, rec.u, rec.y)
    # a thin input is fitted, with one warning (identify, its BLAS-thread wrapper: caller)
    check_excitation(problem.u, structure, stacklevel=4)
    options = Options(
        psi=psi, init=init, refine=refine, focus=focus, window=window, R=R, Q=Q,
        dt=1.0 if rec.dt is None else rec.dt, random_state=random_state,
        instruments=instruments, x0=plid_options.pop("x0", None),
        P0=plid_options.pop("P0", None), plid=MappingProxyType(plid_options),
    )
    out = run(problem, options)
    emit(out.events, stacklevel=3)  # emit, identify, its BLAS-thread wrapper: the caller
    fit = out.refined
    if not _warn_flagged(fit.outliers, problem.missing, offset):
        # with more than FLAGGED_WARNING of the samples flagged the unflagged rest is no
        # fair judge of the fit (clean samples flagged with the spikes: 3 of the full
        # sweep's 780 runs warned falsely), and the OutlierWarning has said so already
        warn_no_fit(*estimation_fit(structure, fit.theta, problem.held, problem.z,
                                    fit.outliers, known=fit.free_run_fit),
                    f"the model (order {order}, delay {delay})", stacklevel=3)
    missing = problem.missing
    psi_name = psi if psi is None or isinstance(psi, str) else repr(psi)
    uu = problem.u
    u0 = np.nanmean(uu[~missing], axis=0) if (~missing).any() else np.zeros(structure.dim_u)
    ml = fit.ml
    model_args = (
        structure, fit.theta, rec.dt,
        dict(K=fit.K, cov=fit.cov, R=fit.R, u_names=rec.u_names, y_name=rec.y_name, u0=u0,
             unidentified=None if ml is None else ml.unidentified),
    )
    return Identification(
        model_args, history=fit.history, outliers=fit.outliers, missing=missing,
        initial=out.start.guess, plid=fit.plid, ml=ml, events=dict(fit.divergence),
        psi=psi_name, init=init, refine=refinement(refine).name,
        Q=Q if options.known_noise else None, data=(uu, rec.y, rec.start),
    )


def _auto_structure(rec, order, delay, offset: bool, criterion: str,
                    random_state) -> esr.Structure:
    """``order="auto"`` / ``delay="auto"``: the structure that
    :func:`~robustid.select_structure` chooses among the orders ``ORDERS`` (or the given
    one) and, with one input, the delays ``DELAYS`` (or the given one); with several
    inputs ``delay="auto"`` is :func:`~robustid.estimate_delay`'s (input by input), as in
    ``select_structure(delays=None)``. ``identify(u, y, "auto", delay="auto")`` is thus
    the structure of ``select_structure(u, y)``."""
    from .selection import ORDERS, select_candidates

    auto_delay = isinstance(delay, str) and delay == "auto"
    # quiet: identify warns about the chosen order's excitation itself, once
    sel = select_candidates(
        rec.u, rec.y, orders=ORDERS if order == "auto" else [order],
        delays=None if auto_delay else [delay], criterion=criterion, offset=offset,
        random_state=random_state,
    )
    if auto_delay and sel.delay_limit is not None and sel.delay == sel.delay_limit:
        warnings.warn(
            f"delay='auto' chose {sel.delay}, the longest delay it tries: the dead time "
            "may be longer; give delay= or rank longer delays with select_structure",
            UserWarning,
            stacklevel=4,  # _auto_structure, identify, its BLAS-thread wrapper: the caller
        )
    return sel.structure


def _warn_flagged(flagged, missing, offset: bool) -> bool:
    """An :class:`OutlierWarning` when more than ``FLAGGED_WARNING`` of the present samples
    are flagged; whether it warned."""
    present = int(np.sum(~missing))
    share = flagged.sum() / max(present, 1)
    if share > FLAGGED_WARNING:
        causes = "the order or the delay, or the wrong columns (u and y swapped?)"
        if not offset:
            causes = "a missing operating point (offset=False on raw data?), " + causes
        warnings.warn(
            f"{100 * share:.0f} % of the samples were flagged as outliers. Unless the "
            f"record is that contaminated, likely causes: {causes}.",
            OutlierWarning,
            stacklevel=4,  # _warn_flagged, identify, its BLAS-thread wrapper: the caller
        )
        return True
    return False
