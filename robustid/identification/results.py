r"""Identified models: what a system-identification user reads off them.

:class:`Model` is a parameter vector of an :class:`~robustid.model.esr.Structure`
(:ref:`theory-real-plant`) with its sample time, its predictor gain ``K`` and, where known, the
covariance of the parameters: validation on new data (:meth:`~Model.simulate`,
:meth:`~Model.predict`, :meth:`~Model.compare`, :meth:`~Model.residuals`,
:mod:`robustid.validation`), statistics (:meth:`~Model.cov_params`, :attr:`~Model.bse`,
:meth:`~Model.conf_int`, :meth:`~Model.summary`), the frequency response with a confidence band
(:meth:`~Model.frequency_response`, :meth:`~Model.plot_bode`) and a JSON round trip
(:meth:`~Model.to_dict`, :meth:`Model.from_dict`). :class:`~robustid.Identification`, the
result of :func:`~robustid.identify`, is a :class:`Model` with the record of how it was found.

The statistics have statsmodels' names and conventions:
``params``, ``param_names``, ``bse``, ``cov_params()``, ``conf_int()``, ``llf``, ``nobs``,
``df_model``, ``aic``, ``bic`` and a ``summary()`` that returns a statsmodels
:class:`~statsmodels.iolib.summary.Summary`.

The predictor: with ``K = None`` the model predicts like the ARX (equation-error) model
it is, ``x[k+1] = J x[k] + θa y[k] + Σ_j θb_j ũ_j[k] + θc e_1``; with a gain ``K`` (the
maximum-likelihood refinement's innovations form) ``x[k+1] = A x + B ũ + θc e_1 +
K (y[k] - x_n[k])``. The free-run simulation ignores ``K``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._checks import as_real_array, as_square, as_vector, check_order, check_positive
from .._statistics import ParameterStatistics, deprecated_alias, summary
from ..model import esr
from ..model._coefficients import PublicCoefficients
from ..model._identifiability import masked_covariance
from ._frequency import FrequencyMethods, FrequencyResponse
from ._validation_methods import ValidationMethods

__all__ = ["Model", "FrequencyResponse", "MODEL_FORMAT"]

#: ``format`` key of :meth:`Model.to_dict`; :meth:`Model.from_dict` accepts only this one.
MODEL_FORMAT = "robustid.model/1"


def _same_numbers(given, expected) -> bool:
    """Whether the (possibly ragged) nested lists of numbers agree to rounding."""
    if isinstance(expected, list):
        return (isinstance(given, list) and len(given) == len(expected)
                and all(_same_numbers(g, e) for g, e in zip(given, expected, strict=True)))
    try:
        return bool(np.isclose(float(given), float(expected), rtol=1e-9, atol=1e-12))
    except (TypeError, ValueError):
        return False


def _as_variance(value, name: str) -> float:
    """A variance >= 0, or NaN (not estimated)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if float(value) < 0.0 or float(value) == math.inf:
        raise ValueError(f"{name} must be a finite number >= 0 (or NaN), got {value!r}")
    return float(value)


def _as_basis(value, n_theta: int) -> np.ndarray | None:
    """The ``(n_theta, d)`` basis of unidentified directions (None: none)."""
    if value is None:
        return None
    basis = np.array(as_real_array(value, "unidentified"), dtype=float)
    if basis.size == 0:
        return None
    if basis.ndim != 2 or basis.shape[0] != n_theta or not np.all(np.isfinite(basis)):
        raise ValueError(
            f"unidentified must be a finite ({n_theta}, d) basis, got shape {basis.shape}"
        )
    return basis if basis.shape[1] else None


