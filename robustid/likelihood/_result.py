"""The result of :func:`robustid.likelihood.refine`: :class:`MLResult` and its statistics.

:func:`_result` computes everything of an :class:`MLResult` that depends on the estimate
(log-likelihood, covariance, innovations); :func:`_fallback` the start with undefined
statistics.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from .._statistics import ParameterStatistics, deprecated_alias, summary
from ..model._coefficients import PublicCoefficients
from ..model._identifiability import masked_covariance, pseudo_covariance
from ..model.esr import Structure
from ._problem import _huber_factor, _mad, _Problem, _robust_scale, _safe_inv
from ._riccati import kalman_gain


@dataclass(eq=False)
class MLResult(PublicCoefficients, ParameterStatistics):
    """Result of :func:`refine` (statsmodels style).

    Attributes
    ----------
    params : ndarray (n_theta,)
        ``θ̂`` in public order ``[a1 … an, b_1, …, b_m, (b0_j …), (c)]`` (``b0``: the
        direct feedthrough of the inputs with ``nk_j = 0``).
    cov : ndarray (n_theta, n_theta)
        The covariance of ``params`` (the pseudo-inverse of the information with
        :attr:`unidentified` directions); :meth:`cov_params` masks those.
    unidentified : ndarray (n_theta, d)
        Orthonormal basis of the directions of ``params`` the input leaves unidentified
        (``d`` of :func:`~robustid.robust.offline.arx.unidentified_count`: 0 columns for a
        persistently exciting input). The covariance is the pseudo-inverse of the
        information on the other directions; the parameters these directions move have
        NaN standard errors (and NaN rows of :meth:`cov_params`).
    K : ndarray (n,) or None
        Gain of the innovations form (None with ``noise="state"``).
    R : float
        Innovation variance ``R_ν`` (innovations form), the estimated or the given
        measurement variance (``noise="state"``); with the Huber bound the robust one.
    Q : ndarray (n, n) or None
        The state noise (``noise="state"``; ``Q × R`` when ``R`` was estimated).
    x0 : ndarray (n,)
        Estimated initial state, at sample ``max(nk) − 1`` (0 without an input delay).
    llf : float
        Gaussian log-likelihood at the estimate (``−inf`` when not even the start gives
        finite statistics).
    innovations : ndarray (N,)
        ``ν_k`` (NaN where not used).
    innovation_variance : ndarray (N,)
        ``S_k`` (NaN where not used).
    scale : float
        MAD scale of the normalised innovations ``ν_k / √S_k`` (≈ 1 for a right model).
    structure : robustid.model.esr.Structure
        The model structure of ``params``.
    noise : str
        ``"innovations"`` or ``"state"``.
    huber : float or None
        The Huber bound of the fit.
    converged : bool
    message : str
    n_iter : int
        Function evaluations of the optimiser.
    nobs : int
        Samples used: neither flagged nor missing, nor among the first ``max(nk) − 1``
        (which the inputs before the record reach through the delay).
    n_flagged, n_missing : int
        Samples left out as flagged outliers / as missing.
    n_params : int
        Free parameters of the likelihood (:attr:`df_model`): ``θ`` plus ``K`` and ``R``
        (innovations form) or ``R`` (state noise with ``R`` estimated); the initial state
        is not counted.
    dt : float
        Sample time.
    candidates : dict or None
        With ``noise="auto"``: BIC of each noise form fitted.

    Derived: ``param_names`` (:meth:`robustid.model.esr.Structure.names`), ``df_model``
    (``n_params``), ``aic = −2 llf + 2 df_model``, ``bic = −2 llf + df_model log(nobs)``,
    ``bse``, ``zvalues``, ``pvalues``, ``conf_int()``, ``a``, ``b``, ``c``, ``tf``,
    ``predictor_gain`` (:attr:`K` or the state form's Kalman gain). ``b``
    follows :attr:`robustid.Model.b`: ``(n,)`` for one input, ``(m, n)`` for several.
    The 0.1 spellings ``names`` and ``loglike`` are deprecated aliases (removed in 0.3).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import refine
    >>> from robustid.model.esr import Structure
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=400)
    >>> y = np.zeros(400)
    >>> for k in range(399):
    ...     y[k + 1] = 0.8 * y[k] + 0.6 * u[k] + 0.1 * rng.normal()
    >>> fit = refine(u, y, Structure(1), [-0.7, 0.5])
    >>> fit.param_names, np.round(fit.params, 1), fit.b.shape
    (['a1', 'b1'], array([-0.8,  0.6]), (1,))
    >>> fit.conf_int().shape, fit.nobs, fit.df_model
    ((2, 2), 400, 4)
    """

    params: np.ndarray
    cov: np.ndarray = field(repr=False)
    unidentified: np.ndarray = field(repr=False)
    K: np.ndarray | None
    R: float
    Q: np.ndarray | None
    x0: np.ndarray
    llf: float
    innovations: np.ndarray = field(repr=False)
    innovation_variance: np.ndarray = field(repr=False)
    scale: float
    structure: Structure
    noise: str
    huber: float | None
    converged: bool
    message: str
    n_iter: int
    nobs: int
    n_flagged: int
    n_missing: int
    n_params: int
    dt: float
    candidates: dict[str, float] | None = None

    names = deprecated_alias("param_names", "names", "MLResult")
    loglike = deprecated_alias("llf", "loglike", "MLResult")

    @property
    def param_names(self) -> list[str]:
        """Names of :attr:`params` (:meth:`robustid.model.esr.Structure.names`)."""
        return self.structure.names()

    @property
    def df_model(self) -> int:
        """``k`` of :attr:`aic` / :attr:`bic`: :attr:`n_params`."""
        return self.n_params

    @functools.cached_property
    def predictor_gain(self) -> np.ndarray | None:
        """The gain of the one-step predictor: :attr:`K` (innovations form), else the
        steady-state Kalman gain of the state-noise model
        (:func:`~robustid.likelihood._riccati.kalman_gain`; None if its Riccati recursion
        does not settle), computed once.

        Examples
        --------
        >>> from robustid.model.esr import Structure
        >>> fit = MLResult(params=np.array([-0.5, 1.0]), cov=np.eye(2),
        ...                unidentified=np.empty((2, 0)), K=None, R=1.0, Q=np.zeros((1, 1)),
        ...                x0=np.zeros(1), llf=0.0, innovations=np.zeros(3),
        ...                innovation_variance=np.ones(3), scale=1.0, structure=Structure(1),
        ...                noise="state", huber=None, converged=True, message="", n_iter=1,
        ...                nobs=3, n_flagged=0, n_missing=0, n_params=3, dt=1.0)
        >>> fit.predictor_gain.tolist()                     # no state noise: no gain
        [0.0]
        """
        if self.K is not None:
            return self.K
        return kalman_gain(self.structure, self.params, self.Q, self.R)

    def cov_params(self, mask: bool = True) -> np.ndarray:
        """Covariance matrix of ``params`` (public order): with ``mask``, NaN in the rows
        and columns of the parameters that the :attr:`unidentified` directions move;
        without, the pseudo-inverse itself (valid for identified functions of ``θ``)."""
        return masked_covariance(self.cov, self.unidentified) if mask else self.cov.copy()

    def __repr__(self) -> str:
        return (
            f"MLResult(noise={self.noise!r}, params={np.round(self.params, 4).tolist()}, "
            f"llf={self.llf:.2f}, converged={self.converged})"
        )

    def summary(self, alpha: float = 0.05):
        """The statsmodels-style summary (:class:`statsmodels.iolib.summary.Summary`:
        ``print`` it, ``as_text()``, ``as_html()``).

        Examples
        --------
        >>> import numpy as np
        >>> from robustid import refine
        >>> u = np.random.default_rng(0).normal(size=300)
        >>> y = np.convolve(u, [0.0, 1.0, 0.5])[:300] + 0.1 * np.sin(np.arange(300))
        >>> text = refine(u, y, 2, [0.0, 0.0, 1.0, 0.5]).summary().as_text()
        >>> "Log-Likelihood" in text and "b2" in text
        True
        """
        st = self.structure
        left = [
            ("Noise model:", self.noise),
            ("Order:", st.order),
            ("Inputs / delays:", f"{st.dim_u} / {list(st.delay)}"),
            ("Flagged / missing:", f"{self.n_flagged} / {self.n_missing}"),
            ("Huber bound:", "none" if self.huber is None else f"{self.huber:g}"),
            ("Evaluations:", self.n_iter),
        ]
        right = self._criteria_rows() + [
            ("Converged:", bool(self.converged)),
        ]
        if self.K is not None:
            notes = ["Noise: innovations form, K = "
                     + np.array2string(self.K, precision=4, separator=", "),
                     f"innovation variance R = {self.R:.6g}"]
        else:
            how = "estimated" if self.n_params > st.n_theta else "given"
            notes = [f"Noise: state noise, R = {self.R:.6g} ({how}), diag Q = "
                     + np.array2string(np.diag(self.Q), precision=4, separator=", ")]
        notes.append(f"Scale of the normalised innovations: {self.scale:.4f}")
        if not self.converged:
            notes.append(f"Warning: {self.message}")
        return summary("Maximum-likelihood refinement (prediction error)", left, right,
                       result=self, names=self.param_names, alpha=alpha, notes=notes)


def _fallback(problem: _Problem, phi: np.ndarray) -> dict:
    """The start with undefined statistics (its predictor diverges)."""
    theta, K, x0 = problem.split(phi)
    N, nt = problem.y.size, problem.nt
    return {
        "params": problem.st.public(theta),
        "cov": np.full((nt, nt), np.nan),
        "unidentified": np.empty((nt, 0)),
        "K": K.copy() if problem.innov else None,
        "R": math.nan if problem.innov else problem.R,
        "Q": None if problem.innov else problem.Q.copy(),
        "x0": x0.copy(),
        "llf": -math.inf,
        "innovations": np.full(N, np.nan),
        "innovation_variance": np.full(N, np.nan),
        "scale": math.nan,
    }


def _result(problem: _Problem, phi: np.ndarray, huber, res) -> dict | None:
    """Everything of :class:`MLResult` that depends on the estimate ``φ``."""
    st, nt = problem.st, problem.nt
    theta, K, x0 = problem.split(phi)
    T = st.public(np.eye(nt)).T  # public = T θ_esr
    N = problem.y.size
    if problem.concentrated:
        ok, e, J = problem.residuals(phi, True)
        if not ok:
            return None
        nu, s = problem.innovations(phi)
        nobs = nu.size
        R_ml = float(np.mean(nu * nu / s))
        if not R_ml > 0.0:  # every innovation exactly 0 (a constant or garbage record)
            return None
        loglike = -0.5 * nobs * (math.log(2.0 * math.pi * R_ml) + 1.0) - 0.5 * float(
            np.sum(np.log(s))
        )
        gbar = math.exp(float(np.mean(np.log(s))))
        sigma_e = None if huber is None else getattr(res, "sigma", None) or _robust_scale(e)
        if sigma_e:
            factor = _huber_factor(e / sigma_e, huber)
        else:  # least squares, or a perfect fit (nothing for a Huber bound to do)
            sigma_e, factor = math.sqrt(float(np.mean(e * e))), 1.0
        R_out = R_ml if huber is None else sigma_e**2 / gbar
        information, scale = J.T @ J, sigma_e**2 * factor
        S = R_out * s
    else:
        out = problem.objective(phi, None)
        if out is None:
            return None
        f, _, hess, nu, s, _, _ = out
        nobs = nu.size
        loglike = -0.5 * (f + nobs * math.log(2.0 * math.pi))
        factor = 1.0 if huber is None else _huber_factor(nu / np.sqrt(s), huber)
        information, scale = 0.5 * hess, factor
        R_out = problem.R
        S = s
    cov_theta, basis = _theta_covariance(information, scale, nt, T, problem.unidentified)
    params = st.public(theta)
    if not (np.all(np.isfinite(params)) and math.isfinite(loglike)):
        return None
    innovations = np.full(N, np.nan)
    innovations[problem.obs] = nu
    variance = np.full(N, np.nan)
    variance[problem.obs] = S
    return {
        "params": params,
        "cov": 0.5 * (cov_theta + cov_theta.T),
        "unidentified": basis,
        "K": K.copy() if problem.innov else None,
        "R": float(R_out),
        "Q": None if problem.innov else problem.Q * (R_out if problem.concentrated else 1.0),
        "x0": x0.copy(),
        "llf": float(loglike),
        "innovations": innovations,
        "innovation_variance": variance,
        "scale": _mad(nu / np.sqrt(S)),
    }



def _theta_covariance(information, scale, nt: int, T, d: int):
    """Covariance of ``θ`` in public order (``scale × F⁻¹``, the ``θ`` block) and the basis
    of its ``d`` unidentified directions. With ``d > 0`` the noise parameters and the
    initial state are profiled out (the Schur complement of their block) and the
    pseudo-inverse of :func:`~robustid.model._identifiability.pseudo_covariance` taken."""
    if not d:
        cov = scale * _safe_inv(information)
        return T @ cov[:nt, :nt] @ T.T, np.empty((nt, 0))
    F_tt, F_tr, F_rr = information[:nt, :nt], information[:nt, nt:], information[nt:, nt:]
    profiled = F_tt - F_tr @ np.linalg.pinv(F_rr) @ F_tr.T
    T_inv = np.linalg.inv(T)
    return pseudo_covariance(T_inv.T @ profiled @ T_inv / scale, d)
