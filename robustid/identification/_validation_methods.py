"""Validation of a :class:`~robustid.identification.results.Model` on new data
(MATLAB's ``sim``, ``predict``, ``compare``, ``resid``): the methods :class:`~robustid.Model`
inherits from :class:`ValidationMethods`, each reading pandas data as
:func:`~robustid.identify` does and calling :mod:`robustid.validation`."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ValidationMethods"]


class ValidationMethods:
    """``simulate``, ``predict``, ``compare`` and ``residuals`` of :class:`~robustid.Model`,
    from its ``structure``, ``params``, ``K``, ``dt``, ``time_unit``, ``u_names`` and
    ``y_name``."""

    def simulate(self, u, *, x0=None) -> np.ndarray:
        """Free-run output for the input ``u`` ``(N,)`` / ``(N, m)``, operating point included.

        ``x0`` (n,) is the initial plant state (zeros by default; see
        :func:`robustid.validation.estimate_initial_state`).
        """
        from .. import validation

        return validation.simulate(self.structure, self.params, u, x0=x0)

    def _data(self, u, y, hold: bool = True, *, start: bool = False):
        """``(u, y)`` of the validation methods as :func:`~robustid.identify` reads them:
        pandas time indexes on their regular grid (gaps: missing samples; an irregular
        index is an error; a sample time other than the model's is warned about), missing
        inputs held at their last value (``hold``); with ``start`` also the time of the
        first sample (:attr:`robustid.data._record.Record.start`)."""
        import warnings

        from ..data._record import as_record, hold_inputs

        rec = as_record(None, u, y)
        if rec.dt is not None and not math.isclose(rec.dt, self.dt, rel_tol=1e-6):
            warnings.warn(
                f"the data are sampled every {rec.dt:g} s, the model every {self.dt:g} s",
                UserWarning,
                stacklevel=3,  # _data, the method: its caller
            )
        v = rec.u.reshape(rec.y.size, -1)
        v = hold_inputs(v) if hold else v
        arrays = (v[:, 0] if v.shape[1] == 1 else v), rec.y
        return (*arrays, rec.start) if start else arrays

    def predict(
        self, u, y, *, horizon: int | None = 1, x0="estimate", offset: str = "estimate"
    ) -> np.ndarray:
        """``horizon``-step-ahead prediction of ``y`` (NaN samples of ``y`` are missing).

        ``x0``: the initial state, least squares by default (like :meth:`compare`), None
        for zeros, or an array ``(n,)``. ``offset``: the operating point, as in
        :meth:`compare` (by default the record's own, fitted with ``x0``).
        """
        from .. import validation

        u, y = self._data(u, y)
        return validation.predict(
            self.structure, self.params, u, y, horizon=horizon, K=self.K, x0=x0, offset=offset
        )

    def compare(self, u, y, *, horizon: int | None = None, offset: str = "estimate",
                plot: bool = False, ax=None):
        """MATLAB's ``compare``: NRMSE fit % on ``(u, y)``, initial state by least squares.

        Returns the :func:`robustid.validation.compare` result (``.fit``, ``.y_hat``,
        ``.c``, ``.plot()``); ``plot=True`` (or an ``ax``) draws it. pandas data with
        a time index are put on their regular grid. Where the input is missing (a gap) the
        data are separate experiments, as MATLAB's merged ``iddata``: each stretch of known
        input gets its own initial state (and operating point), and the fit is taken over
        all of them (``x0`` and ``offset`` of the result are the first stretch's).

        ``offset`` says where the operating point of ``(u, y)`` comes from:

        * ``"estimate"`` (default): raw data of their own experiment. The constant ``c`` of
          ``A(q) y = Σ B_j(q) u_j + c`` is fitted to ``(u, y)`` by least squares with the
          initial state, in place of the model's: it takes up the level of the output
          and, through the DC gain, that of the inputs, as detrending each experiment
          does in MATLAB. Use it for a validation record whose levels differ from the
          estimation data's (a model is judged on its dynamics, not on a level that drifted).
        * ``"model"``: the model's own operating point (its estimated ``c``), for data at
          the levels it was estimated at (the same experiment, a hold-out part of it),
          when the level is part of what is judged.
        * ``"none"``: no operating point (``c = 0``), for data already in deviations
          (mean or trend removed, :func:`robustid.detrend`) and models identified on such.

        Examples
        --------
        >>> import numpy as np
        >>> from robustid import Model, esr, validation
        >>> s = esr.Structure(2, delay=2, offset=True)
        >>> m = Model(s, [-1.5, 0.7, 1.0, 0.5, 0.3])
        >>> u = np.random.default_rng(0).normal(size=200)
        >>> y = validation.simulate(s, m.params, u + 2.0) + 5.0   # other levels of u and y
        >>> res = m.compare(u, y)
        >>> round(res.fit, 6), round(res.c, 6)                # c + A(1) 5 + B(1) 2
        (100.0, 4.3)
        >>> m.compare(u, y, offset="model").fit < 0
        True
        """
        from .. import validation
        from ..validation._compare import _compare, check_scorable, fewest_scored
        from ..validation._model import _check_offset, _Model

        offset = _check_offset(offset)
        u, y, start = self._data(u, y, hold=False, start=True)
        known = np.all(np.isfinite(u.reshape(y.size, -1)), axis=1)
        if known.all():
            res = validation.compare(
                self.structure, self.params, u, y, horizon=horizon, K=self.K, offset=offset,
                dt=self.dt,
            )
            return self._show(res, start, plot, ax)
        edges = np.flatnonzero(np.diff(np.r_[0, known.astype(np.int8), 0]))
        shortest = fewest_scored(self.structure)  # more data than state
        stretches = [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True)
                     if b - a > shortest]
        if not stretches:
            raise ValueError(f"no stretch of more than {shortest} samples with the input known")
        y_hat = np.full(y.size, np.nan)
        parts = []
        for a, b in stretches:
            if np.sum(np.isfinite(y[a:b])) <= shortest:  # its own x0 would fit it alone
                continue
            part = _compare(_Model(self.structure, self.params, u[a:b]),
                            np.where(np.isfinite(y[a:b]), y[a:b], np.nan), horizon, self.K,
                            "estimate", self.dt, offset)
            y_hat[a:b] = part.y_hat
            parts.append(part)
        scored = np.where(np.isfinite(y_hat), y, np.nan)
        check_scorable(self.structure, scored)  # also when every stretch was too short
        res = validation.CompareResult(
            validation.fit_percent(scored, y_hat), y_hat, scored, parts[0].x0,
            parts[0].horizon, self.structure, self.params, self.dt, parts[0].c,
        )
        return self._show(res, start, plot, ax)

    def _show(self, res, start, plot: bool, ax):
        """A compare result on the record's time axis with the output's name, drawn if
        asked (``plot`` or an ``ax``)."""
        from ..data._record import time_axis

        res.time, res.time_label = time_axis(start, res.y.size, self.dt, self.time_unit == "s")
        res.y_name = self.y_name
        if plot or ax is not None:
            res.plot(ax)
        return res

    def residuals(self, u, y, *, outliers=None, max_lag: int = 25, alpha: float = 0.01,
                  offset: str = "estimate"):
        """Residual analysis (MATLAB's ``resid``) of the one-step innovations on ``(u, y)``.

        ``offset``: the operating point, as in :meth:`compare` (by default the record's
        own, fitted with the initial state).
        """
        from .. import validation

        u, y = self._data(u, y)
        res = validation.residuals(
            self.structure, self.params, u, y, K=self.K, outliers=outliers, max_lag=max_lag,
            alpha=alpha, offset=offset,
        )
        res.u_names = self.u_names
        return res
