"""ψ functions of the robust PLID (:ref:`theory-psi`, T 136–138, T 98).

The robust PLID bounds the normalised innovation ``r = ν / scale`` with a ψ function and
weights the covariance update with ``w = ψ(r) / r`` (``w = 1`` at ``r = 0``).  The three
ψ functions of the thesis are implemented here as :class:`statsmodels.robust.norms.RobustNorm`
subclasses, so that they also work in :class:`statsmodels.api.RLM`:

* :class:`Huber` (T 136), ``ψ(x) = clip(x, -b, b)``;
* :class:`HampelTanh` (T 137, T 98), Hampel's optimal hyperbolic-tangent ψ;
* :class:`HardRejection` (T 138), Huber's skipped mean;

and, beyond the thesis, the smooth monotone :class:`IMQ` (inverse multiquadric weight,
the weight of the WoLF filter of Duran-Martin et al. 2024).

Any other ``RobustNorm`` instance (``HuberT``, ``TukeyBiweight``, ``Hampel``, ...) is
accepted as ψ too: :func:`as_norm` resolves the ``psi`` argument used throughout robustid,
:func:`psi_weight` is the scalar ``(ψ(r), w)`` of the Python reference path and
:func:`as_kernel_spec` maps a norm to the ``(code, params)`` pair understood by the
compiled kernel :func:`robustid.robust._kernels.psi_weight_kernel`.

The registry (:mod:`robustid.robust._registry`, its names re-exported here).  Each ψ is
declared once, by :func:`register` (a class decorator for the norms of this module, a call
for statsmodels' norms): the names ``as_norm`` accepts, the
tuning fields (``repr``, checkpoints: :func:`robustid.online.checkpoint.norm_to_dict`) and the
kernel code with its parameters (:func:`as_kernel_spec`) all derive from that entry.  A new
ψ is one class here and one ``@register``; without a kernel code it runs on the Python
path (:func:`psi_weight`), and a branch in the one generic compiled
``psi_weight_kernel`` (codes are run-time integers, so no new compilation per ψ) makes
it compiled.
"""

from __future__ import annotations

import math

import numpy as np
from statsmodels.robust import norms as sm_norms
from statsmodels.robust.norms import RobustNorm

from .._checks import check_positive
from . import _kernels
from ._registry import (
    _IDENTITY_SPEC,
    NORMS,
    KernelSpec,
    _entry,
    as_kernel_spec,
    as_norm,
    psi_name,
    psi_names,
    register,
)
from ._tanh_constants import solve_tanh

__all__ = [
    "Huber",
    "HampelTanh",
    "HardRejection",
    "IMQ",
    "as_norm",
    "as_kernel_spec",
    "psi_weight",
    "register",
    "psi_name",
    "psi_names",
    "NORMS",
]

class _ThesisNorm(RobustNorm):
    """Shared parts of the built-in norms: weights from ψ, repr, kernel spec."""

    def weights(self, z):
        """Weight function ``ψ(z) / z`` (1 at ``z = 0``), in ``[0, 1]``.

        Parameters
        ----------
        z : array_like
            Normalised residuals, any shape.

        Returns
        -------
        ndarray
            The weights, same shape as ``z``.
        """
        z = np.asarray(z, dtype=float)
        nonzero = z != 0.0
        return np.where(nonzero, self.psi(z) / np.where(nonzero, z, 1.0), 1.0)

    def __repr__(self) -> str:
        tuning = next(_entry(c).tuning for c in type(self).__mro__ if _entry(c) is not None)
        args = ", ".join(f"{name}={getattr(self, name)!r}" for name in tuning)
        return f"{type(self).__name__}({args})"

    @property
    def kernel_spec(self) -> KernelSpec | None:
        """``(code, (4 floats))`` for :func:`robustid.robust._kernels.psi_weight_kernel`."""
        return as_kernel_spec(self)


