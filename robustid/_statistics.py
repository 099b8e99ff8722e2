r"""The statistics every robustid result shares, in statsmodels' names and conventions.

:class:`LikelihoodStatistics` derives the information criteria from ``llf`` (the Gaussian
log-likelihood), ``df_model`` (``k``, the free parameters of that likelihood) and ``nobs``
(the samples in it), as :func:`statsmodels.tools.eval_measures.aic` and ``bic`` do:

.. math::

    \mathrm{AIC} = -2\ell + 2k, \qquad \mathrm{BIC} = -2\ell + k \log N_{obs}.

:class:`ParameterStatistics` adds the Wald statistics of ``params`` from ``cov_params()``:
``bse``, ``zvalues`` (``tvalues``), ``pvalues`` and ``conf_int``. :func:`summary` builds
the printable :class:`statsmodels.iolib.summary.Summary` of a result (``print``,
``as_text()``, ``as_html()``, ``as_latex()``).
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats

__all__ = ["LikelihoodStatistics", "ParameterStatistics", "check_alpha", "deprecated_alias",
           "summary"]


def check_alpha(alpha) -> float:
    """A significance level in (0, 1), or a ValueError / TypeError naming ``alpha``."""
    if isinstance(alpha, bool) or not isinstance(alpha, numbers.Real):
        raise TypeError(f"alpha must be a number in (0, 1), got {alpha!r}")
    if not 0.0 < float(alpha) < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    return float(alpha)


def deprecated_alias(new: str, old: str, owner: str) -> property:
    """A read-only property ``old`` that returns attribute ``new`` with a DeprecationWarning
    (the spelling of 0.1, kept for one release: removed in 0.3)."""

    def get(self):
        warnings.warn(
            f"{owner}.{old} is deprecated and will be removed in 0.3: use {owner}.{new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(self, new)

    return property(get, doc=f"Deprecated spelling of :attr:`{new}` (removed in 0.3).")


class LikelihoodStatistics:
    """``aic`` and ``bic`` of a result with ``llf``, ``df_model`` and ``nobs``.

    Examples
    --------
    >>> class Fit(LikelihoodStatistics):
    ...     llf, df_model, nobs = -10.0, 3, 100
    >>> Fit().aic, round(Fit().bic, 3)
    (26.0, 33.816)
    """

    llf: float
    df_model: int
    nobs: int

    @property
    def aic(self) -> float:
        """Akaike's criterion ``−2 llf + 2 df_model``."""
        return -2.0 * float(self.llf) + 2.0 * float(self.df_model)

    @property
    def bic(self) -> float:
        """Schwarz's criterion ``−2 llf + df_model log(nobs)`` (NaN without samples)."""
        if self.nobs < 1:
            return math.nan
        return -2.0 * float(self.llf) + float(self.df_model) * math.log(self.nobs)

    def _criteria_rows(self) -> list[tuple[str, object]]:
        """The right-hand column of a :func:`summary` header: the fit's criteria, in
        statsmodels' labels."""
        return [
            ("Log-Likelihood:", self.llf),
            ("AIC:", self.aic),
            ("BIC:", self.bic),
            ("No. Observations:", self.nobs),
            ("Df Model:", self.df_model),
        ]


class ParameterStatistics(LikelihoodStatistics):
    """Wald statistics of ``params`` (public order) from ``cov_params()``.

    Examples
    --------
    >>> import numpy as np
    >>> class Fit(ParameterStatistics):
    ...     params = np.array([2.0, -1.0])
    ...     def cov_params(self):
    ...         return np.diag([0.25, 1.0])
    >>> Fit().bse.tolist(), Fit().zvalues.tolist(), Fit().conf_int().shape
    ([0.5, 1.0], [4.0, -1.0], (2, 2))
    """

    params: np.ndarray

    def cov_params(self) -> np.ndarray:  # pragma: no cover - each result defines it
        raise NotImplementedError

    @property
    def bse(self) -> np.ndarray:
        """Standard errors ``√diag(cov_params())`` (NaN where not identified)."""
        return np.sqrt(np.clip(np.diag(self.cov_params()), 0.0, None))

    @property
    def zvalues(self) -> np.ndarray:
        """``params / bse``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.params / self.bse

    @property
    def tvalues(self) -> np.ndarray:
        """statsmodels' name of :attr:`zvalues` (the statistics are normal, not Student t)."""
        return self.zvalues

    @property
    def pvalues(self) -> np.ndarray:
        """Two-sided normal p-values of :attr:`zvalues`."""
        return 2.0 * stats.norm.sf(np.abs(self.zvalues))

    def conf_int(self, alpha: float = 0.05) -> np.ndarray:
        """``(k, 2)`` Wald intervals ``params ± z_{1−α/2} bse`` of level ``1 − alpha``."""
        half = stats.norm.ppf(1.0 - check_alpha(alpha) / 2.0) * self.bse
        return np.column_stack([self.params - half, self.params + half])


def _cell(value) -> list[str]:
    """A header value as statsmodels' summary tables hold them (a one-string list)."""
    if isinstance(value, float):
        return [f"{value:.6g}"]
    return [str(value)]


def summary(
    title: str,
    left: Sequence[tuple[str, object]],
    right: Sequence[tuple[str, object]],
    *,
    result: ParameterStatistics | None = None,
    names: Sequence[str] | None = None,
    y_name: str = "y",
    alpha: float = 0.05,
    notes: Sequence[str] = (),
    tables: Sequence = (),
):
    """A statsmodels :class:`~statsmodels.iolib.summary.Summary`: the two-column header
    ``left`` / ``right`` of ``(label, value)`` pairs, the parameter table of ``result``
    (``coef, std err, z, P>|z|`` and the ``1 − alpha`` interval; the coefficients alone
    when ``result.cov_params()`` raises, e.g. without a covariance), ``tables`` and
    ``notes``. Returns a :class:`statsmodels.iolib.summary.Summary`.

    Examples
    --------
    >>> s = summary("fit", [("Order:", 1)], [("AIC:", 2.5)])
    >>> print(s.as_text().splitlines()[2])
    Order:                              1   AIC:                               2.5
    """
    from statsmodels.iolib.summary import Summary, summary_params
    from statsmodels.iolib.table import SimpleTable

    alpha = check_alpha(alpha)
    out = Summary()
    out.add_table_2cols(
        None, title=title, gleft=[(k, _cell(v)) for k, v in left],
        gright=[(k, _cell(v)) for k, v in right], yname=y_name, xname=list(names or ()),
    )
    if result is not None:
        names = list(names)
        try:
            cov = result.cov_params()
        except ValueError:
            cov = None
        if cov is None:
            out.tables.append(SimpleTable(
                [[f"{p:.4f}"] for p in result.params], headers=["coef"], stubs=names,
                txt_fmt={"table_dec_above": "=", "table_dec_below": "="},
            ))
        else:
            out.tables.append(summary_params(
                (result, result.params, result.bse, result.zvalues, result.pvalues,
                 result.conf_int(alpha)),
                yname=y_name, xname=names, alpha=alpha, use_t=False,
            ))
    out.tables.extend(tables)
    if notes:
        out.add_extra_txt(list(notes))
    return out
