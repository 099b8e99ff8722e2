r"""``identify(..., model=)``: the transfer-function or the state-space family, or a choice.

:func:`robustid.identify` hands ``model="ss"`` and ``model="auto"`` to :func:`dispatch`
(``model="tf"``, its default, stays in identify). ``model="auto"`` chooses on the
estimation data by a hold-out fit (:func:`choose_family`): both families are fitted on the
first ``HOLDOUT`` (2/3) of the record and scored on the rest, cut into ``BLOCKS`` (4)
stretches, by the free-run simulation fit of their dynamics on each (mean-removed, the
initial state by least squares, the entries that the gross screen of each output flags
left out: one common set of entries for both families). The one-standard-error rule
(Breiman et al., *Classification and Regression Trees*, 1984, §3.4.3) keeps the simpler
family, the transfer function (fewer parameters for one output), unless the state-space
fit is higher by more than the standard error of the mean difference over the stretches;
the chosen family is refitted on the whole record. Several outputs leave one family, the
state-space one.

Why a hold-out fit and not an information criterion: the two families' likelihoods are of
different criteria (the transfer-function route's focus may choose an output-error fit,
whose likelihood is of simulation errors; the state-space refinement's of prediction
errors, with other flagged entries), and the score that judges a model (the protocol's
validation fit) is a free-run simulation fit: the hold-out fit is that score on data the
fits have not seen. Why the standard-error rule: on plants both families contain, the two
hold-out fits tie (within half a point) and either choice is as good, so the simpler
family should not lose to noise; on real records the hold-out part of the estimation data
predicts the validation part only roughly (a record's later part is another stretch of
the experiment). ``benchmarks/subspace_real.py --auto`` measures it on the one-output
shared records (clean and 15 % spikes) and 12 simulated plants: the rule picks the family
of the better validation fit in 4 of the 7 cases where the families' validation fits
differ by more than half a point, and loses 4.8 points of validation fit in total over the
24 cases (at most 1.9 in one), where always the transfer function loses 5.4 and always
the state-space family 8.4.
"""

from __future__ import annotations

import inspect

import numpy as np

from .._checks import check_order
from ._fit import gross_flags
from ._identify import fit_ss, sample_time, warn_ss
from ._model import StateSpaceModel, as_io
from ._structure import SSStructure

__all__ = ["BLOCKS", "HOLDOUT", "MODELS", "choose_family", "dispatch", "holdout_fit"]

#: The ``model`` values of :func:`robustid.identify`.
MODELS = ("tf", "ss", "auto")
#: Share of the record the families are fitted on for ``model="auto"``.
HOLDOUT = 2 / 3
#: Stretches of the hold-out part whose fits give the standard error of the difference.
BLOCKS = 4


def _several_outputs(y) -> bool:
    return not isinstance(y, str) and np.ndim(y) == 2 and np.shape(y)[1] > 1


def check_model(model, y) -> None:
    """A ValueError for an unknown ``model`` or several outputs with ``model="tf"``."""
    if not isinstance(model, str) or model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if model == "tf" and _several_outputs(y):
        raise ValueError(
            f"y shape (N,) or (N, 1) (one output) for the transfer-function family "
            f"(model='tf'), got {np.shape(y)} ({np.shape(y)[1]} outputs): use model='ss' "
            "(the state-space family) for several outputs"
        )


def _io(data, y, u):
    """``(u, y)`` of identify's calling forms: arrays, or columns of the DataFrame ``data``."""
    if isinstance(y, str):
        y = data[y]
    if isinstance(u, str) or (isinstance(u, list) and all(isinstance(c, str) for c in u)):
        u = data[u]
    return (data if u is None else u), y


def holdout_fit(model, u: np.ndarray, y: np.ndarray) -> float:
    """Mean over the outputs of the free-run fit of ``model``'s dynamics on ``(u, y)``:
    each mean-removed, the entries the gross screen flags left out (NaN where it fails).

    ``model`` is a :class:`StateSpaceModel` or a transfer-function
    :class:`~robustid.Identification`.
    """
    keep = ~gross_flags(y)
    yd = np.where(keep, y, np.nan)
    yd = yd - np.nanmean(yd, axis=0)
    ud = u - u.mean(axis=0)
    with np.errstate(all="ignore"):
        try:
            if isinstance(model, StateSpaceModel):
                dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam,
                                      dt=model.dt, delay=model.delay)
                fit = dev.compare(ud, yd).fit
            else:
                fit = model.compare(ud[:, 0] if ud.shape[1] == 1 else ud, yd[:, 0],
                                    offset="none").fit
        except (ValueError, np.linalg.LinAlgError):
            return np.nan
    return float(np.mean(fit))