@register(name="huber", tuning=("b",), code=_kernels.PSI_HUBER)
class Huber(_ThesisNorm):
    """Huber's ψ, ``ψ(x) = clip(x, -b, b)`` (T 136).

    Same ψ as statsmodels' ``HuberT(t=b)``; the thesis uses ``b = 1.40``.

    Parameters
    ----------
    b : float, optional
        Clipping point, finite and > 0.

    Examples
    --------
    >>> Huber(b=1.4).psi([-3.0, 0.5, 3.0])
    array([-1.4,  0.5,  1.4])
    """

    continuous = 1
    redescending = "not"

    def __init__(self, b: float = 1.4) -> None:
        self.b = check_positive(b, "b")

    def rho(self, z):
        """``ρ(z) = z²/2`` for ``|z| <= b``, ``b |z| - b²/2`` beyond (no overflow)."""
        a = np.abs(np.asarray(z, dtype=float))
        m = np.minimum(a, self.b)
        return m * (a - 0.5 * m)

    def psi(self, z):
        """``ψ(z) = clip(z, -b, b)``."""
        return np.clip(np.asarray(z, dtype=float), -self.b, self.b)

    def psi_deriv(self, z):
        """``ψ'(z) = 1`` for ``|z| <= b``, else 0."""
        return (np.abs(np.asarray(z, dtype=float)) <= self.b).astype(float)

    def max_rho(self) -> float:
        """Supremum of ρ (infinite: Huber's ψ does not redescend)."""
        return math.inf

    def _kernel_params(self) -> tuple[float, float, float, float]:
        return (self.b, 0.0, 0.0, 0.0)


@register(name="reject", tuning=("b",), code=_kernels.PSI_HARD_REJECTION)
class HardRejection(_ThesisNorm):
    """Hard rejection (Huber's skipped mean): ``ψ(x) = x`` for ``|x| <= b``, else 0 (T 138).

    Same ψ as statsmodels' ``TrimmedMean(c=b)``.

    Parameters
    ----------
    b : float, optional
        Rejection point, finite and > 0.

    Examples
    --------
    >>> HardRejection(b=1.4).weights([0.0, 1.0, 2.0])
    array([1., 1., 0.])
    """

    continuous = 0
    redescending = "hard"

    def __init__(self, b: float = 1.4) -> None:
        self.b = check_positive(b, "b")

    def rho(self, z):
        """``ρ(z) = min(|z|, b)² / 2``."""
        return 0.5 * np.minimum(np.abs(np.asarray(z, dtype=float)), self.b) ** 2

    def psi(self, z):
        """``ψ(z) = z`` for ``|z| <= b``, else 0 (NaN stays NaN)."""
        z = np.asarray(z, dtype=float)
        return z * (np.abs(z) <= self.b)

    def psi_deriv(self, z):
        """``ψ'(z) = 1`` for ``|z| <= b``, else 0 (the jumps at ``±b`` are left out)."""
        return (np.abs(np.asarray(z, dtype=float)) <= self.b).astype(float)

    def max_rho(self) -> float:
        """Supremum of ρ, ``b² / 2``."""
        return 0.5 * self.b**2

    def _kernel_params(self) -> tuple[float, float, float, float]:
        return (self.b, 0.0, 0.0, 0.0)