class Model(PublicCoefficients, ParameterStatistics, ValidationMethods, FrequencyMethods):
    """A model of the general structure (:ref:`theory-real-plant`) with its statistics.

    Parameters
    ----------
    structure : esr.Structure
    theta : array_like (n_theta,)
        Parameters in public order ``[a1 … an, b_1 …, …, b_m …, (c)]`` (:attr:`params`).
    dt : float, optional
        Sample time in seconds; None (default): unknown, the model counts samples
        (``dt = 1``, :attr:`time_unit` ``"sample"``).
    K : array_like (n,), optional
        Innovations-form predictor gain (None: the equation-error predictor).
    cov : array_like (n_theta, n_theta), optional
        Covariance of ``theta`` (with ``unidentified``: the pseudo-inverse of the
        information on the identified directions).
    unidentified : array_like (n_theta, d), optional
        Orthonormal basis of the directions of ``theta`` that the data leave unidentified
        (a thin input, :attr:`robustid.MLResult.unidentified`): the parameters they move
        get NaN standard errors, the frequency response a NaN band where it depends on
        them.
    R : float, optional
        Variance of the one-step prediction errors (innovations).
    u_names : sequence of str, optional
        Names of the inputs (``tf.input_labels``, the plots' labels).
    y_name : str
        Name of the output (``tf.output_labels``).
    u0 : array_like (m,), optional
        Input of the operating point (default: zeros).

    Attributes
    ----------
    params : ndarray (n_theta,)
        The parameters (``theta``; the 0.1 spelling ``Model.theta`` is a deprecated alias).
    param_names : list of str
        Their names, in the same order.
    structure : esr.Structure
        The model structure (order, delays, offset) the parameters belong to.
    a, b, offset : ndarray (n,), ndarray, float
        :attr:`params` split. ``b`` has the shape convention of every robustid result
        (:class:`~robustid.MLResult`, :class:`~robustid.robust.offline.InitialGuess`, the
        online estimators): ``(n,)`` for one input, ``(m, n)`` (a row per input) for
        several.
    bse, cov_params(), conf_int(), zvalues, pvalues
        Wald statistics of :attr:`params` (statsmodels' names).
    llf, nobs, df_model, aic, bic
        The fit's log-likelihood, samples, free parameters ``k`` and the criteria
        ``−2 llf + 2 k``, ``−2 llf + k log nobs`` (NaN for a model without a fit).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> m = Model(esr.Structure(1, offset=True), [-0.5, 2.0, 1.0], dt=0.1)
    >>> m.a, m.b, m.c, m.y0
    (array([-0.5]), array([2.]), 1.0, 2.0)
    >>> m.simulate(np.ones(5)).round(3).tolist()
    [0.0, 3.0, 4.5, 5.25, 5.625]
    """

    def __init__(self, structure, theta, dt=None, *, K=None, cov=None, R=None, Q=None,
                 u_names=None, y_name="y", u0=None, unidentified=None):
        if not isinstance(structure, esr.Structure):
            raise TypeError(f"structure must be an esr.Structure, got {type(structure).__name__}")
        self.structure = structure
        self.params = as_vector(theta, structure.n_theta, "theta")
        #: ``"s"`` when :attr:`dt` is a sample time in seconds, ``"sample"`` when it was
        #: not known (``dt = 1``: frequencies in rad/sample, times in samples).
        self.time_unit = "sample" if dt is None else "s"
        self.dt = 1.0 if dt is None else check_positive(dt, "dt")
        self.K = None if K is None else as_vector(K, structure.order, "K")
        self.cov = None if cov is None else as_square(cov, structure.n_theta, "cov")
        self.unidentified = _as_basis(unidentified, structure.n_theta)
        self.R = None if R is None else _as_variance(R, "R")
        self.Q = Q
        m = structure.dim_u
        if isinstance(u_names, str):
            u_names = (u_names,)
        self.u_names = tuple(u_names) if u_names is not None else (
            ("u",) if m == 1 else tuple(f"u{j + 1}" for j in range(m))
        )
        if len(self.u_names) != m:
            raise ValueError(f"u_names must name the {m} inputs, got {list(self.u_names)}")
        if not isinstance(y_name, str):
            raise TypeError(f"y_name must be a str (the output's name), got {y_name!r}")
        self.y_name = y_name
        self.u0 = np.zeros(m) if u0 is None else as_vector(u0, m, "u0")

    # ----------------------------------------------------------------- parameters
    @property
    def order(self) -> int:
        return self.structure.order

    @property
    def dim_u(self) -> int:
        return self.structure.dim_u

    @property
    def delay(self) -> tuple[int, ...]:
        return self.structure.delay

    offset = deprecated_alias("c", "offset", "Model")

    @property
    def y0(self) -> float:
        """Output of the operating point: ``A(1) y0 = Σ_j B_j(1) u0_j + c`` (``B_j(1)``
        with its ``b0_j``)."""
        a, b, c = self._split()
        A1 = 1.0 + float(np.sum(a))
        gains = b.sum(axis=1) + self.b0
        return (float(gains @ self.u0) + c) / A1 if A1 != 0.0 else math.nan

    @property
    def tf(self):
        """The plant as a ``control.TransferFunction`` (1×m, delays as poles at 0, proper
        for a direct feedthrough), its ``input_labels`` / ``output_labels`` the names of
        the inputs and the output."""
        tf = super().tf
        tf.input_labels, tf.output_labels = list(self.u_names), [self.y_name]
        return tf

    # --------------------------------------------------------------- statistics
    #: The model's fit statistics: a model built by hand or read with :meth:`from_dict` has
    #: no likelihood (``llf`` NaN, ``nobs`` 0); :class:`~robustid.Identification` has the
    #: refinement's.
    llf = math.nan
    nobs = 0

    @property
    def param_names(self) -> list[str]:
        """Names of :attr:`params`: ``a1 … an``, ``b1 …`` per input (``b1_2`` … for input
        2 of several), ``c`` (:meth:`robustid.model.esr.Structure.names`)."""
        return self.structure.names()

    @property
    def df_model(self) -> int:
        """``k`` of :attr:`aic` / :attr:`bic`: the free parameters of the likelihood
        (here :attr:`params`; :class:`~robustid.Identification` adds the noise model's)."""
        return self.structure.n_theta

    theta = deprecated_alias("params", "theta", "Model")

    def cov_params(self, mask: bool = True) -> np.ndarray:
        """Covariance of :attr:`params` (observed information of the refinement); with
        ``mask``, NaN in the rows and columns of the parameters that the
        :attr:`unidentified` directions move.

        Raises
        ------
        ValueError
            When the model carries no covariance (e.g. ``refine=None``).
        """
        if self.cov is None:
            raise ValueError(
                "this model has no parameter covariance (identify with refine='ml')"
            )
        return masked_covariance(self.cov, self.unidentified) if mask else self.cov

    # ------------------------------------------------------------------ records
    def to_dict(self) -> dict:
        """Everything that rebuilds the model, JSON-serialisable (:meth:`from_dict`)."""
        a, b, c = self._split()
        tf = self.tf
        return {
            "format": MODEL_FORMAT,
            "order": self.order,
            "dim_u": self.dim_u,
            "delay": list(self.delay),
            "offset": bool(self.structure.offset),
            "dt": self.dt,
            "time_unit": self.time_unit,
            "theta": self.params.tolist(),
            "names": self.structure.names(),
            "num": [np.asarray(tf.num[0][j], float).tolist() for j in range(self.dim_u)],
            "den": [np.asarray(tf.den[0][j], float).tolist() for j in range(self.dim_u)],
            "a": a.tolist(),
            "b": b.tolist(),
            "b0": self.b0.tolist(),
            "c": float(c),
            "y0": self.y0,
            "u0": self.u0.tolist(),
            "K": None if self.K is None else self.K.tolist(),
            "R": self.R,
            "cov": None if self.cov is None else self.cov.tolist(),
            "unidentified": None if self.unidentified is None else self.unidentified.tolist(),
            "u_names": list(self.u_names),
            "y_name": self.y_name,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Model:
        """Rebuild a model from :meth:`to_dict` (a model JSON of another format is refused).

        Returns a :class:`Model`, also for the JSON of an identify result (without its
        statistics; :meth:`robustid.Identification.from_dict` restores those). Every entry
        is checked, and the derived ones (``a``, ``b``, ``b0``, ``c``, ``num``, ``den``) must
        agree with ``theta``. Files written by 0.1 (every delay >= 1, no ``b0``) read
        unchanged (the format is still ``robustid.model/1``; keys added since are optional).

        Examples
        --------
        >>> from robustid import esr
        >>> m = Model(esr.Structure(2, delay=3), [-1.2, 0.5, 1.0, 0.4], dt=0.08)
        >>> Model.from_dict(m.to_dict()).tf.den[0][0].tolist()
        [1.0, -1.2, 0.5, 0.0, 0.0]
        """
        if not isinstance(d, dict):
            raise TypeError(f"expected a dict (a model JSON), got {type(d).__name__}")
        if d.get("format") != MODEL_FORMAT:
            raise ValueError(
                f"not a robustid model of format {MODEL_FORMAT!r} (got format "
                f"{d.get('format')!r}); re-identify the model with this version"
            )
        missing = [k for k in ("order", "dim_u", "delay", "offset", "theta", "dt") if k not in d]
        if missing:
            raise ValueError(f"the model JSON lacks the key {missing[0]!r}")
        if not isinstance(d["offset"], bool):
            raise ValueError(
                f"the model JSON's 'offset' must be true or false, got {d['offset']!r}"
            )
        unit = d.get("time_unit", "s")  # files written before it had dt in seconds
        if unit not in ("s", "sample"):
            raise ValueError(f"the model JSON's 'time_unit' must be 's' or 'sample', got {unit!r}")
        try:
            structure = esr.Structure(
                check_order(d["order"]), check_order(d["dim_u"], "dim_u"), d["delay"],
                d["offset"],
            )
            model = Model(
                structure, d["theta"], d["dt"], K=d.get("K"), cov=d.get("cov"), R=d.get("R"),
                u_names=d.get("u_names"), y_name=d.get("y_name", "y"), u0=d.get("u0"),
                unidentified=d.get("unidentified"),
            )
        except (TypeError, ValueError) as e:
            raise ValueError(f"the model JSON does not describe a model: {e}") from None
        if unit == "sample":
            if model.dt != 1.0:
                raise ValueError(
                    f"the model JSON's 'time_unit' 'sample' needs dt 1, got {d['dt']!r}"
                )
            model.time_unit = unit
        model._check_derived(d)
        return model

    def _check_derived(self, d: dict) -> None:
        """The derived entries of a model JSON (``a``, ``b``, ``c``, ``num``, ``den``) must
        agree with its ``theta`` (which alone rebuilds the model): one edited by hand
        would otherwise be ignored without a word."""
        mine = self.to_dict()
        for key in ("a", "b", "b0", "c", "num", "den"):
            if key not in d:
                continue
            ok = _same_numbers(d[key], mine[key])
            if not ok:
                raise ValueError(
                    f"the model JSON's {key!r} disagrees with its 'theta' (edited by hand?): "
                    "'theta' is what rebuilds the model"
                )

    def summary(self, alpha: float = 0.05):
        """The statsmodels-style summary: the model and its fit, then per parameter the
        coefficient, std err, z, P>|z| and the ``1 − alpha`` Wald interval.

        Returns
        -------
        statsmodels.iolib.summary.Summary
            Prints as text (``print(model.summary())``, ``as_text()``), renders in a
            notebook, ``as_html()``, ``as_latex()``; ``tables`` holds its
            :class:`~statsmodels.iolib.table.SimpleTable` s.

        Examples
        --------
        >>> import numpy as np
        >>> from robustid import esr
        >>> m = Model(esr.Structure(1), [-0.5, 2.0], cov=np.diag([1e-4, 4e-4]))
        >>> print(m.summary().tables[1])
        ==============================================================================
                         coef    std err          z      P>|z|      [0.025      0.975]
        ------------------------------------------------------------------------------
        a1            -0.5000      0.010    -50.000      0.000      -0.520      -0.480
        b1             2.0000      0.020    100.000      0.000       1.961       2.039
        ==============================================================================
        """
        left, right, notes = self._summary_parts()
        return summary(
            self._summary_title, left, right, result=self, names=self.param_names,
            y_name=self.y_name, alpha=alpha, notes=notes,
        )

    _summary_title = "robustid model"
    #: What :attr:`cov` is: the inverse of the observed information (statsmodels' "oim").
    _cov_type = "oim"

    def _summary_parts(self) -> tuple[list, list, list[str]]:
        """The summary's left and right header columns of ``(label, value)`` and its notes."""
        left = [
            ("Dep. Variable:", self.y_name),
            ("Inputs:", ", ".join(self.u_names)),
            ("Order:", self.order),
            ("Delay (nk):", list(self.delay)),
            ("Offset:", self.structure.offset),
            ("Sample time:", f"{self.dt:g} {self.time_unit}"),
        ]
        right = self._criteria_rows() + [
            ("Covariance Type:", "none" if self.cov is None else self._cov_type),
        ]
        notes = []
        if self.unidentified is not None:
            notes.append(f"{self.unidentified.shape[1]} directions of params are not "
                         "identified by the input (thin excitation): NaN std err")
        if self.K is not None:
            notes.append("Predictor gain K: " + ", ".join(f"{k:.4g}" for k in self.K))
        if self.R is not None:
            notes.append(f"{self._noise_label()}: {self.R:.4g}")
        return left, right, notes

    def _noise_label(self) -> str:
        return "Innovation variance R"

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(order={self.order}, dim_u={self.dim_u}, "
            f"delay={list(self.delay)}, offset={self.structure.offset}, "
            f"params={np.round(self.params, 4).tolist()})"
        )
