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

The registry.  Each ψ is declared once, by :func:`register` (a class decorator for the
norms of this module, a call for statsmodels' norms): the names ``as_norm`` accepts, the
tuning fields (``repr``, checkpoints: :func:`robustid.online.checkpoint.norm_to_dict`) and the
kernel code with its parameters (:func:`as_kernel_spec`) all derive from that entry.  A new
ψ is one class here and one ``@register``; without a kernel code it runs on the Python
path (:func:`psi_weight`), and a branch in the one generic compiled
``psi_weight_kernel`` (codes are run-time integers, so no new compilation per ψ) makes
it compiled.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from statsmodels.robust import norms as sm_norms
from statsmodels.robust.norms import RobustNorm

from .._checks import check_positive
from . import _kernels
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

KernelSpec = tuple[int, tuple[float, float, float, float]]
_IDENTITY_SPEC: KernelSpec = (_kernels.PSI_IDENTITY, (0.0, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class NormEntry:
    """One registered ψ: its class, tuning fields and kernel spec (see :func:`register`).

    Attributes
    ----------
    cls : type
        The exact :class:`~statsmodels.robust.norms.RobustNorm` subclass (a subclass of it
        is not this ψ: it may change ψ).
    tuning : tuple of str
        The constructor parameters that define an instance (also its attribute names).
    spec : callable or None
        ``norm -> (code, 4 floats)`` for the compiled kernel, None for the Python path.
    """

    cls: type
    tuning: tuple[str, ...]
    spec: Callable[[RobustNorm], KernelSpec] | None


_REGISTRY: dict[str, NormEntry] = {}
#: Every registered ψ by class name (read-only view of the registry).
NORMS = MappingProxyType(_REGISTRY)
#: ``psi=`` names: the least-squares aliases and each registered name.
_NAMES: dict[str, type | None] = {"ls": None, "none": None, "identity": None}
#: Names kept for one release: alias -> (its ``_NAMES`` name, a note for the FutureWarning).
_ALIASES: dict[str, tuple[str, str]] = {}


def register(
    cls: type | None = None,
    *,
    name: str | None = None,
    tuning: tuple[str, ...] = (),
    code: int | None = None,
    spec: Callable[[RobustNorm], KernelSpec] | None = None,
    aliases: Mapping[str, str] = MappingProxyType({}),
):
    """Declare a ψ once: its ``psi=`` name, tuning fields and compiled-kernel code.

    Parameters
    ----------
    cls : type, optional
        The :class:`~statsmodels.robust.norms.RobustNorm` subclass; omitted, ``register``
        returns a class decorator.
    name : str, optional
        The lower-case name :func:`as_norm` accepts (its default-tuned instance); None:
        no name (only instances are accepted).
    tuning : tuple of str
        Constructor parameters that define an instance (checkpoints, ``repr``).
    code : int, optional
        The :func:`robustid.robust._kernels.psi_weight_kernel` code of a norm of this module;
        its parameters come from the instance's ``_kernel_params()``.
    spec : callable, optional
        ``norm -> KernelSpec`` instead of ``code`` (e.g. statsmodels' ``HuberT`` as
        :class:`Huber`).
    aliases : mapping of str to str
        Former names of ``name`` with a note each, accepted by :func:`psi_name` for one
        release with a FutureWarning that gives ``name`` and the note.

    Returns
    -------
    type
        ``cls`` (or the decorator).

    Raises
    ------
    TypeError
        ``cls`` is not a RobustNorm subclass, or has no ``_kernel_params`` for a ``code``.
    ValueError
        If the class name, ``name`` or an alias is registered already, both ``code`` and
        ``spec`` are given, or ``aliases`` without a ``name``.

    Examples
    --------
    >>> NORMS["Huber"].tuning, as_kernel_spec(Huber(b=2.0))
    (('b',), (1, (2.0, 0.0, 0.0, 0.0)))
    """
    if cls is None:
        return lambda c: register(
            c, name=name, tuning=tuning, code=code, spec=spec, aliases=aliases
        )
    if not (isinstance(cls, type) and issubclass(cls, RobustNorm)):
        raise TypeError(f"register: cls must be a RobustNorm subclass, got {cls!r}")
    if code is not None and spec is not None:
        raise ValueError("register: give code or spec, not both")
    if code is not None and not hasattr(cls, "_kernel_params"):
        raise TypeError(f"register: {cls.__name__} has a kernel code but no _kernel_params()")
    if aliases and name is None:
        raise ValueError("register: aliases need a name")
    name = None if name is None else name.lower()
    aliases = {a.lower(): note for a, note in aliases.items()}
    key = cls.__name__
    taken = [n for n in (name, *aliases) if n is not None and (n in _NAMES or n in _ALIASES)]
    if key in _REGISTRY or taken:
        raise ValueError(f"register: {key!r} / {[name, *aliases]!r} is registered already")
    if code is not None:
        spec = lambda norm: (code, norm._kernel_params())  # noqa: E731
    _REGISTRY[key] = NormEntry(cls, tuple(tuning), spec)
    if name is not None:
        _NAMES[name] = cls
    _ALIASES.update({a: (name, note) for a, note in aliases.items()})
    return cls


def psi_names() -> list[str]:
    """The ``psi=`` names, sorted (the least-squares ones and each registered ``name``;
    not the aliases kept for one release).

    Examples
    --------
    >>> psi_names()
    ['hampel_tanh', 'huber', 'identity', 'imq', 'ls', 'none', 'reject']
    """
    return sorted(_NAMES)


def _outside_robustid() -> int:
    """The ``stacklevel`` of the first caller outside the robustid package."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(root):
        frame, level = frame.f_back, level + 1
    return level


def psi_name(psi: str) -> str:
    """The ``psi=`` name ``psi`` stands for: lower-cased, a former alias replaced.

    Parameters
    ----------
    psi : str
        A name of :func:`psi_names` (any case) or an alias of :func:`register`.

    Returns
    -------
    str
        The name, in :func:`psi_names`.

    Raises
    ------
    ValueError
        For an unknown name.

    Warns
    -----
    FutureWarning
        For an alias (``"hampel"``: :class:`HampelTanh`, written ``"hampel_tanh"``, not
        statsmodels' three-part :class:`~statsmodels.robust.norms.Hampel`).

    Examples
    --------
    >>> psi_name("Hampel_Tanh")
    'hampel_tanh'
    """
    key = psi.lower()
    if key in _ALIASES:
        new, note = _ALIASES[key]
        warnings.warn(
            f"psi={psi!r} is {_NAMES[new].__name__}{note}; write psi={new!r} (the alias ends "
            f"in 0.3)",
            FutureWarning,
            stacklevel=_outside_robustid(),
        )
        return new
    if key not in _NAMES:
        raise ValueError(f"psi must be one of {psi_names()} or a RobustNorm, got {psi!r}")
    return key


def _entry(cls: type) -> NormEntry | None:
    """The registry entry of exactly ``cls`` (not of a subclass of a registered class)."""
    entry = _REGISTRY.get(cls.__name__)
    return entry if entry is not None and entry.cls is cls else None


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


def as_norm(psi) -> RobustNorm | None:
    """Resolve the ``psi`` argument used throughout robustid.

    Parameters
    ----------
    psi : None, str or RobustNorm instance
        ``None``, ``"ls"``, ``"none"``, ``"identity"``: least squares (returns None);
        ``"huber"``, ``"hampel_tanh"``, ``"reject"``, ``"imq"``: :class:`Huber`,
        :class:`HampelTanh`, :class:`HardRejection` with the thesis' tuning and
        :class:`IMQ` with ``c = 1.4`` (case-insensitive); any
        :class:`statsmodels.robust.norms.RobustNorm` instance is returned as is.

    Returns
    -------
    RobustNorm or None

    Raises
    ------
    TypeError
        For a RobustNorm class (pass an instance) or any other type.
    ValueError
        For an unknown name.

    Examples
    --------
    >>> as_norm("Huber")
    Huber(b=1.4)
    >>> as_norm("ls") is None
    True
    """
    if psi is None or isinstance(psi, RobustNorm):
        return psi
    if isinstance(psi, str):
        factory = _NAMES[psi_name(psi)]
        return None if factory is None else factory()
    if isinstance(psi, type) and issubclass(psi, RobustNorm):
        raise TypeError(f"psi must be a RobustNorm instance, not the class: pass {psi.__name__}()")
    raise TypeError(f"psi must be None, a name or a RobustNorm instance, got {type(psi).__name__}")


def as_kernel_spec(norm: RobustNorm | None) -> KernelSpec | None:
    """The ``(code, params)`` of ``norm`` for the compiled kernel, or None if it has none.

    The spec is the registered one (:func:`register`): codes 0 identity (None,
    ``LeastSquares``), 1 Huber (also ``HuberT(t)``), 2 HampelTanh, 3 hard rejection (also
    ``TrimmedMean(c)``), 4 IMQ.  Only the exact registered types are mapped (a subclass may
    change ψ); any other norm returns None and uses :func:`psi_weight`.

    Parameters
    ----------
    norm : RobustNorm or None

    Returns
    -------
    tuple (int, tuple of 4 floats) or None

    Examples
    --------
    >>> from statsmodels.robust.norms import HuberT
    >>> as_kernel_spec(HuberT(t=1.345))
    (1, (1.345, 0.0, 0.0, 0.0))
    """
    if norm is None:
        return _IDENTITY_SPEC
    entry = _entry(type(norm))
    return None if entry is None or entry.spec is None else entry.spec(norm)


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