@register(
    name="hampel_tanh",
    tuning=("r", "k"),
    code=_kernels.PSI_HAMPEL_TANH,
    aliases={"hampel": " (statsmodels' three-part Hampel is statsmodels.robust.norms.Hampel())"},
)
class HampelTanh(_ThesisNorm):
    """Hampel's optimal hyperbolic-tangent ψ (Hampel, Rousseeuw & Ronchetti 1981; T 137, T 98).

    .. math::

        ψ(x) = \\begin{cases}
            x & |x| < p \\\\
            \\sqrt{A (k-1)} \\tanh\\big(\\tfrac12 \\sqrt{(k-1) B^2 / A}\\,(r - |x|)\\big)
                \\operatorname{sign}(x) & p \\le |x| \\le r \\\\
            0 & |x| > r
        \\end{cases}

    with ``A = E_Φ[ψ²]``, ``B = E_Φ[ψ']`` (the negative slope of the tanh branch included)
    under the standard normal and ``p`` fixed by continuity at ``|x| = p``.  ``(A, B, p)``
    are solved numerically from ``(r, k)`` (see :eq:`hampel-tanh`); they reproduce Table 2
    of Hampel, Rousseeuw & Ronchetti (1981).  ρ is the integral of ψ
    (``∫ tanh = log cosh``), constant beyond ``r``.

    Parameters
    ----------
    r : float, optional
        Rejection point, finite and > 0.
    k : float, optional
        Bound on the change-of-variance sensitivity, > 1; a solution exists only above a
        minimum ``k_min(r)`` (about 2.3 for ``r = 4``), otherwise ValueError.

    Attributes
    ----------
    A, B, p : float
        The solved constants.
    efficiency : float
        Asymptotic efficiency at the normal, ``B² / A``.

    References
    ----------
    .. [1] F. R. Hampel, P. J. Rousseeuw and E. Ronchetti, "The change-of-variance curve
       and optimal redescending M-estimators", *Journal of the American Statistical
       Association* 76 (375), 643–648, 1981.

    Examples
    --------
    >>> h = HampelTanh(r=4.0, k=5.0)
    >>> round(h.A, 6), round(h.B, 6), round(h.p, 6)
    (0.857044, 0.911135, 1.803134)
    >>> h.psi([0.5, 3.0, 5.0]).round(4)
    array([0.5   , 1.3977, 0.    ])
    """

    continuous = 1
    redescending = "hard"

    def __init__(self, r: float = 4.0, k: float = 5.0) -> None:
        self.r = check_positive(r, "r")
        k = check_positive(k, "k")
        if k <= 1.0:
            raise ValueError(f"k must be a finite number > 1, got {k!r}")
        self.k = k
        self.A, self.B, self.p = solve_tanh(self.r, self.k)
        self._c = math.sqrt(self.A * (k - 1.0))
        self._d = 0.5 * math.sqrt((k - 1.0) * self.B**2 / self.A)

    @property
    def efficiency(self) -> float:
        """Asymptotic efficiency at the standard normal, ``B² / A``."""
        return self.B**2 / self.A

    def _tanh_branch(self, a):
        """``min(c tanh(d max(r - |x|, 0)), p)`` for ``|x| = a >= p``.

        ψ decreases from ``ψ(p) = p`` on this branch, so the ``min`` only absorbs the
        rounding of the continuity condition and keeps ``w <= 1`` exactly.
        """
        return np.minimum(self._c * np.tanh(self._d * np.maximum(self.r - a, 0.0)), self.p)

    def rho(self, z):
        """``ρ(z) = z²/2`` for ``|z| < p``, else ``∫ψ``, constant beyond ``r``.

        ``ρ(z) = p²/2 + (c/d) [log cosh(d(r-p)) - log cosh(d(r-min(|z|, r)))]`` with
        ``c = sqrt(A (k-1))``, ``d = ½ sqrt((k-1) B²/A)``, since ``∫ tanh = log cosh``.
        """
        z = np.asarray(z, dtype=float)
        a = np.abs(z)
        t = self._d * (self.r - np.clip(a, self.p, self.r))
        tail = 0.5 * self.p**2 + self._c / self._d * (
            _log_cosh(self._d * (self.r - self.p)) - _log_cosh(t)
        )
        return np.where(a < self.p, 0.5 * z * z, tail)

    def psi(self, z):
        """Hampel's tanh ψ (T 137); NaN stays NaN."""
        z = np.asarray(z, dtype=float)
        a = np.abs(z)
        return np.where(a < self.p, z, np.sign(z) * self._tanh_branch(a))

    def psi_deriv(self, z):
        """``ψ'(z) = 1`` for ``|z| < p``, ``-c d sech²(d (r - |z|))`` up to ``r``, 0 beyond."""
        a = np.abs(np.asarray(z, dtype=float))
        sech2 = 1.0 - np.tanh(self._d * (self.r - np.minimum(a, self.r))) ** 2
        return np.where(a < self.p, 1.0, np.where(a <= self.r, -self._c * self._d * sech2, 0.0))

    def max_rho(self) -> float:
        """Supremum of ρ, its constant value beyond ``r``."""
        return float(self.rho(self.r))

    def _kernel_params(self) -> tuple[float, float, float, float]:
        """``(p, r, c, d)`` with ``c = sqrt(A (k-1))``, ``d = ½ sqrt((k-1) B²/A)``."""
        return (self.p, self.r, self._c, self._d)


