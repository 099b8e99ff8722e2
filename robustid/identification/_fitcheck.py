"""The no-fit check (issue 23): a model whose free-run fit on its own estimation data is
below 0 % is reported with a :class:`~robustid.NoFitWarning`, never returned silently."""

from __future__ import annotations

import warnings

import numpy as np

from ..exceptions import NoFitWarning


def estimation_fit(structure, theta, u, y, flags) -> float:
    r"""NRMSE fit (%) of the free-run simulation on the estimation record itself.

    .. math:: \mathrm{fit} = 100\,\bigl(1 - \lVert y - \hat y\rVert / \lVert y - \bar y
              \rVert\bigr)

    over the samples neither missing nor flagged, ``ŷ`` the model's simulation from ``u``
    with its own constant and the initial state by least squares
    (:func:`robustid.validation.compare`).

    Parameters
    ----------
    structure : robustid.esr.Structure
    theta : ndarray (n_theta,)
    u : ndarray (N,) or (N, m)
    y : ndarray (N,)
        The estimation output (NaN: missing).
    flags : ndarray of bool (N,)
        The samples flagged as outliers (left out).

    Returns
    -------
    float
        The fit, NaN when too few samples are left to score it.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> u = np.random.default_rng(0).normal(size=200)
    >>> y = np.r_[0.0, 0.5 * u[:-1]]                  # y[k] = 0.5 u[k-1]
    >>> s = esr.Structure(1, offset=False)
    >>> round(estimation_fit(s, np.array([0.0, 0.5]), u, y, np.zeros(200, bool)), 6)
    100.0
    """
    from .. import validation

    y_scored = np.where(flags, np.nan, y)
    try:
        return float(validation.compare(structure, theta, u, y_scored).fit)
    except ValueError:  # too few (or constant) samples left to score
        return float("nan")


def warn_no_fit(fit: float, what: str, stacklevel: int) -> None:
    """Warn (:class:`~robustid.NoFitWarning`) when ``fit`` (%) is below 0; ``what``
    names the model(s) it is the fit of."""
    if fit < 0.0:  # NaN: not scored, not warned
        warnings.warn(
            f"{what} fits the estimation data at {fit:.1f} % (free-run NRMSE fit, flagged "
            "samples left out), below 0: it explains the output worse than its mean. No "
            "linear structure of these orders and delays fits; check the columns (u and "
            "y swapped?), the delay, or whether the output depends on the input at all.",
            NoFitWarning,
            stacklevel=stacklevel + 1,
        )
