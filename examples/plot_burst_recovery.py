"""
Recovery from a burst of outliers
=================================

Thesis §5.4: no outliers for the first 100 samples, so that the identifiers settle,
then **100 samples of nothing but outliers** (magnitude 1000), then clean data again;
five seeds.

* The non-robust PLID is thrown to an error of order 1 by the burst and crawls back only
  very slowly: its covariance has collapsed, so the clean data after the burst carry
  little weight.
* The Huber PLID is pulled away during the burst, since every sample keeps a bounded
  influence. The thesis reports that it comes back afterwards; here it does so on some
  seeds within the 2000 samples and stalls near the burst's error on the others.
* The Hampel PLID ignores the burst — its error stays flat, the weights are zero — and
  resumes improving as soon as the burst ends: with zero weights its covariance grew
  during the burst instead of shrinking.
"""

import matplotlib.pyplot as plt
import numpy as np

from robustid import PLID, RobustPLID, metrics
from robustid.data.simulation import simulate, thesis_plant

burst = (100, 200)
seeds = range(5)
options = dict(R=0.02, Q=0.02, P0=1e3)
makers = {
    "non-robust PLID": lambda: PLID(3, **options),
    "Huber (b = 1.4)": lambda: RobustPLID(3, psi="huber", **options),
    "Hampel tanh (r = 4, k = 5)": lambda: RobustPLID(3, psi="hampel_tanh", **options),
}
errors = {name: [] for name in makers}
weights = {}
for seed in seeds:
    data = simulate(thesis_plant(), 2000, burst=burst, magnitude=1000.0, random_state=seed)
    for name, make in makers.items():
        history = make().run(data.z, data.u)
        errors[name].append(metrics.parameter_error(history.theta, data.theta))
        weights.setdefault(name, history.weight)  # the first seed's weights

fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True, height_ratios=(2, 1))
k = np.arange(2000)
for col, name in enumerate(makers):
    ax_e, ax_w = axes[:, col]
    for err in errors[name]:
        ax_e.plot(k, err, lw=0.8)
    ax_w.plot(k, weights[name], lw=0.6, color="0.3")
    ax_e.set(title=name, ylim=(-2.5, 1.0))
    ax_w.set(xlabel="sample k", ylim=(-0.05, 1.05))
    for ax in (ax_e, ax_w):
        ax.axvspan(*burst, color="C3", alpha=0.15)
        ax.grid(alpha=0.3)
axes[0, 0].set_ylabel(r"$\log_{10}\|\hat\theta-\theta\|/\|\theta\|$")
axes[1, 0].set_ylabel("weight w[k] (seed 0)")
fig.tight_layout()

for name, errs in errors.items():
    e = np.array(errs)
    print(
        f"{name:<28} median error before the burst {np.median(e[:, 99]):+.2f}, "
        f"at its end {np.median(e[:, 199]):+.2f}, at k = 1999 {np.median(e[:, -1]):+.2f}"
    )