@register(name="imq", tuning=("c",), code=_kernels.PSI_IMQ)
class IMQ(_ThesisNorm):
    r"""The inverse-multiquadric (IMQ) weight, ``w(x) = (1 + x²/c²)^(-1/2)``, ``ψ = x w(x)``.

    .. math::

        w(x) = \Big(1 + \frac{x^2}{c^2}\Big)^{-1/2}, \qquad
        ψ(x) = x\,w(x) = \frac{c\,x}{\sqrt{c^2 + x^2}}, \qquad
        ρ(x) = c^2 \Big(\sqrt{1 + x^2/c^2} - 1\Big)

    The IMQ weight function of the WoLF filter (Duran-Martin et al., ICML 2024,
    "Outlier-robust Kalman filtering through generalised Bayes"), used here as the
    M-estimator weight ``ψ(x) / x``; ρ is the pseudo-Huber loss. WoLF uses it otherwise:
    it weights the log-likelihood by ``w²``, i.e. its update is the Kalman one with
    ``R / w²``, and its effective ψ is ``x w(x)² = c² x / (c² + x²)`` (Cauchy's ψ), which
    redescends like ``c² / x``; this IMQ ψ does not (``RobustKalmanFilter(psi="imq")``
    is WoLF's update, with ``c = 3``). ψ is smooth,
    odd, increasing (``ψ'(x) = (1 + x²/c²)^(-3/2) > 0``) and bounded by ``c``: a smooth
    Huber ψ that, like Huber's, never rejects a sample fully (``w > 0`` for every finite
    ``x``), so a filter using it keeps a pull towards the data and cannot lose the track
    for good.

    The default ``c = 1.4`` gives the same bound ``ψ(±∞) = ±c`` as :class:`Huber`'s default
    ``b = 1.4`` and an asymptotic efficiency at the normal of 95.7 % (Huber's: 95.5 %);
    ``c = 1.29`` gives 95 %, ``c = 2`` 97.9 %.

    Parameters
    ----------
    c : float, optional
        Soft threshold, finite and > 0, in units of the normalised residual.

    References
    ----------
    .. [1] G. Duran-Martin, M. Altamirano, A. Y. Shestopaloff, L. Sánchez-Betancourt,
       J. Knoblauch, M. Jones, F.-X. Briol and K. Murphy, "Outlier-robust Kalman filtering
       through generalised Bayes", *Proceedings of the 41st International Conference on
       Machine Learning (ICML)*, 2024.

    Examples
    --------
    >>> imq = IMQ(c=1.4)
    >>> imq.weights([0.0, 1.4, 14.0]).round(4)
    array([1.    , 0.7071, 0.0995])
    >>> float(imq.psi(1e300))  # bounded by c
    1.4
    """

    continuous = 2
    redescending = "not"

    def __init__(self, c: float = 1.4) -> None:
        self.c = check_positive(c, "c")

    def rho(self, z):
        """``ρ(z) = c² (sqrt(1 + z²/c²) - 1)``, computed as ``c z² / (c + hypot(c, z))``."""
        z = np.asarray(z, dtype=float)
        a = np.abs(z)
        with np.errstate(invalid="ignore"):
            return np.where(np.isinf(a), np.inf, self.c * a * (a / (self.c + np.hypot(self.c, a))))

    def psi(self, z):
        """``ψ(z) = c z / hypot(c, z)``, ``|ψ| <= min(|z|, c)`` exactly; ``ψ(±inf) = ±c``.

        Computed as ``min(c (|z| / hypot(c, |z|)), |z|)`` with the sign of ``z``:
        ``|z| / hypot <= 1`` bounds it by ``c`` and the ``min`` keeps ``w <= 1`` under
        rounding; no subnormal intermediate at ``|z|`` near the largest double.
        """
        z = np.asarray(z, dtype=float)
        a = np.abs(z)
        with np.errstate(invalid="ignore"):
            m = np.minimum(self.c * (a / np.hypot(self.c, a)), a)
        return np.copysign(np.where(np.isinf(a), self.c, m), z)

    def weights(self, z):
        """``w(z) = c / hypot(c, z) = (1 + z²/c²)^(-1/2)``, in ``(0, 1]`` (0 at ±inf).

        Parameters
        ----------
        z : array_like
            Normalised residuals, any shape.

        Returns
        -------
        ndarray
            The weights, same shape as ``z``.
        """
        return self.c / np.hypot(self.c, np.asarray(z, dtype=float))

    def psi_deriv(self, z):
        """``ψ'(z) = (1 + z²/c²)^(-3/2) = w(z)³``."""
        return self.weights(z) ** 3

    def max_rho(self) -> float:
        """Supremum of ρ (infinite: the IMQ ψ does not redescend)."""
        return math.inf

    def _kernel_params(self) -> tuple[float, float, float, float]:
        return (self.c, 0.0, 0.0, 0.0)


