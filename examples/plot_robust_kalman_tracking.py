"""
RobustKalmanFilter as a drop-in for target tracking
===================================================

:class:`robustid.RobustKalmanFilter` is a subclass of ``filterpy.kalman.KalmanFilter``
with the Masreliez–Martin robust measurement update (thesis T 108–115): the innovation
is whitened with the Cholesky factor of its covariance :math:`S` and ψ is applied per
component. Everything else — constructor, ``F``, ``H``, ``Q``, ``R``, ``predict``,
``batch_filter``, ``rts_smoother``, ``Saver`` — is filterpy's, so existing code switches
by changing one name.

The setting of ``benchmarks/tracking.py``: a constant-velocity target in the plane
(``dt = 0.1``, white acceleration of variance ``q = 0.1``), its position measured with
variance ``r = 10`` per axis; 5 % of the measurements are gross outliers, 50 to 100
noise standard deviations off per axis. At step 300 the target changes its velocity by
10 m/s, a manoeuvre the model does not know.

Compared: filterpy's ``KalmanFilter``, and ``RobustKalmanFilter`` with Huber's ψ,
``psi="imq"`` (the WoLF-IMQ filter's update) and Hampel's redescending ψ, with its rejection
guard (on by default) and without it (``max_rejections=None``). Hampel's ψ gives the
outliers no influence at all — and, without the guard, after the manoeuvre the good
measurements neither: the filter has lost the track for good. With the guard it notices
the run of rejected measurements, warns (:class:`robustid.DivergenceWarning`) and
re-acquires from that run.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.linalg import block_diag

from robustid import DivergenceWarning, RobustKalmanFilter

rng = np.random.default_rng(2)
dt, q, r, n_steps, manoeuvre_at = 0.1, 0.1, 10.0, 600, 300

F1 = np.array([[1.0, dt], [0.0, 1.0]])
F = block_diag(F1, F1)  # state [x, vx, y, vy]
H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
Q = block_diag(*[Q_discrete_white_noise(2, dt, q)] * 2)
G = block_diag(*[np.array([[0.5 * dt**2], [dt]])] * 2)  # Q = G Gᵀ q

truth = np.zeros((n_steps, 4))
x = np.array([0.0, 3.0, 0.0, 2.0])
for k in range(n_steps):
    if k == manoeuvre_at:
        x = x + [0.0, 6.0, 0.0, -8.0]
    x = F @ x + G @ rng.normal(0.0, np.sqrt(q), 2)
    truth[k] = x
positions = truth[:, [0, 2]]
zs = positions + rng.normal(0.0, np.sqrt(r), (n_steps, 2))
bad = rng.random(n_steps) < 0.05
size = rng.uniform(50.0, 100.0, (bad.sum(), 2)) * rng.choice([-1.0, 1.0], (bad.sum(), 2))
zs[bad] = positions[bad] + size * np.sqrt(r)


def make(filter_class, **kwargs):
    """The same constant-velocity filter, built with filterpy's or robustid's class."""
    kf = filter_class(dim_x=4, dim_z=2, **kwargs)
    kf.F, kf.H, kf.Q = F, H, Q
    kf.R *= r
    kf.x = np.array([[zs[0, 0]], [0.0], [zs[0, 1]], [0.0]])
    kf.P = np.diag([r, 10.0, r, 10.0])  # P0 as large as the start's error
    return kf


filters = {
    "filterpy KalmanFilter": make(KalmanFilter),
    "Huber": make(RobustKalmanFilter, psi="huber"),
    "WoLF-IMQ": make(RobustKalmanFilter, psi="imq"),
    "Hampel, guard": make(RobustKalmanFilter, psi="hampel_tanh"),
    "Hampel, no guard": make(RobustKalmanFilter, psi="hampel_tanh", max_rejections=None),
}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always", DivergenceWarning)
    # filterpy 2.0 batch_filter wants column measurements, shape (N, dim_z, 1)
    estimates = {
        name: kf.batch_filter(zs[:, :, None])[0][:, [0, 2], 0] for name, kf in filters.items()
    }
for w in caught:
    print(w.message)

fig, (ax_xy, ax_err) = plt.subplots(1, 2, figsize=(11, 4.5))
ax_xy.plot(*zs.T, ".", ms=2, color="0.6", label="measurements")
ax_xy.plot(*positions.T, color="k", lw=1, label="truth")
for name, est in estimates.items():
    ax_xy.plot(*est.T, lw=1, label=name)
    ax_err.semilogy(np.linalg.norm(est - positions, axis=1), lw=0.8, label=name)
ax_xy.set(xlabel="x (m)", ylabel="y (m)", title="trajectory (outliers off the plot)")
lo, hi = positions.min(axis=0) - 30.0, positions.max(axis=0) + 30.0
ax_xy.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
ax_xy.legend(fontsize="small")
ax_err.axvline(manoeuvre_at, color="0.5", ls="--", lw=0.8)
ax_err.set(xlabel="step", ylabel="position error (m)", title="error (manoeuvre dashed)")
ax_err.legend(fontsize="small")
for ax in (ax_xy, ax_err):
    ax.grid(alpha=0.3)
fig.tight_layout()

before, after = slice(50, manoeuvre_at), slice(manoeuvre_at + 50, n_steps)
print(f"{'RMS position error (m)':<24} {'before':>8} {'after':>8}   (the manoeuvre ± 50 steps)")
for name, est in estimates.items():
    err2 = np.sum((est - positions) ** 2, axis=1)
    print(f"{name:<24} {np.sqrt(err2[before].mean()):8.2f} {np.sqrt(err2[after].mean()):8.2f}")
