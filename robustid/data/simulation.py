r"""Simulated data for the thesis' study (:ref:`theory-study`, thesis T 143–151).

The plant is run in the observable canonical form of :ref:`theory-conventions`,

.. math::

    x[k+1] = A x[k] + \theta_b u[k] + w[k], \qquad
    z[k] = x_n[k] + v[k],

with white Gaussian input, state noise on every state and a contaminated measurement
noise ``v``: each sample is an outlier independently with probability ``ε``, either
symmetric (a Gaussian of a much larger variance) or one-sided (a fixed magnitude, the
thesis' worst case), optionally a burst of consecutive outliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from .._checks import (
    as_signal,
    check_fraction,
    check_nonnegative,
)
from ..model import esr

__all__ = ["thesis_plant", "intro_plant", "SimulationData", "simulate", "contaminate"]

NOISE_MODELS = ("one-sided", "symmetric")


def thesis_plant(dt: float = 1.0) -> control.TransferFunction:
    """The thesis' plant ``H(z) = z² / (z³ − 1.8 z² + 1.3 z − 0.4)`` (:ref:`theory-study`, DC gain
    10).

    Examples
    --------
    >>> round(float(thesis_plant().dcgain()), 10)
    10.0
    """
    return esr.tf_from_ab([-1.8, 1.3, -0.4], [1.0, 0.0, 0.0], dt=dt)


def intro_plant(dt: float = 1.0) -> control.TransferFunction:
    """The introduction's example ``y[k+1] = 0.8 y[k] + 0.6 u[k]``, i.e. ``0.6 / (z − 0.8)``.

    Examples
    --------
    >>> intro_plant().den[0][0]
    array([ 1. , -0.8])
    """
    return esr.tf_from_ab([-0.8], [0.6], dt=dt)


@dataclass(frozen=True)
class SimulationData:
    """One simulated record (arrays of length ``N``, states ``(N, n)``).

    Attributes
    ----------
    u, y, z, v : ndarray (N,)
        Input, noise-free output ``x_n``, measurement ``y + v`` and measurement noise.
    x : ndarray (N, n)
        Observable-canonical states ``x[k]``.
    outliers : ndarray of bool (N,)
        True where ``v[k]`` was drawn from the contaminating distribution.
    tf : control.TransferFunction
        The simulated plant; ``a``, ``b`` and ``theta = [a, b]`` its coefficients.

    Examples
    --------
    >>> data = simulate(thesis_plant(), 100, random_state=0)
    >>> data.theta
    array([-1.8,  1.3, -0.4,  1. ,  0. ,  0. ])
    >>> data.esr_state.shape
    (100, 9)
    """

    u: np.ndarray
    y: np.ndarray
    z: np.ndarray
    v: np.ndarray
    x: np.ndarray
    outliers: np.ndarray
    tf: control.TransferFunction

    @property
    def a(self) -> np.ndarray:
        return esr.ab_from_tf(self.tf)[0]

    @property
    def b(self) -> np.ndarray:
        return esr.ab_from_tf(self.tf)[1]

    @property
    def theta(self) -> np.ndarray:
        """True parameters ``[a1 … an, b1 … bn]``."""
        return np.concatenate(esr.ab_from_tf(self.tf))

    @property
    def esr_state(self) -> np.ndarray:
        """True extended states ``[x; θa; θb]``, shape (N, 3n)."""
        theta = esr.theta_from_ab(*esr.ab_from_tf(self.tf))
        return np.hstack([self.x, np.broadcast_to(theta, (self.x.shape[0], theta.size))])


def _generator(random_state) -> np.random.Generator:
    if isinstance(random_state, np.random.Generator):
        return random_state
    if random_state is None or isinstance(
        random_state, int | np.integer | np.random.SeedSequence
    ):
        return np.random.default_rng(random_state)
    raise TypeError(
        "random_state must be None, an int seed or a numpy.random.Generator, "
        f"got {random_state!r}"
    )


def contaminate(
    n_samples: int,
    *,
    noise: str = "one-sided",
    noise_variance: float = 0.02,
    epsilon: float = 0.0,
    magnitude: float = 1000.0,
    outlier_variance: float | None = None,
    outlier_start: int = 0,
    burst: tuple[int, int] | None = None,
    random_state=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw contaminated measurement noise ``v`` and its outlier mask (:ref:`theory-study`).

    * symmetric: ``v ~ (1−ε) N(0, σ²) + ε N(0, σ_o²)``, ``σ_o² = 10⁶ σ²`` by default;
    * one-sided: ``v ~ (1−ε) N(0, σ²) + ε δ_magnitude``.

    Each sample with index ``>= outlier_start`` is an outlier with probability ``ε``;
    every sample in ``burst = (start, stop)`` is one.

    Returns
    -------
    v : ndarray (N,)
    outliers : ndarray of bool (N,)

    Examples
    --------
    >>> v, bad = contaminate(1000, epsilon=0.1, random_state=0)
    >>> bool(np.all(v[bad] == 1000.0)), 50 < int(bad.sum()) < 150
    (True, True)
    """
    if noise not in NOISE_MODELS:
        raise ValueError(f"noise must be one of {NOISE_MODELS}, got {noise!r}")
    sigma2 = check_nonnegative(noise_variance, "noise_variance")
    eps = check_fraction(epsilon, "epsilon", low_open=False)
    magnitude = float(magnitude)
    if not np.isfinite(magnitude):
        raise ValueError(f"magnitude must be finite, got {magnitude}")
    outlier_var = 1e6 * sigma2 if outlier_variance is None else outlier_variance
    outlier_var = check_nonnegative(outlier_var, "outlier_variance")
    gen = _generator(random_state)
    v = gen.normal(0.0, np.sqrt(sigma2), n_samples)
    bad = gen.random(n_samples) < eps
    bad[: max(0, int(outlier_start))] = False
    if burst is not None:
        start, stop = (int(i) for i in burst)
        if not 0 <= start <= stop:
            raise ValueError(f"burst must be (start, stop) with 0 <= start <= stop, got {burst}")
        bad[start:stop] = True
    if noise == "one-sided":
        v[bad] = magnitude
    else:
        v[bad] = gen.normal(0.0, np.sqrt(outlier_var), int(bad.sum()))
    return v, bad


