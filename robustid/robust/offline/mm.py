"""MM and Huber regressions through statsmodels, and the ``fit_robust`` dispatcher.

:ref:`theory-start`: statsmodels' high-breakdown ``RLMDetSMM`` as an alternative to
LTS / LMS, and ``RLM`` (HuberT) for comparison. Both return the common
:class:`~robustid.robust.offline._results.RobustRegressionResults`.
"""

from __future__ import annotations

import numpy as np
from statsmodels.robust import norms
from statsmodels.robust.resistant_linear_model import RLMDetSMM
from statsmodels.robust.robust_linear_model import RLM

from ._results import RegressionData, RobustRegressionResults, from_rlm
from .lms import LMS
from .lts import LTS

__all__ = ["fit_mm", "fit_huber", "fit_robust", "METHODS"]

METHODS = ("lts", "lms", "mm", "huber")


def fit_mm(
    endog,
    exog,
    *,
    efficiency: float = 0.95,
    breakdown_point: float = 0.5,
    norm: norms.RobustNorm | None = None,
) -> RobustRegressionResults:
    """MM-estimator with deterministic S-start (statsmodels ``RLMDetSMM``).

    The S-start uses the non-constant columns of ``exog`` for its starting sets.

    Parameters
    ----------
    endog : array_like, shape (N,)
    exog : array_like, shape (N, p)
    efficiency : float
        Gaussian efficiency of the final M-step.
    breakdown_point : float
        Breakdown point of the S-start.
    norm : statsmodels.robust.norms.RobustNorm, optional
        Redescending norm; default Tukey's biweight.

    Returns
    -------
    RobustRegressionResults
        ``outliers`` are ``|r| > 2.2414 * scale``; no raw fields.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x = np.column_stack([np.ones(80), rng.normal(size=80)])
    >>> y = x @ [1.0, 2.0] + 0.1 * rng.normal(size=80)
    >>> y[:20] += 50.0
    >>> np.round(fit_mm(y, x).params, 1)
    array([1., 2.])
    """
    d = RegressionData(endog, exog)
    const = (np.ptp(d.exog, axis=0) == 0) & (d.exog[0] != 0)
    cols = np.flatnonzero(~const)
    model = RLMDetSMM(
        d.endog,
        d.exog,
        norm=norm,
        efficiency=efficiency,
        breakdown_point=breakdown_point,
        col_indices=cols,
    )
    return from_rlm(d, model.fit(), "mm")


def fit_huber(endog, exog, *, t: float = 1.345) -> RobustRegressionResults:
    """Huber M-estimator (statsmodels ``RLM`` with ``HuberT``); breakdown point 0.

    Parameters
    ----------
    endog : array_like, shape (N,)
    exog : array_like, shape (N, p)
    t : float
        Huber tuning constant.

    Returns
    -------
    RobustRegressionResults

    Examples
    --------
    >>> import numpy as np
    >>> x = np.column_stack([np.ones(5), np.arange(5.0)])
    >>> np.round(fit_huber(x @ [1.0, 2.0], x).params, 6)
    array([1., 2.])
    """
    d = RegressionData(endog, exog)
    return from_rlm(d, RLM(d.endog, d.exog, M=norms.HuberT(t=t)).fit(), "huber")


def fit_robust(
    endog, exog, method: str = "lts", *, random_state=None, **kwargs
) -> RobustRegressionResults:
    """Robust linear regression by name.

    Parameters
    ----------
    endog : array_like, shape (N,)
    exog : array_like, shape (N, p)
    method : {"lts", "lms", "mm", "huber"}
    random_state : None, int or numpy.random.Generator
        For the randomised searches of LTS and LMS (ignored by "mm" and "huber").
    **kwargs
        ``h`` goes to :class:`LTS`; the rest to ``LTS.fit`` / ``LMS.fit`` or to
        :func:`fit_mm` / :func:`fit_huber`.

    Returns
    -------
    RobustRegressionResults

    Examples
    --------
    >>> import numpy as np
    >>> x = np.column_stack([np.ones(9), np.arange(9.0)])
    >>> y = x @ [1.0, 2.0]
    >>> y[0] = 100.0
    >>> np.round(fit_robust(y, x, "lts", random_state=0).params, 6)
    array([1., 2.])
    """
    if method == "lts":
        return LTS(endog, exog, h=kwargs.pop("h", None)).fit(random_state=random_state, **kwargs)
    if method == "lms":
        return LMS(endog, exog).fit(random_state=random_state, **kwargs)
    if method == "mm":
        return fit_mm(endog, exog, **kwargs)
    if method == "huber":
        return fit_huber(endog, exog, **kwargs)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")