def choose_family(u, y, structure: SSStructure, *, fit_tf, random_state=None,
                  **options) -> tuple[str, dict]:
    """``model="auto"``'s choice by the hold-out fit (module docstring) for ``structure``.

    ``fit_tf`` is the transfer-function family's fit, :func:`robustid.identify` (passed
    in, so that this lower layer does not import the identify layer above it), given the
    structure whole (:meth:`SSStructure.transfer_function`); the state-space family's is
    :func:`~robustid.subspace._identify.fit_ss`, its warnings issued here.

    Returns
    -------
    family : {"tf", "ss"}
    fits : dict
        Each family's hold-out fit per stretch, ndarray (BLOCKS,) (NaN: its fit failed).
    """
    u_arr, y_arr = as_io(u, y)
    if y_arr.shape[1] > 1:
        return "ss", {}
    cut = int(round(HOLDOUT * y_arr.shape[0]))
    fit_u = u_arr[:cut, 0] if u_arr.shape[1] == 1 else u_arr[:cut]
    fits = {}
    for family in ("tf", "ss"):
        try:
            if family == "tf":
                m = fit_tf(fit_u, y_arr[:cut, 0], structure.transfer_function(),
                           random_state=random_state, **options)
            else:
                m = fit_ss(structure, u_arr[:cut], y_arr[:cut],
                           focus=options.get("focus", "auto"),
                           refine=options.get("refine", "ml"))
                warn_ss(m, u_arr[:cut], y_arr[:cut], stacklevel=1)
        except ValueError:
            fits[family] = np.full(BLOCKS, np.nan)
            continue
        stretches = np.array_split(np.arange(cut, y_arr.shape[0]), BLOCKS)
        fits[family] = np.array([holdout_fit(m, u_arr[k], y_arr[k]) for k in stretches])
    diff = fits["ss"] - fits["tf"]
    if np.all(np.isnan(fits["tf"])):
        return "ss", fits
    se = np.std(diff, ddof=1) / np.sqrt(BLOCKS)
    return ("ss" if np.mean(diff) > se else "tf"), fits


def _check_tf_only(fit_tf, options: dict) -> None:
    """A ValueError naming the options of ``fit_tf`` (the transfer-function family's
    ``identify``) that ``options`` sets away from their defaults: the state-space family
    has none of them (its robustness is its own Huber refinement and flags), and an option
    a fit does not use must not be ignored in silence."""
    defaults = {name: p.default for name, p in inspect.signature(fit_tf).parameters.items()
                if p.default is not inspect.Parameter.empty}
    # identify's own further keywords (**plid_options) have no default: any value is set
    given = sorted(name for name, value in options.items()
                   if name not in defaults or not _same(value, defaults[name]))
    if given:
        raise ValueError(
            f"{', '.join(given)}: option(s) of the transfer-function family (model='tf'), "
            "not of the state-space family (model='ss'); leave them at their defaults, or "
            "use model='tf' or model='auto' (which passes them to its transfer-function fit)"
        )


def _same(value, default) -> bool:
    """``value`` is ``default`` (None, a string, a number) and not an array or an object."""
    return value is default or (isinstance(value, (str, int, float)) and
                                isinstance(default, (str, int, float)) and value == default)


def dispatch(model: str, data, y, order, *, fit_tf, check_tf=None, u=None, delay=1,
             offset: bool = True, dt=None, focus: str = "auto", refine: str | None = "ml",
             random_state=None, **options):
    """``identify(..., model=model)`` for ``model`` "ss" or "auto" (module docstring);
    ``fit_tf`` as in :func:`choose_family`; ``check_tf(structure)`` (optional) raises for
    options the transfer-function fit of ``structure`` (an
    :class:`~robustid.model.esr.Structure`) would refuse, before ``"auto"`` fits either
    family.

    Returns
    -------
    StateSpaceModel or Identification
    """
    check_model(model, y)
    if model == "ss":
        _check_tf_only(fit_tf, options)
    u_obj, y_obj = _io(data, y, u)
    if isinstance(order, str) or isinstance(delay, str):
        raise ValueError(f"model={model!r} needs an integer order and delay (order='auto' "
                         "and delay='auto' are of model='tf')")
    u_arr, y_arr = as_io(u_obj, y_obj)
    structure = SSStructure.of(u_arr, y_arr, check_order(order), delay, offset)
    if model == "auto":
        if check_tf is not None and structure.dim_y == 1:
            check_tf(structure.transfer_function())
        model, _ = choose_family(u_arr, y_arr, structure, fit_tf=fit_tf,
                                 random_state=random_state, focus=focus, refine=refine,
                                 **options)
        if model == "tf":
            return fit_tf(data, y, order, u=u, delay=delay, offset=offset, dt=dt,
                            focus=focus, refine=refine, random_state=random_state, **options)
    fit = fit_ss(structure, u_arr, y_arr, dt=sample_time(y_obj, dt), focus=focus, refine=refine)
    warn_ss(fit, u_arr, y_arr, stacklevel=4)  # dispatch, identify, its wrapper: the caller
    return fit
