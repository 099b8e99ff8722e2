"""
PLID versus robust PLID on the thesis plant
===========================================

The thesis' plant :math:`H(z) = z^2 / (z^3 - 1.8 z^2 + 1.3 z - 0.4)` (stable, DC gain 10),
white Gaussian input of variance 2, state noise :math:`N(0, 0.02)` on every state, and
measurement noise :math:`v = (1-\\varepsilon) N(0, 0.02) + \\varepsilon \\cdot 1000`: 5 %
of the samples are one-sided outliers of magnitude 1000 (the thesis' worst case).

The non-robust (stochastic) PLID is knocked off by the first outlier and never recovers —
its breakdown point is 0 %. The robust PLID with the thesis' three ψ functions converges
as if there were no outliers.
"""

import matplotlib.pyplot as plt
import numpy as np

from robustid import PLID, RobustPLID, metrics
from robustid.data.simulation import simulate, thesis_plant

data = simulate(thesis_plant(), 2000, epsilon=0.05, magnitude=1000.0, random_state=4)
options = dict(R=0.02, Q=0.02, P0=1e3)
identifiers = {
    "non-robust PLID": PLID(3, **options),
    "Huber (b = 1.4)": RobustPLID(3, psi="huber", **options),
    "Hampel tanh (r = 4, k = 5)": RobustPLID(3, psi="hampel_tanh", **options),
    "hard rejection (b = 1.4)": RobustPLID(3, psi="reject", **options),
}
histories = {name: plid.run(data.z, data.u) for name, plid in identifiers.items()}

# %%
# The measurements, and the log10 normalised parameter error of each identifier.

fig, (ax_z, ax_e) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, height_ratios=(1, 2))
k = np.arange(data.z.size)
ax_z.plot(k, data.z, lw=0.6, color="0.4")
ax_z.set(ylabel="z[k]", yscale="symlog", title="measurements: 5 % outliers of 1000")
for name, history in histories.items():
    ax_e.plot(k, metrics.parameter_error(history.theta, data.theta), label=name)
ax_e.set(xlabel="sample k", ylabel=r"$\log_{10}\|\hat\theta-\theta\|/\|\theta\|$")
ax_e.legend()
for ax in (ax_z, ax_e):
    ax.grid(alpha=0.3)
fig.tight_layout()

# %%
# The final estimates as python-control transfer functions.

print("true plant:", data.tf)
for name, plid in identifiers.items():
    print(f"{name}: a = {np.round(plid.a, 3)}, b = {np.round(plid.b, 3)}")
