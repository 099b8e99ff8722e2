"""The state-space result: :class:`StateSpaceModel` (innovations form, several outputs)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._checks import as_real_array
from .._statistics import LikelihoodStatistics, deprecated_alias, summary
from ..validation import fit_percent
from ._predictor import Patterns, free_run, innovations, observability
from ._structure import as_delay

__all__ = ["SSCompareResult", "StateSpaceModel", "as_io"]


def as_io(u, y, m: int | None = None, p: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``u`` and ``y`` (arrays, Series or DataFrames) as float arrays (N, m) and (N, p).

    A ValueError names the argument and the shapes when they do not match (each other, or
    the model's ``m`` inputs and ``p`` outputs); ``u`` must be finite, ``y`` may hold NaN
    (missing entries).
    """
    index = [obj.index for obj in (u, y) if hasattr(obj, "index") and hasattr(obj, "iloc")]
    if len(index) == 2 and not index[0].equals(index[1]):
        raise ValueError("u and y are pandas objects with different indexes: align them first")
    arrays = []
    for value, name, width in ((u, "u", m), (y, "y", p)):
        a = as_real_array(value, name, "a numeric array of shape (N,) or (N, d)")
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(f"{name} must have shape (N,) or (N, d), got {a.shape}")
        if width is not None and a.shape[1] != width:
            raise ValueError(f"{name} must have {width} column(s) for this model, got {a.shape}")
        arrays.append(a)
    u_arr, y_arr = arrays
    if u_arr.shape[0] != y_arr.shape[0]:
        raise ValueError(
            f"u and y must have the same number of samples, got u {u_arr.shape} and "
            f"y {y_arr.shape}"
        )
    if not np.all(np.isfinite(u_arr)):
        raise ValueError("u must be finite (no NaN or inf)")
    if np.any(np.isinf(y_arr)):
        raise ValueError("y must be finite or NaN (missing), got inf")
    return u_arr, y_arr


class SSCompareResult(NamedTuple):
    """What :meth:`StateSpaceModel.compare` returns.

    Attributes
    ----------
    fit : ndarray, shape (p,)
        MATLAB's NRMSE fit per output (:func:`robustid.validation.fit_percent`), percent.
    y_hat : ndarray, shape (N, p)
        The model's free-run output.
    x0 : ndarray, shape (n,)
        The least-squares initial state.
    """

    fit: np.ndarray
    y_hat: np.ndarray
    x0: np.ndarray


SSCompareResult.fit.__doc__ = "MATLAB's NRMSE fit per output, percent, shape (p,)."
SSCompareResult.y_hat.__doc__ = "The model's free-run output, shape (N, p)."
SSCompareResult.x0.__doc__ = "The least-squares initial state, shape (n,)."


