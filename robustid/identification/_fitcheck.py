"""The no-fit check (issue 23): a model whose free-run fit on its own estimation data is
not above 0 % (beyond what its fitted parameters reach on an output unrelated to the
input) is reported with a :class:`~robustid.NoFitWarning`, never returned silently."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..exceptions import NoFitWarning

#: The chance bound is this quantile of the fit on an output unrelated to the input.
CHANCE_QUANTILE = 0.99


def estimation_fit(structure, theta, u, y, flags, known: float | None = None
                   ) -> tuple[float, float]:
    r"""NRMSE fit (%) of the free-run simulation on the estimation record itself, and the
    fit it must exceed to explain more than chance.

    .. math:: \mathrm{fit} = 100\,\bigl(1 - \lVert y - \hat y\rVert / \lVert y - \bar y
              \rVert\bigr)

    over the ``N_s`` samples neither missing nor flagged, ``ŷ`` the model's simulation
    from ``u`` with its own constant and the initial state by least squares
    (:func:`robustid.validation.compare`). In-sample, ``k = n_θ + n`` fitted numbers (the
    parameters and the initial state) explain a share ``R² = 1 - (1 - fit/100)²`` of an
    output unrelated to the input that is ``Beta(k/2, (N_s - k)/2)``-distributed (least
    squares on ``k`` regressors; the bound thus approximates the output-error fit): the
    chance bound is ``100 (1 - sqrt(1 - q))`` with ``q`` its :data:`CHANCE_QUANTILE`
    quantile (1–2.5 % for 600 samples and ``k`` of 4–13), never below 0.

    Parameters
    ----------
    structure : robustid.esr.Structure
    theta : ndarray (n_theta,)
    u : ndarray (N,) or (N, m)
    y : ndarray (N,)
        The estimation output (NaN: missing).
    flags : ndarray of bool (N,)
        The samples flagged as outliers (left out).
    known : float, optional
        The fit itself when already computed (``compare(structure, theta, u, y with
        the flags NaN).fit``, as the refinement's focus check does): not simulated again.

    Returns
    -------
    fit, chance : float
        The fit (NaN when too few samples are left to score it) and the chance bound.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> u = np.random.default_rng(0).normal(size=200)
    >>> y = np.r_[0.0, 0.5 * u[:-1]]                  # y[k] = 0.5 u[k-1]
    >>> s = esr.Structure(1, offset=False)
    >>> fit, chance = estimation_fit(s, np.array([0.0, 0.5]), u, y, np.zeros(200, bool))
    >>> round(fit, 6), round(chance, 1)
    (100.0, 2.8)
    """
    from .. import validation

    y_scored = np.where(flags, np.nan, y)
    chance = chance_fit(structure.n_theta + structure.order, int(np.sum(np.isfinite(y_scored))))
    if math.isnan(chance):
        return math.nan, chance
    if known is not None:
        return float(known), chance
    try:
        return float(validation.compare(structure, theta, u, y_scored).fit), chance
    except ValueError:  # too few (or constant) samples left to score
        return math.nan, chance


def chance_fit(k: int, scored: int) -> float:
    """The fit (%) that ``k`` least-squares regressors exceed on ``scored`` samples of an
    output unrelated to them with probability ``1 -`` :data:`CHANCE_QUANTILE`:
    ``100 (1 - sqrt(1 - q))``, ``q`` that quantile of ``R² ~ Beta(k/2, (scored - k)/2)``
    (NaN for ``scored <= k + 1``).

    Examples
    --------
    >>> round(chance_fit(7, 600), 2)
    1.54
    """
    from scipy.stats import beta

    if scored <= k + 1:
        return math.nan
    q = float(beta.ppf(CHANCE_QUANTILE, k / 2, (scored - k) / 2))
    return 100.0 * (1.0 - math.sqrt(1.0 - q))


def warn_no_fit(fit: float, chance: float, what: str, stacklevel: int) -> None:
    """Warn (:class:`~robustid.NoFitWarning`) when ``fit`` (%) is not above ``chance``
    (%, 0 for a fit on data the model was not fitted to); ``what`` names the model(s)."""
    if fit <= chance:  # NaN: not scored, not warned
        bound = (f"not above the {chance:.1f} % its fitted parameters reach on an output "
                 "unrelated to the input" if chance > 0 else "below 0")
        warnings.warn(
            f"{what} fits the estimation data at {fit:.1f} % (free-run NRMSE fit, flagged "
            f"samples left out), {bound}: it explains the output no better than its mean. "
            "No linear structure of these orders and delays fits; check the columns (u "
            "and y swapped?), the delay, or whether the output depends on the input at "
            "all.",
            NoFitWarning,
            stacklevel=stacklevel + 1,
        )