def simulate(
    plant: control.TransferFunction,
    n_samples: int,
    *,
    u=None,
    input_variance: float = 2.0,
    state_noise: float = 0.02,
    x0_variance: float = 0.1,
    random_state=None,
    **noise_options,
) -> SimulationData:
    """Simulate a SISO discrete plant with state noise and contaminated measurements.

    Parameters
    ----------
    plant : control.TransferFunction
        Strictly proper discrete plant (e.g. :func:`thesis_plant`).
    n_samples : int
        Number of samples ``N``.
    u : array_like (N,), optional
        Input; white Gaussian of variance ``input_variance`` by default.
    input_variance, state_noise, x0_variance : float
        Variance of the default input, of the state noise on every state and of the
        initial states (:ref:`theory-study`: 2.0, 0.02, 0.1).
    random_state : int, Generator or None
        Seed or generator; the same seed gives the same record.
    **noise_options
        Passed to :func:`contaminate` (``noise``, ``noise_variance``, ``epsilon``,
        ``magnitude``, ``outlier_variance``, ``outlier_start``, ``burst``).

    Returns
    -------
    SimulationData

    Examples
    --------
    >>> data = simulate(thesis_plant(), 500, epsilon=0.05, random_state=3)
    >>> data.z.shape, data.x.shape
    ((500,), (500, 3))
    """
    if not isinstance(plant, control.TransferFunction):
        raise TypeError(f"plant must be a control.TransferFunction, got {type(plant).__name__}")
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
        raise TypeError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be an integer >= 1, got {n_samples}")
    a, b = esr.ab_from_tf(plant)
    n = a.size
    theta = esr.theta_from_ab(a, b)
    gen = _generator(random_state)
    if u is None:
        u = gen.normal(0.0, np.sqrt(check_nonnegative(input_variance, "input_variance")), n_samples)
    else:
        u = as_signal(u, "u", allow_nan=False)
        if u.size != n_samples:
            raise ValueError(f"u must have n_samples = {n_samples} entries, got {u.size}")
    w = gen.normal(0.0, np.sqrt(check_nonnegative(state_noise, "state_noise")), (n_samples, n))
    x = np.zeros((n_samples, n))
    x[0] = gen.normal(0.0, np.sqrt(check_nonnegative(x0_variance, "x0_variance")), n)
    A = esr.shift_matrix(n)
    A[:, n - 1] += theta[:n]
    for k in range(n_samples - 1):
        x[k + 1] = A @ x[k] + theta[n:] * u[k] + w[k]
    y = x[:, n - 1].copy()
    v, bad = contaminate(n_samples, random_state=gen, **noise_options)
    return SimulationData(u=u, y=y, z=y + v, v=v, x=x, outliers=bad, tf=plant)
