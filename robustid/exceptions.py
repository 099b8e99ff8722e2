"""The base of robustid's warnings.

Every warning robustid emits derives from :class:`RobustIDWarning`, as statsmodels'
derive from ``ModelWarning`` and scikit-learn's live in ``sklearn.exceptions``: one filter
silences, records or escalates all of them, and each keeps the standard base that says
what kind of message it is (:class:`~robustid.OutlierWarning` a ``UserWarning``,
:class:`~robustid.DivergenceWarning` a ``RuntimeWarning``,
:class:`~robustid.ConvergenceWarning` statsmodels' ``ConvergenceWarning``).
"""

from __future__ import annotations

__all__ = ["RobustIDWarning"]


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
