"""The constants ``(A, B, p)`` of Hampel's optimal tanh ψ from ``(r, k)`` (:eq:`hampel-tanh`).

Hampel, Rousseeuw & Ronchetti (1981): for rejection point ``r`` and change-of-variance
bound ``k`` the tanh branch ``c tanh(d (r - |x|))`` of :class:`robustid.HampelTanh` has
``c = sqrt(A (k-1))``, ``d = ½ sqrt((k-1) B² / A)`` with ``A = E_Φ[ψ²]``, ``B = E_Φ[ψ']``
under the standard normal and the corner ``p`` fixed by continuity. The moments are
integrals (scipy ``quad``), the corner and rate bracketed roots (``brentq``).
"""

from __future__ import annotations

import functools
import math

from scipy import integrate, optimize

__all__ = ["solve_tanh"]


def _phi(x: float) -> float:
    """Standard normal density."""
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


_QUAD = {"epsabs": 1e-15, "epsrel": 1e-13, "limit": 200}


def _tanh_moments(p: float, d: float, r: float) -> tuple[float, float, float]:
    """``(c, A, B)`` of the tanh ψ with corner ``p``, rate ``d`` and height ``c`` from continuity.

    ``c = p / tanh(d (r - p))`` makes ψ continuous at ``p``; ``A = E_Φ[ψ²]`` and
    ``B = E_Φ[ψ']`` (the tanh branch contributes ``ψ' = -c d sech²``), with the linear part
    in closed form: ``∫_{-p}^{p} x² dΦ = erf(p/√2) - 2 p φ(p)``, ``∫_{-p}^{p} dΦ = erf(p/√2)``.
    """
    c = p / math.tanh(d * (r - p))
    mass = math.erf(p / math.sqrt(2.0))
    a_tail = integrate.quad(lambda x: (c * math.tanh(d * (r - x))) ** 2 * _phi(x), p, r, **_QUAD)
    b_tail = integrate.quad(
        lambda x: c * d * (1.0 - math.tanh(d * (r - x)) ** 2) * _phi(x), p, r, **_QUAD
    )
    return c, mass - 2.0 * p * _phi(p) + 2.0 * a_tail[0], mass - 2.0 * b_tail[0]


def _rate_for_corner(p: float, r: float) -> float:
    """The rate ``d`` for which ``c / (2 d) = A / B``, the ratio of the two defining equations.

    ``c² = (k-1) A`` and ``2 c d = (k-1) B`` (from ``c = sqrt(A (k-1))``,
    ``d = ½ sqrt((k-1) B² / A)``) give ``c B = 2 d A`` independently of ``k``.  The
    residual is positive as ``d → 0`` (``c → ∞``) and negative as ``d → ∞`` (``c → p``).
    """

    def residual(log_d: float) -> float:
        d = math.exp(log_d)
        c, a, b = _tanh_moments(p, d, r)
        return c * b - 2.0 * d * a

    return math.exp(optimize.brentq(residual, -15.0, 6.0, xtol=1e-14))


def _k_for_corner(p: float, r: float) -> float:
    """The change-of-variance bound ``k = 1 + c² / A`` of the solution with corner ``p``."""
    c, a, _ = _tanh_moments(p, _rate_for_corner(p, r), r)
    return 1.0 + c * c / a


@functools.lru_cache(maxsize=64)
def solve_tanh(r: float, k: float) -> tuple[float, float, float]:
    """``(A, B, p)`` of Hampel's tanh estimator for rejection point ``r`` and bound ``k``.

    For fixed ``r`` the solutions form a one-parameter family indexed by the corner ``p``:
    the rate follows from :func:`_rate_for_corner` and ``k(p) = 1 + c²/A`` increases from
    ``k_min(r)`` (``p → 0``) to infinity (``p → r``), so ``k(p) = k`` is a bracketed root.

    Examples
    --------
    >>> [round(v, 6) for v in solve_tanh(4.0, 5.0)]
    [0.857044, 0.911135, 1.803134]
    """
    p_lo, p_hi = 1e-3 * r, (1.0 - 1e-4) * r
    k_lo, k_hi = _k_for_corner(p_lo, r), _k_for_corner(p_hi, r)
    if not k_lo < k < k_hi:
        raise ValueError(
            f"k: Hampel's tanh estimator with r={r!r} exists (numerically) only for "
            f"{k_lo:.4g} < k < {k_hi:.4g}, got k={k!r}"
        )
    p = optimize.brentq(lambda q: _k_for_corner(q, r) - k, p_lo, p_hi, xtol=1e-14)
    _, a, b = _tanh_moments(p, _rate_for_corner(p, r), r)
    return a, b, p
