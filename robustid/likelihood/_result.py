"""The result of :func:`robustid.likelihood.refine`: :class:`MLResult` and its statistics.

:func:`_result` computes everything of an :class:`MLResult` that depends on the estimate
(log-likelihood, covariance, innovations); :func:`_fallback` the start with undefined
statistics.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from .._identifiability import masked_covariance, pseudo_covariance
from ._problem import _huber_factor, _mad, _Problem, _robust_scale, _safe_inv


class MLResult:
    """Result of :func:`refine` (statsmodels style).

    Attributes
    ----------
    params : ndarray (n_theta,)
        ``θ̂`` in public order ``[a1 … an, b_1, …, b_m, (c)]``.
    names : list of str
        Their names (:meth:`robustid.esr.Structure.names`).
    structure : robustid.esr.Structure
    a, b, c : ndarray (n,), ndarray (m, n), float
        ``params`` split.
    K : ndarray (n,) or None
        Gain of the innovations form (None with ``noise="state"``).
    R : float
        Innovation variance ``R_ν`` (innovations form), the estimated or the given
        measurement variance (``noise="state"``); with the Huber bound the robust one.
    Q : ndarray (n, n) or None
        The state noise (``noise="state"``; ``Q × R`` when ``R`` was estimated).
    x0 : ndarray (n,)
        Estimated initial state, at sample ``max(nk) − 1`` (0 without an input delay).
    loglike : float
        Gaussian log-likelihood at the estimate.
    nobs : int
        Samples used: neither flagged nor missing, nor among the first ``max(nk) − 1``
        (which the inputs before the record reach through the delay).
    n_flagged, n_missing : int
        Samples left out as flagged outliers / as missing.
    n_params : int
        Free parameters: ``θ`` plus ``K`` and ``R`` (innovations form) or ``R``
        (state noise with ``R`` estimated).
    aic, bic : float
        ``−2ℓ + 2 p`` and ``−2ℓ + p log(nobs)``.
    innovations : ndarray (N,)
        ``ν_k`` (NaN where not used).
    innovation_variance : ndarray (N,)
        ``S_k`` (NaN where not used).
    scale : float
        MAD scale of the normalised innovations ``ν_k / √S_k`` (≈ 1 for a right model).
    converged : bool
    message : str
    n_iter : int
        Function evaluations of the optimiser.
    noise : str
        ``"innovations"`` or ``"state"``.
    candidates : dict, only with ``noise="auto"``
        BIC of each noise form fitted.
    unidentified : ndarray (n_theta, d)
        Orthonormal basis of the directions of ``params`` the input leaves unidentified
        (``d`` of :func:`~robustid.offline.arx.unidentified_count`: 0 columns for a
        persistently exciting input). The covariance is the pseudo-inverse of the
        information on the other directions; the parameters these directions move have
        NaN standard errors (and NaN rows of :meth:`cov_params`).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import refine
    >>> from robustid.esr import Structure
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=400)
    >>> y = np.zeros(400)
    >>> for k in range(399):
    ...     y[k + 1] = 0.8 * y[k] + 0.6 * u[k] + 0.1 * rng.normal()
    >>> fit = refine(u, y, Structure(1), [-0.7, 0.5])
    >>> fit.names, np.round(fit.params, 1)
    (['a1', 'b1'], array([-0.8,  0.6]))
    >>> fit.conf_int().shape, fit.nobs, fit.n_params
    ((2, 2), 400, 4)
    """

    def __init__(self, **fields):
        self.__dict__.update(fields)

    @property
    def a(self) -> np.ndarray:
        return self.params[: self.structure.order].copy()

    @property
    def b(self) -> np.ndarray:
        n, m = self.structure.order, self.structure.dim_u
        return self.params[n : n * (1 + m)].reshape(m, n).copy()

    @property
    def c(self) -> float:
        return float(self.params[-1]) if self.structure.offset else 0.0

    @property
    def tf(self):
        """The plant as a ``control.TransferFunction`` (sample time ``dt``)."""
        return self.structure.tf(self.a, self.b, dt=self.dt)

    def cov_params(self, mask: bool = True) -> np.ndarray:
        """Covariance matrix of ``params`` (public order): with ``mask``, NaN in the rows
        and columns of the parameters that the :attr:`unidentified` directions move;
        without, the pseudo-inverse itself (valid for identified functions of ``θ``)."""
        return masked_covariance(self._cov, self.unidentified) if mask else self._cov.copy()

    @property
    def bse(self) -> np.ndarray:
        """Standard errors of ``params`` (NaN where not identified)."""
        return np.sqrt(np.clip(np.diag(self.cov_params()), 0.0, None))

    @property
    def zvalues(self) -> np.ndarray:
        """``params / bse``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.params / self.bse

    tvalues = zvalues

    @property
    def pvalues(self) -> np.ndarray:
        """Two-sided normal p-values of ``zvalues``."""
        return 2.0 * stats.norm.sf(np.abs(self.zvalues))

    def conf_int(self, alpha: float = 0.05) -> np.ndarray:
        """``(n_theta, 2)`` normal confidence intervals of level ``1 − alpha``."""
        if not 0.0 < float(alpha) < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
        q = stats.norm.ppf(1.0 - float(alpha) / 2.0)
        return np.column_stack([self.params - q * self.bse, self.params + q * self.bse])

    def __repr__(self) -> str:
        return (
            f"MLResult(noise={self.noise!r}, params={np.round(self.params, 4).tolist()}, "
            f"loglike={self.loglike:.2f}, converged={self.converged})"
        )

    def summary(self) -> str:
        """A text table in the statsmodels style."""
        width = 78
        title = "Maximum-likelihood refinement (prediction error)"
        head = [
            ("Noise model:", self.noise, "Log-likelihood:", f"{self.loglike:.3f}"),
            ("Order:", str(self.structure.order), "AIC:", f"{self.aic:.3f}"),
            ("Inputs / delays:", f"{self.structure.dim_u} / {list(self.structure.delay)}",
             "BIC:", f"{self.bic:.3f}"),
            ("Samples used:", str(self.nobs), "Free parameters:", str(self.n_params)),
            ("Flagged / missing:", f"{self.n_flagged} / {self.n_missing}",
             "Converged:", str(bool(self.converged))),
            ("Huber bound:", "none" if self.huber is None else f"{self.huber:g}",
             "Evaluations:", str(self.n_iter)),
        ]
        lines = [title.center(width), "=" * width]
        for a, b, c, d in head:
            lines.append(f"{a:<20}{b:>18}   {c:<20}{d:>17}")
        lines.append("=" * width)
        lines.append(
            f"{'':>10}{'coef':>11}{'std err':>11}{'z':>9}{'P>|z|':>9}{'[0.025':>12}{'0.975]':>12}"
        )
        lines.append("-" * width)
        ci = self.conf_int()
        for i, name in enumerate(self.names):
            lines.append(
                f"{name:>10}{self.params[i]:>11.4f}{self.bse[i]:>11.4f}{self.zvalues[i]:>9.3f}"
                f"{self.pvalues[i]:>9.3f}{ci[i, 0]:>12.4f}{ci[i, 1]:>12.4f}"
            )
        lines.append("-" * width)
        if self.K is not None:
            lines.append("Noise: innovations form, K = " + np.array2string(
                self.K, precision=4, separator=", "))
            lines.append(f"       innovation variance R = {self.R:.6g}")
        else:
            how = "estimated" if self.n_params > self.structure.n_theta else "given"
            lines.append(f"Noise: state noise, R = {self.R:.6g} ({how}), diag Q = "
                         + np.array2string(np.diag(self.Q), precision=4, separator=", "))
        lines.append(f"Scale of the normalised innovations: {self.scale:.4f}")
        if not self.converged:
            lines.append(f"Warning: {self.message}")
        lines.append("=" * width)
        return "\n".join(lines)