def _log_cosh(x):
    """``log cosh(x)`` without overflow."""
    x = np.abs(x)
    return x + np.log1p(np.exp(-2.0 * x)) - math.log(2.0)


# statsmodels' norms: checkpoints for all, the compiled kernel for those that are ours
register(sm_norms.LeastSquares, spec=lambda norm: _IDENTITY_SPEC)
register(sm_norms.HuberT, tuning=("t",), spec=lambda norm: Huber(norm.t).kernel_spec)
register(sm_norms.TrimmedMean, tuning=("c",), spec=lambda norm: HardRejection(norm.c).kernel_spec)
register(sm_norms.Hampel, tuning=("a", "b", "c"))
register(sm_norms.TukeyBiweight, tuning=("c",))


def psi_weight(norm: RobustNorm | None, r: float) -> tuple[float, float]:
    """``(ψ(r), w)`` with ``w = ψ(r) / r`` (``w = 1`` at ``r = 0``), :eq:`robust-innovation`.

    The Python reference path of the robust PLID.  ``norm=None`` is least squares,
    ``(r, 1.0)``; a NaN ``r`` gives ``(nan, nan)``.  When a norm's own arithmetic
    overflows at a huge finite ``r`` (statsmodels' ``TukeyBiweight`` gives NaN at
    ``1e200``), ψ is taken at the square-root-reduced argument where it is finite, i.e. at
    its value for ``|r| → ∞``, so no finite ``r`` yields NaN.

    Parameters
    ----------
    norm : RobustNorm or None
    r : float
        Normalised innovation.

    Returns
    -------
    (float, float)

    Examples
    --------
    >>> psi_weight(Huber(b=1.4), 2.8)
    (1.4, 0.5)
    """
    r = float(r)
    if math.isnan(r):
        return math.nan, math.nan
    if norm is None:
        return r, 1.0
    t = r
    with np.errstate(all="ignore"):
        psi = np.asarray(norm.psi(t), dtype=float).item()
        while not math.isfinite(psi) and math.isfinite(t) and abs(t) > 1.0:
            t = math.copysign(math.sqrt(abs(t)), t)
            psi = np.asarray(norm.psi(t), dtype=float).item()
    return psi, (psi / r if r != 0.0 else 1.0)
