"""The result of :func:`~robustid.identify`: :class:`Identification`, a
:class:`~robustid.identification.results.Model` with the record of how it was found (the
stages' flags, histories and statistics, its JSON and its figures)."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from .._checks import check_order
from .._statistics import deprecated_alias
from ..model import esr
from ._frequency import new_figure
from .results import Model

__all__ = ["Identification"]


class Identification(Model):
    """Result of :func:`identify`: the model, its fit statistics and the record of how it
    was found.

    A :class:`~robustid.identification.results.Model` (``tf``, ``params``, ``param_names``, ``a``,
    ``b``, ``offset``, ``y0``, ``simulate``, ``predict``, ``compare``, ``residuals``,
    ``cov_params``, ``bse``, ``conf_int``, ``frequency_response``, ``plot_bode``,
    ``summary``, ``to_dict``) plus the statistics of the fit and its stages.

    Attributes
    ----------
    params, param_names, bse : ndarray (k,), list of str (k,), ndarray (k,)
        The final parameters (public order), their names and standard errors (the
        refinement's; ``refine=None``: of the final least-squares pass); ``conf_int()`` is
        ``(k, 2)``, ``cov_params()`` ``(k, k)``, ``k = structure.n_theta``.
    structure : robustid.model.esr.Structure
        The model structure (order, delays, offset) of every parameter vector here.
    start : InitialGuess or None
        The offline start (:func:`~robustid.robust.offline.initial_guess`; None with
        ``init=None``); its ``theta`` is in the same public order as :attr:`params`.
    ml : MLResult or None
        The maximum-likelihood refinement (None with ``refine=None``): its ``params``
        are :attr:`params`, its ``llf``, ``aic``, ``bic``, ``nobs``, ``df_model`` those
        below.
    llf : float
        Gaussian log-likelihood of the refinement (NaN with ``refine=None``).
    nobs : int
        Samples in that likelihood (neither missing nor flagged, nor before the longest
        input delay; ``refine=None``: neither missing nor flagged).
    df_model : int
        ``k`` of the criteria: the likelihood's free parameters (``params``, the noise
        model's ``K`` and ``R`` or ``R`` alone; ``ml.n_params``); ``refine=None``:
        ``n_theta``.
    aic, bic : float
        ``−2 llf + 2 df_model`` and ``−2 llf + df_model log(nobs)`` (statsmodels'
        convention, :func:`statsmodels.tools.eval_measures.aic`).
    theta_history : ndarray, shape (N, n_theta)
        Parameters (public order) after each sample of the robust pass (``refine=None``:
        of the final least-squares pass); :meth:`plot_convergence` draws them.
    weights : ndarray, shape (N,)
        Weights ``w_k`` of that pass (0 for missing samples).
    outliers : ndarray of bool, shape (N,)
        Samples flagged as outliers; missing samples are not flagged.
    missing : ndarray of bool, shape (N,)
        Samples missing in the data (NaN in an input or the output).
    filter : RobustPLID
        The robust pass's filter after the last sample (``refine=None``: the final pass's).
    converged : bool
        False when the refinement did not converge (the robust PLID's estimate is kept).
    divergence_events : dict of str to list of (int, str)
        Re-initialisations of each pass (``"robust"``, ``"final"``).
    psi, init, refine : str or None
        The settings used.

    Notes
    -----
    The 0.1 spellings ``theta`` (:attr:`params`), ``loglike`` (:attr:`llf`) and
    ``initial`` (:attr:`start`) still work, with a DeprecationWarning, until 0.3.
    :meth:`from_dict` returns an :class:`Identification` restored from its JSON: the
    model, its statistics and flags; what the JSON does not hold (the passes' histories,
    the filter, the start, the refinement's innovations, the estimation data) is None and
    the figures that need them raise a ValueError.

    Examples
    --------
    >>> import json
    >>> from robustid import identify
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 1500, epsilon=0.1, magnitude=1000.0, random_state=0)
    >>> result = identify(data.u, data.z, 3, offset=False, random_state=0)
    >>> result.theta_history.shape, bool(result.outliers[data.outliers].mean() > 0.9)
    ((1500, 6), True)
    >>> result.param_names, result.bse.shape, result.conf_int().shape
    (['a1', 'a2', 'a3', 'b1', 'b2', 'b3'], (6,), (6, 2))
    >>> result.ml.noise, result.df_model        # 6 of params, R of the state-noise form
    ('state', 7)
    >>> bool(result.aic == -2 * result.llf + 2 * result.df_model)
    True
    >>> d = json.loads(json.dumps(result.to_dict()))
    >>> d["dt"], len(d["den"][0]), len(d["num"][0])
    (1.0, 4, 3)
    >>> back = Identification.from_dict(d)
    >>> type(back).__name__, back.bic == result.bic, back.ml is None
    ('Identification', True, True)
    """

    def __init__(self, model_args, *, history, outliers, missing, initial, plid, ml, events,
                 psi, init, refine, Q, data):
        super().__init__(*model_args[:3], **model_args[3])
        self._data_est = data  # (u (N, m), y (N,), start): the estimation record
        self.theta_history = history.theta
        self.weights = history.weight
        self.outliers = outliers
        self.missing = missing
        self.start = initial
        self.filter = plid
        self.ml = ml
        self.converged = True if ml is None else bool(ml.converged)
        self.divergence_events = events
        self.psi, self.init, self.refine = psi, init, refine
        self.Q = Q
        if ml is None:
            self.llf, self._df_model = math.nan, self.structure.n_theta
            self.nobs = int(np.sum(~(outliers | missing)))
        else:
            self.llf, self._df_model, self.nobs = float(ml.llf), int(ml.n_params), int(ml.nobs)

    @property
    def df_model(self) -> int:
        """``k`` of :attr:`aic` / :attr:`bic` (see the class docstring)."""
        return self._df_model

    loglike = deprecated_alias("llf", "loglike", "Identification")
    initial = deprecated_alias("start", "initial", "Identification")

    _summary_title = "robustid identification"
    #: The ``initial`` entry of the JSON a result was read from (written back by to_dict).
    _saved_start = None

    def _summary_parts(self) -> tuple[list, list, list[str]]:
        left, right, notes = super()._summary_parts()
        form = "none"
        if self.ml is not None:
            form = self.ml.noise
            if form == "state":
                form = "output error" if not np.any(np.atleast_1d(self.ml.Q)) else "state noise"
        left += [("Psi / init:", f"{self.psi} / {self.init}"), ("Noise model:", form)]
        right += [("Flagged / missing:", f"{int(self.outliers.sum())} / {self._n_missing}"),
                  ("Converged:", self.converged)]
        if self.refine is None:
            notes.insert(0, "No refinement (refine=None): no log-likelihood, AIC or BIC")
        elif not self.converged:
            notes.insert(0, "The refinement did NOT converge: the robust PLID's estimate "
                            "is kept")
        return left, right, notes

    @property
    def _n_missing(self) -> int:
        return int(self.missing.sum()) if self.missing is not None else self._missing_count

    @property
    def _cov_type(self) -> str:
        return "PLID P R" if self.refine is None else "oim"

    def _noise_label(self) -> str:
        if self.refine is None:
            return "Measurement-noise variance R of the robust PLID"
        return super()._noise_label()

    def to_dict(self) -> dict:
        """:meth:`Model.to_dict <robustid.identification.results.Model.to_dict>` plus the record
        (:meth:`from_dict` restores an :class:`Identification` from it).

        Examples
        --------
        >>> import json
        >>> from robustid import identify
        >>> from robustid.data.simulation import simulate, thesis_plant
        >>> data = simulate(thesis_plant(), 500, random_state=0)
        >>> d = identify(data.u, data.z, 3, random_state=0).to_dict()
        >>> {"num", "den", "dt", "offset", "cov"} <= set(d), len(d["den"][0]), d["dt"]
        (True, 4, 1.0)
        >>> _ = json.dumps(d)
        """
        d = super().to_dict()
        ini = self.start
        fitted = self.refine is not None
        d.update(
            {
                "Q": None if self.Q is None else float(np.mean(self.Q)),
                "psi": self.psi,
                "init": self.init,
                "refine": self.refine,
                "converged": self.converged,
                "loglike": self.llf if fitted else None,
                "aic": self.aic if fitted else None,
                "bic": self.bic if fitted else None,
                "df_model": self.df_model,
                "n_samples": int(self.outliers.size),
                "n_used": self.nobs,
                "n_missing": self._n_missing,
                "n_outliers": int(self.outliers.sum()),
                "outlier_indices": np.flatnonzero(self.outliers).tolist(),
                "missing_indices": None if self.missing is None
                else np.flatnonzero(self.missing).tolist(),
                "initial": self._saved_start
                if ini is None
                else {"method": ini.method, "theta": ini.theta.tolist(), "R": float(ini.R),
                      "fallbacks": [asdict(f) for f in ini.fallbacks]},
            }
        )
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Identification:
        """An :class:`Identification` from :meth:`to_dict` (also of 0.1 files).

        The model is read as :meth:`Model.from_dict
        <robustid.identification.results.Model.from_dict>`
        does (every entry checked); the statistics (``llf``, ``aic``, ``bic``, ``nobs``,
        ``df_model``), the flags and the settings come back too. What the JSON does not
        hold is None: ``theta_history``, ``weights``, ``filter``, ``start``, ``ml``
        (and ``missing`` for a 0.1 file, which kept only their count); :meth:`plot` and
        :meth:`plot_convergence` then raise a ValueError. A JSON of a plain model (no
        record) is refused: read it with ``Model.from_dict``.

        Examples
        --------
        >>> from robustid import identify
        >>> from robustid.data.simulation import simulate, thesis_plant
        >>> data = simulate(thesis_plant(), 500, random_state=0)
        >>> result = identify(data.u, data.z, 3, random_state=0)
        >>> back = Identification.from_dict(result.to_dict())
        >>> bool(back.llf == result.llf), back.nobs == result.nobs, str(back.summary()) != ""
        (True, True, True)
        """
        model = Model.from_dict(d)
        needed = [k for k in ("n_samples", "outlier_indices", "refine", "psi", "init")
                  if k not in d]
        if needed:
            raise ValueError(
                f"the model JSON lacks the key {needed[0]!r} of an identify result: read a "
                "plain model with Model.from_dict"
            )
        try:
            n = check_order(d["n_samples"], "n_samples")
            outliers = cls._mask_of(d["outlier_indices"], n, "outlier_indices")
            missing = (None if d.get("missing_indices") is None
                       else cls._mask_of(d["missing_indices"], n, "missing_indices"))
        except (TypeError, ValueError) as e:
            raise ValueError(f"the model JSON does not describe an identify result: {e}") from None
        self = cls.__new__(cls)
        self.__dict__.update(model.__dict__)
        self._data_est = None
        self.theta_history = self.weights = self.filter = self.start = self.ml = None
        self.outliers, self.missing = outliers, missing
        self._missing_count = int(d.get("n_missing", 0))
        self._saved_start = d.get("initial")
        self.converged = bool(d.get("converged", True))
        self.divergence_events = {}
        self.psi, self.init, self.refine = d["psi"], d["init"], d["refine"]
        self.Q = d.get("Q")
        llf = d.get("loglike")
        self.llf = math.nan if llf is None else float(llf)
        self.nobs = int(d.get("n_used", int(np.sum(~outliers))))
        df_model = d.get("df_model")
        if df_model is None:  # 0.1 files: k from their AIC, -2 llf + 2 k
            aic = d.get("aic")
            df_model = (self.structure.n_theta if aic is None or llf is None
                        else round(0.5 * float(aic) + float(llf)))
        self._df_model = int(df_model)
        return self

    @staticmethod
    def _mask_of(indices, n: int, name: str) -> np.ndarray:
        """The ``(n,)`` boolean mask of a JSON's list of sample ``indices`` (checked)."""
        idx = np.asarray(indices)
        if idx.ndim != 1 or (idx.size and (idx.dtype.kind not in "iu" or idx.min() < 0
                                           or idx.max() >= n)):
            raise ValueError(
                f"{name} must be a list of sample indices in [0, {n}), got {indices!r}"
            )
        mask = np.zeros(n, bool)
        mask[idx.astype(int)] = True
        return mask

    def _record(self, what: str):
        """The estimation record, or a ValueError for a result read from its JSON."""
        if self._data_est is None:
            raise ValueError(
                f"{what} needs the estimation record, which a result read with from_dict "
                "does not hold: re-run identify"
            )
        return self._data_est

    def _fit_weights(self) -> np.ndarray:
        """Weight ``(N,)`` of each sample in the final fit: 0 where flagged, NaN where
        missing or unused (the first ``max(nk) − 1`` samples of the refinement), else the
        Huber weight ``min(1, c / |ν_k / √S_k|)`` of the refinement's normalised
        innovations (``refine=None``: the weights of the final least-squares pass)."""
        if self.ml is None:
            w = self.weights.copy()
        else:
            r = np.abs(self.ml.innovations) / np.sqrt(self.ml.innovation_variance)
            c = self.ml.huber
            w = np.where(np.isfinite(r), 1.0, np.nan)
            if c is not None:
                w = np.minimum(w, c / np.maximum(r, 1e-300))
        w[self.outliers] = 0.0
        w[self.missing] = np.nan
        return w

    def _time(self):
        """The estimation record's time axis and its label
        (:func:`robustid.data._record.time_axis`)."""
        from ..data._record import time_axis

        start = self._record("the figure")[2]
        return time_axis(start, self.outliers.size, self.dt, self.time_unit == "s")

    def _weights_panel(self, ax, weights, xlabel: str) -> None:
        """``weights`` (N,) on the record's time axis, the flagged samples marked at 0."""
        t = self._time()[0]
        bad = np.flatnonzero(self.outliers)
        ax.plot(t, weights, lw=0.6, color="0.3", label="weight")
        ax.plot(t[bad], np.zeros(bad.size), "|", color="C3", ms=8, label="flagged")
        ax.set_ylim(-0.1, 1.1)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("weight")

    def plot(self, *, fig=None):
        """Figure of the final model on its estimation data.

        Three panels on the record's time axis: the measured output with the samples
        flagged as outliers (those beyond the axis drawn at its edge) and the model's
        free-run simulation with its fit (:meth:`~robustid.identification.results.Model.compare` on
        the samples used); the inputs; the weight of each sample in the final fit (0 where
        flagged; else the Huber weight of the refinement's normalised innovations, or,
        with ``refine=None``, the final pass's weight). The counts in the last panel's
        title are those of :meth:`summary`. The robust pass's parameter convergence is
        :meth:`plot_convergence`.

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Draw into it (three axes); default a new pyplot-managed figure
            (``plt.show()`` shows it).

        Returns
        -------
        matplotlib.figure.Figure
            The figure drawn on.
        """
        u, y, _ = self._record("plot()")
        fig = new_figure(fig, (9, 7))
        ax_y, ax_u, ax_w = fig.subplots(3, 1, sharex=True, height_ratios=(3, 1.5, 1.2))
        t, xlabel = self._time()
        used = ~(self.outliers | self.missing)
        # the fit on the estimation record, at the operating point estimated from it
        res = Model.compare(self, u[:, 0] if self.dim_u == 1 else u, np.where(used, y, np.nan),
                            offset="model")
        ax_y.plot(t, np.where(self.outliers, np.nan, y), color="0.45", lw=0.9,
                  label=f"measured {self.y_name}")
        ax_y.plot(t, res.y_hat, color="C0", lw=1.2, label=f"simulated: fit {res.fit:.1f} %")
        shown = np.concatenate([y[used], res.y_hat[np.isfinite(res.y_hat)]])
        lo, hi = np.min(shown), np.max(shown)
        pad = 0.05 * (hi - lo) if hi > lo else 1.0
        lo, hi = lo - pad, hi + pad
        bad = np.flatnonzero(self.outliers)
        ax_y.plot(t[bad], np.clip(y[bad], lo, hi), "x", color="C3", ms=5,
                  label=f"flagged ({bad.size})")
        ax_y.set_ylim(lo, hi)
        ax_y.set_ylabel(self.y_name)
        ax_y.set_title(f"final model on the estimation data: order {self.order}, delay "
                       f"{list(self.delay)}, offset {self.structure.offset}")
        for j, name in enumerate(self.u_names):
            ax_u.plot(t, u[:, j], lw=1.0, drawstyle="steps-post", label=name)
        ax_u.set_ylabel("input")
        self._weights_panel(ax_w, self._fit_weights(), xlabel)
        how = "least-squares pass" if self.ml is None else "maximum likelihood"
        ax_w.set_title(f"{how}: {self.nobs} samples used, {bad.size} flagged (weight 0), "
                       f"{int(self.missing.sum())} missing", fontsize="medium")
        for ax in (ax_y, ax_u, ax_w):
            ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
        return fig

    def plot_convergence(self, truth=None, *, fig=None):
        """Figure of the recursive pass: its parameters sample by sample (true values
        dashed), its weights, and the samples flagged in the end.

        The pass is the robust pass (:class:`~robustid.RobustPLID`, ``psi``), or with
        ``refine=None`` the final least-squares pass (:attr:`theta_history`,
        :attr:`weights`). :meth:`plot` shows the final model.

        Parameters
        ----------
        truth : array_like (n_theta,) or control.TransferFunction, optional
            True parameters (public order).
        fig : matplotlib.figure.Figure, optional
            The figure to draw the parameters and the weights into (default: a new
            pyplot-managed one).

        Returns
        -------
        matplotlib.figure.Figure
            ``fig``, or the new figure.
        """
        t, xlabel = self._time()
        fig = new_figure(fig, (9, 6))
        ax_theta, ax_w = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
        names = self.structure.names()
        true = None
        if truth is not None:
            true = (
                np.concatenate(esr.ab_from_tf(truth, self.order))
                if hasattr(truth, "den")
                else np.asarray(truth, float)
            )
        for j, name in enumerate(names):
            (line,) = ax_theta.plot(t, self.theta_history[:, j], lw=1, label=name)
            if true is not None and j < true.size:
                ax_theta.axhline(true[j], color=line.get_color(), ls="--", lw=0.8)
        ax_theta.set_ylabel("parameter")
        which = "least-squares pass (refine=None)" if self.ml is None else "robust pass"
        ax_theta.set_title(
            f"{which}: parameters" + (" (dashed: true)" if true is not None else "")
        )
        self._weights_panel(ax_w, self.weights, xlabel)
        for ax in (ax_theta, ax_w):
            ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0),
                      ncol=1 + len(names) // 13)
        return fig
