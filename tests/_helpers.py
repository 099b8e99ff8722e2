"""The per-sample reference path, written once for every test that compares with it."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from robustid.online.history import RunHistory


class Reference(NamedTuple):
    """What the loop saw at every sample ``k`` (filterpy's ``batch_filter`` order)."""

    means: np.ndarray  #: (N, dim_x, 1) after ``update(zs[k])``
    covs: np.ndarray  #: (N, dim_x, dim_x)
    means_p: np.ndarray  #: (N, dim_x, 1) after ``predict(us[k])``
    covs_p: np.ndarray  #: (N, dim_x, dim_x)
    theta: np.ndarray  #: (N, n_theta) ``f.theta`` after the update
    weight: np.ndarray  #: (N,) ``f.weight`` after the update (1 without one)
    history: RunHistory | None  #: what ``RobustPLID.run`` records (``history=True``)

    @property
    def batch(self):
        """``(means, covs, means_p, covs_p)``, as ``batch_filter`` returns them."""
        return self[:4]


def python_loop(f, zs, us, *, history: bool = False) -> Reference:
    """``for z, u in zip(zs, us): f.update(z); f.predict(u)``, recording every step
    (``f.update(z, u)`` for a structure with direct feedthrough, which needs ``u[k]``).

    The estimator advances in place; warnings are the caller's to filter.
    """
    N, d = len(zs), f.x.shape[0]
    means, means_p = np.zeros((N, d, 1)), np.zeros((N, d, 1))
    covs, covs_p = np.zeros((N, d, d)), np.zeros((N, d, d))
    theta = np.zeros((N, np.size(f.theta)))
    weight = np.ones(N)
    hist = RunHistory.empty(N, f.structure.n_theta) if history else None
    for k in range(N):
        if f.structure.feedthrough:
            f.update(zs[k], us[k])
        else:
            f.update(zs[k])
        means[k], covs[k] = f.x, f.P
        theta[k], weight[k] = f.theta, getattr(f, "weight", 1.0)
        if hist is not None:
            hist.record(k, f)
        f.predict(us[k])
        means_p[k], covs_p[k] = f.x, f.P
    return Reference(means, covs, means_p, covs_p, theta, weight, hist)


#: The plant of the thin-input records: order 3, delay 1, an offset.
THIN_PLANT = ([-1.5, 0.8, -0.15], [0.3, 0.2, 0.1], 2.0)


def periodic_record(seed: int, n_samples: int = 1800, lines=(1, 2, 3, 5), period: int = 40,
                    noise: float = 0.03):
    """A thin input (a periodic multisine of few spectral lines: harmonics ``lines`` of
    ``period``, random phases) through :data:`THIN_PLANT`, white output noise of
    ``noise`` times the output's spread. Returns ``(u, y)``."""
    from robustid import esr
    from robustid.validation import simulate

    rng = np.random.default_rng(seed)
    k = np.arange(n_samples)
    u = sum(np.cos(2 * np.pi * h * k / period + p)
            for h, p in zip(lines, rng.uniform(0.0, 2.0 * np.pi, len(lines)), strict=True))
    a, b, c = THIN_PLANT
    y = simulate(esr.Structure(3, delay=1, offset=True), [*a, *b, c], u)
    return u, y + noise * np.std(y) * rng.normal(size=n_samples)
