"""The base of robustid's warnings.

Every warning robustid emits derives from :class:`RobustIDWarning`, as statsmodels'
derive from ``ModelWarning`` and scikit-learn's live in ``sklearn.exceptions``: one filter
silences, records or escalates all of them, and each keeps the standard base that says
what kind of message it is (:class:`~robustid.OutlierWarning` a ``UserWarning``,
:class:`~robustid.DivergenceWarning` a ``RuntimeWarning``,
:class:`~robustid.ConvergenceWarning` statsmodels' ``ConvergenceWarning``).
"""

from __future__ import annotations

__all__ = ["RobustIDWarning", "NoFitWarning"]


class RobustIDWarning(Warning):
    """Base class of every warning robustid emits.

    Examples
    --------
    >>> import warnings
    >>> from robustid import OutlierWarning, RobustIDWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", RobustIDWarning)  # every robustid warning
    ...     issubclass(OutlierWarning, RobustIDWarning)
    True
    """


class NoFitWarning(RobustIDWarning, UserWarning):
    """No structure fits the record: the model's free-run fit on its own estimation data
    is below 0 %.

    The fit is MATLAB's NRMSE fit, ``100 (1 - ||y - ŷ|| / ||y - mean(y)||)``, of the
    free-run simulation ``ŷ`` (initial state by least squares) on the estimation record,
    the samples flagged as outliers left out: below 0 the model explains the output worse
    than its mean does (an output unrelated to the input, a strongly nonlinear plant, the
    wrong columns). :func:`robustid.identify` warns when its model fits below 0;
    :func:`robustid.select_structure` when every candidate does.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> import robustid
    >>> rng = np.random.default_rng(0)
    >>> u, y = rng.normal(size=600), rng.normal(size=600)   # y unrelated to u
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = robustid.identify(u, y, 2, random_state=0)
    >>> any(issubclass(w.category, NoFitWarning) for w in caught)
    True
    """