class StateSpaceModel(LikelihoodStatistics):
    r"""A linear plant in innovations form with an operating point, several outputs.

    .. math::

        x[k+1] &= A x[k] + B (u[k] - u_0) + K e[k] \\
        y[k]   &= C x[k] + D (u[k] - u_0) + y_0 + e[k], \qquad \operatorname{cov} e = Λ

    with input ``j`` delayed by ``max(nk_j − 1, 0)`` samples before it enters (MATLAB's
    ``InputDelay``); ``nk_j = 0`` allows a direct feedthrough (column ``j`` of ``D``),
    ``nk_j >= 1`` means ``D[:, j] = 0`` in an estimate.

    Parameters
    ----------
    A, B, C, D, K, Lam : array_like
        Shapes (n, n), (n, m), (p, n), (p, m), (n, p), (p, p).
    u0, y0 : array_like, shapes (m,), (p,)
        Operating point.
    dt : float
        Sample time.
    flags : ndarray of bool, shape (N, p), optional
        Output entries of the estimation record treated as outliers (missing).
    residuals : ndarray, shape (N, p), optional
        Innovations on the estimation record (also at flagged entries).
    loglike : float, optional
        Gaussian log-likelihood of the unflagged entries.
    nobs : int, optional
        Samples of the estimation record with at least one unflagged entry.
    stage : str
        ``"subspace"`` (the start) or ``"ml"`` (refined).
    x0 : array_like (n,), optional
        Initial state on the estimation record (default zeros).
    delay : int or array_like of int (m,)
        ``nk`` per input (default 0; see above).

    Attributes
    ----------
    cov : ndarray (n² + n m + p n + p m, same) or None
        Covariance of ``[vec A, vec B, vec C, vec D]`` after the refinement (singular: a
        change of state basis is not identified), None for a subspace start.
    converged : bool
        False when the refinement's last round stopped at its evaluation cap before its
        criterion settled (:func:`~robustid.subspace.refine_ss`); True for a start.
    message : str
        What the refinement reports when it did not converge (the text of the
        :class:`~robustid.ConvergenceWarning` that :func:`~robustid.subspace.identify_ss`
        emits); empty otherwise.
    n_params : int
        Free parameters: ``n (m + 2p) + p m`` (``A, B, C, K, D`` up to a change of state
        basis), ``p`` operating-point outputs and ``p (p + 1) / 2`` of ``Λ``.
    llf, nobs, df_model, aic, bic : float, int, int, float, float
        The Gaussian log-likelihood (``loglike``), its samples, ``k = n_params`` and the
        criteria ``−2 llf + 2 k``, ``−2 llf + k log nobs`` (the names of the other
        robustid results and of statsmodels; ``loglike`` is a deprecated alias of ``llf``).

    Examples
    --------
    >>> import numpy as np
    >>> model = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]])
    >>> model.simulate(np.ones(4)).ravel().tolist()
    [0.0, 1.0, 1.5, 1.75]
    >>> np.round(model.frequency_response([0.0]).ravel().real, 3)
    array([2.])
    """

    def __init__(self, A, B, C, D, K, Lam, u0=None, y0=None, *, dt: float = 1.0, flags=None,
                 residuals=None, loglike: float = math.nan, nobs: int = 0,
                 stage: str = "subspace", x0=None, delay=0):
        self.A, self.B, self.C, self.D, self.K, self.Lam = (
            np.atleast_2d(np.asarray(v, dtype=float)) for v in (A, B, C, D, K, Lam)
        )
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        self.u0 = np.zeros(m) if u0 is None else np.asarray(u0, dtype=float).reshape(m)
        self.y0 = np.zeros(p) if y0 is None else np.asarray(y0, dtype=float).reshape(p)
        self.dt = float(dt)
        self.flags = flags
        self.residuals = residuals
        self.llf = float(loglike)
        self.nobs = int(nobs)
        self.stage = stage
        self.x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(n)
        self.cov = None
        self.converged, self.message = True, ""
        self.delay = as_delay(delay, m)
        self.n_params = n * (m + 2 * p) + p * m + p + p * (p + 1) // 2

    # ----------------------------------------------------------------------------------
    # sizes and python-control views

    @property
    def order(self) -> int:
        """State dimension ``n``."""
        return self.A.shape[0]

    @property
    def input_delay(self) -> np.ndarray:
        """Samples each input is shifted by before it enters: ``max(nk − 1, 0)``, (m,)."""
        return np.maximum(self.delay - 1, 0)

    def _deviations(self, u: np.ndarray) -> np.ndarray:
        """``u − u0`` with input ``j`` shifted by :attr:`input_delay` (0 before the record)."""
        ud = u - self.u0
        for j, s in enumerate(self.input_delay):
            if s:
                ud[s:, j], ud[:s, j] = ud[:-s, j].copy(), 0.0
        return ud

    @property
    def shape(self) -> tuple[int, int]:
        """``(p, m)``: outputs and inputs."""
        return self.C.shape[0], self.B.shape[1]

    @property
    def ss(self):
        """``control.StateSpace`` of the deviations from the operating point, ``dt``; an
        input delay adds a chain of :attr:`input_delay` states per input."""
        import control

        n, (p, m) = self.order, self.shape
        shift = self.input_delay
        total = n + int(shift.sum())
        A = np.zeros((total, total))
        B = np.zeros((total, m))
        C = np.zeros((p, total))
        D = self.D.copy()
        A[:n, :n], C[:, :n] = self.A, self.C
        at = n
        for j, s in enumerate(shift):
            if s == 0:
                B[:n, j] = self.B[:, j]
                continue
            B[at, j] = 1.0  # the chain u_j[k−1] … u_j[k−s]; its end drives the plant
            A[at + 1 : at + s, at : at + s - 1] += np.eye(s - 1)
            A[:n, at + s - 1], C[:, at + s - 1], D[:, j] = self.B[:, j], self.D[:, j], 0.0
            at += s
        return control.ss(A, B, C, D, self.dt)

    @property
    def tf(self):
        """The p×m ``control.TransferFunction`` of :attr:`ss`."""
        import control

        return control.ss2tf(self.ss)

    def frequency_response(self, omega) -> np.ndarray:
        """``G(e^{iω dt}) = C (e^{iω dt} I − A)⁻¹ B + D`` at ``omega`` (rad per time unit).

        Parameters
        ----------
        omega : array_like, shape (L,)

        Returns
        -------
        ndarray of complex, shape (L, p, m)
        """
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        z = np.exp(1j * w * self.dt)[:, None, None]
        M = z * np.eye(self.order) - self.A
        B = np.broadcast_to(self.B, (w.size, *self.B.shape))
        G = self.C @ np.linalg.solve(M, B) + self.D
        return G * np.exp(-1j * np.outer(w * self.dt, self.input_delay))[:, None, :]

    def frequency_band(self, omega, alpha: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """``|G|`` with a ``(1 − alpha)`` band by the delta method on :attr:`cov`.

        The gradient of ``|G_ij(e^{iω dt})|`` with respect to ``[vec A, vec B, vec C, vec D]``
        is taken by forward differences; the frequency response does not depend on the
        state basis, so the band is that of an identifiable quantity.

        Parameters
        ----------
        omega : array_like, shape (L,)
            Frequencies, rad per time unit.
        alpha : float in (0, 1)

        Returns
        -------
        magnitude : ndarray, shape (L, p, m)
        bounds : ndarray, shape (2, L, p, m)
            Lower and upper bounds (the lower one clipped at 0).

        Raises
        ------
        ValueError
            Without a covariance (a subspace start: ``refine=None``).
        """
        if self.cov is None:
            raise ValueError("the model has no parameter covariance: refine it (refine='ml')")
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
        from scipy.stats import norm

        mats = (self.A, self.B, self.C, self.D)
        theta = np.concatenate([M.ravel() for M in mats])
        h = 1e-7 * (1.0 + np.abs(theta))
        mag = np.abs(self.frequency_response(omega))
        grad = np.empty((theta.size, *mag.shape))
        for k in range(theta.size):
            t = theta.copy()
            t[k] += h[k]
            parts = np.split(t, np.cumsum([M.size for M in mats])[:-1])
            other = StateSpaceModel(*(a.reshape(M.shape) for a, M in zip(parts, mats,
                                                                       strict=True)),
                                    self.K, self.Lam, dt=self.dt)
            grad[k] = (np.abs(other.frequency_response(omega)) - mag) / h[k]
        sd = np.sqrt(np.einsum("k...,kl,l...->...", grad, self.cov, grad).clip(0.0))
        zq = norm.ppf(1.0 - alpha / 2.0)
        return mag, np.stack([np.clip(mag - zq * sd, 0.0, None), mag + zq * sd])

    # ----------------------------------------------------------------------------------
    # simulation, prediction, fit

    def simulate(self, u, x0=None) -> np.ndarray:
        """Free-run output from the inputs alone.

        Parameters
        ----------
        u : array_like, shape (N,) or (N, m)
        x0 : array_like (n,), optional
            Initial state (default zeros).

        Returns
        -------
        ndarray, shape (N, p)
        """
        p, m = self.shape
        u, _ = as_io(u, np.zeros(np.shape(u)[0]), m, None)
        x0 = np.zeros(self.order) if x0 is None else np.asarray(x0, float).reshape(self.order)
        return free_run(self.A, self.B, self.C, self.D, x0, self._deviations(u)) + self.y0

    def _one_step(self, u, y, flags, x0):
        """Innovations and predicted states on the deviations (NaN or flagged: missing)."""
        obs = np.isfinite(y) if flags is None else np.isfinite(y) & ~flags
        yd = np.where(np.isfinite(y), y - self.y0, 0.0)  # the gain ignores unobserved ones
        pat = Patterns(obs, self.Lam)
        x0 = np.zeros(self.order) if x0 is None else np.asarray(x0, float).reshape(self.order)
        e, X = innovations(*(M[None] for M in (self.A, self.B, self.C, self.D, self.K)),
                           x0[None], self._deviations(u), yd, pat.gain)
        return e[0], X[0], obs, pat

    def predict(self, u, y, horizon: int = 1, x0=None) -> np.ndarray:
        """``horizon``-step prediction by the Kalman predictor (NaN entries of ``y``: missing).

        Parameters
        ----------
        u : array_like, shape (N,) or (N, m)
        y : array_like, shape (N,) or (N, p)
        horizon : int >= 1
        x0 : array_like (n,), optional
            Predicted initial state (default zeros).

        Returns
        -------
        ndarray, shape (N, p)
            ``ŷ[k | k − horizon]`` (the first ``horizon − 1`` samples from the start alone).
        """
        p, m = self.shape
        if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        u, y = as_io(u, y, m, p)
        ud = self._deviations(u)
        _, X, _, _ = self._one_step(u, y, None, x0)
        for _ in range(horizon - 1):  # X[k] ← A X[k−1] + B u[k−1]: one step less of data
            X = np.vstack([X[:1], X[:-1] @ self.A.T + ud[:-1] @ self.B.T])
        return X @ self.C.T + ud @ self.D.T + self.y0

    def initial_state(self, u, y) -> np.ndarray:
        """Least-squares initial state of the free run on ``(u, y)`` (NaN entries skipped).

        Returns
        -------
        ndarray, shape (n,)
        """
        p, m = self.shape
        u, y = as_io(u, y, m, p)
        r = y - self.simulate(u)
        ok = np.isfinite(r)
        O = observability(self.A, self.C, y.shape[0])
        return np.linalg.lstsq(O[ok], r[ok], rcond=None)[0]

    def compare(self, u, y) -> SSCompareResult:
        """MATLAB's ``compare``: NRMSE fit per output of the free run, initial state by
        least squares (:meth:`initial_state`).

        Parameters
        ----------
        u : array_like, shape (N,) or (N, m)
        y : array_like, shape (N,) or (N, p)

        Returns
        -------
        SSCompareResult
        """
        x0 = self.initial_state(u, y)
        y_hat = self.simulate(u, x0)
        _, y = as_io(u, y, *self.shape[::-1])
        return SSCompareResult(np.atleast_1d(fit_percent(y, y_hat)), y_hat, x0)

    # ----------------------------------------------------------------------------------
    # likelihood figures

    @property
    def df_model(self) -> int:
        """``k`` of :attr:`aic` / :attr:`bic`: :attr:`n_params`."""
        return self.n_params

    loglike = deprecated_alias("llf", "loglike", "StateSpaceModel")

    def summary(self):
        """The statsmodels-style summary: sizes and criteria, then per output the
        innovation standard deviation and the flagged share; the poles below.

        Returns
        -------
        statsmodels.iolib.summary.Summary
            Prints as text (``print``, ``as_text()``), ``as_html()``, ``as_latex()``.

        Examples
        --------
        >>> m = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]])
        >>> print(m.summary().tables[0].title)
        State-space model (innovations form)
        >>> print(m.summary().tables[1])
        ================
           innovation sd
        ----------------
        y1        0.1000
        ----------------
        """
        from statsmodels.iolib.table import SimpleTable

        p, m = self.shape
        left = [
            ("Order:", self.order),
            ("Outputs / inputs:", f"{p} / {m}"),
            ("Delay (nk):", self.delay.tolist()),
            ("Sample time:", f"{self.dt:g}"),
            ("Stage:", self.stage),
        ]
        right = self._criteria_rows()
        columns = [np.sqrt(np.diag(self.Lam))]
        headers = ["innovation sd"]
        if self.flags is not None:
            columns.append(100.0 * np.mean(self.flags, axis=0))
            headers.append("flagged %")
        outputs = SimpleTable(
            [[f"{v:.4f}" for v in row] for row in np.column_stack(columns)],
            headers=headers, stubs=[f"y{i + 1}" for i in range(p)],
            txt_fmt={"table_dec_above": "=", "table_dec_below": "-"},
        )
        poles = ", ".join(f"{z:.4g}" for z in np.linalg.eigvals(self.A))
        return summary("State-space model (innovations form)", left, right,
                       tables=[outputs], notes=[f"Poles: {poles}"])

    # ----------------------------------------------------------------------------------
    # serialisation

    _MATRICES = ("A", "B", "C", "D", "K", "Lam", "u0", "y0", "delay")

    def to_dict(self) -> dict:
        """The model as plain lists and numbers (JSON-ready; flags and residuals left out):
        its matrices, ``x0``, ``cov`` (None for a start), ``converged`` and ``message``."""
        out = {k: getattr(self, k).tolist() for k in self._MATRICES}
        out.update(dt=self.dt, loglike=self.llf, nobs=self.nobs, stage=self.stage,
                   x0=self.x0.tolist(), cov=None if self.cov is None else self.cov.tolist(),
                   converged=self.converged, message=self.message)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> StateSpaceModel:
        """Inverse of :meth:`to_dict`; a dict written before these keys (no ``x0``, ``cov``,
        ``converged``, ``message``) reads as a converged model with ``x0 = 0``, no
        covariance.

        Examples
        --------
        >>> model = StateSpaceModel([[0.5]], [[1.0]], [[1.0]], [[0.0]], [[0.2]], [[0.01]])
        >>> model.converged, model.message = False, "stopped at its evaluation cap"
        >>> back = StateSpaceModel.from_dict(model.to_dict())
        >>> back.converged, back.message
        (False, 'stopped at its evaluation cap')
        """
        *matrices, delay = (d[k] for k in cls._MATRICES)
        model = cls(*matrices, dt=d["dt"], loglike=d["loglike"], nobs=d["nobs"],
                    stage=d["stage"], delay=delay, x0=d.get("x0"))
        if d.get("cov") is not None:
            model.cov = np.asarray(d["cov"], dtype=float)
        model.converged = bool(d.get("converged", True))
        model.message = str(d.get("message", ""))
        return model

    def __repr__(self) -> str:
        p, m = self.shape
        return (f"StateSpaceModel(order={self.order}, outputs={p}, inputs={m}, "
                f"stage={self.stage!r}, loglike={self.llf:.6g})")