def _fallback(problem: _Problem, phi: np.ndarray) -> dict:
    """The start with undefined statistics (its predictor diverges)."""
    theta, K, x0 = problem.split(phi)
    N, nt = problem.y.size, problem.nt
    return {
        "params": problem.st.public(theta),
        "_cov": np.full((nt, nt), np.nan),
        "unidentified": np.empty((nt, 0)),
        "K": K.copy() if problem.innov else None,
        "R": math.nan if problem.innov else problem.R,
        "Q": None if problem.innov else problem.Q.copy(),
        "x0": x0.copy(),
        "loglike": -math.inf,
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
        "_cov": 0.5 * (cov_theta + cov_theta.T),
        "unidentified": basis,
        "K": K.copy() if problem.innov else None,
        "R": float(R_out),
        "Q": None if problem.innov else problem.Q * (R_out if problem.concentrated else 1.0),
        "x0": x0.copy(),
        "loglike": float(loglike),
        "innovations": innovations,
        "innovation_variance": variance,
        "scale": _mad(nu / np.sqrt(S)),
    }



def _theta_covariance(information, scale, nt: int, T, d: int):
    """Covariance of ``θ`` in public order (``scale × F⁻¹``, the ``θ`` block) and the basis
    of its ``d`` unidentified directions. With ``d > 0`` the noise parameters and the
    initial state are profiled out (the Schur complement of their block) and the
    pseudo-inverse of :func:`~robustid._identifiability.pseudo_covariance` taken."""
    if not d:
        cov = scale * _safe_inv(information)
        return T @ cov[:nt, :nt] @ T.T, np.empty((nt, 0))
    F_tt, F_tr, F_rr = information[:nt, :nt], information[:nt, nt:], information[nt:, nt:]
    profiled = F_tt - F_tr @ np.linalg.pinv(F_rr) @ F_tr.T
    T_inv = np.linalg.inv(T)
    return pseudo_covariance(T_inv.T @ profiled @ T_inv / scale, d)
