"""
Choosing a ψ
============

The robust PLID bounds the normalised innovation :math:`r = \\nu / \\sqrt{S}` with an
influence function ψ and weights the covariance update with :math:`w = \\psi(r)/r`. The
thesis' three: Huber (monotone), Hampel's optimal tanh and hard rejection (both
redescending). Any statsmodels ``RobustNorm`` works too — here Tukey's biweight.

First the functions themselves.
"""

import matplotlib.pyplot as plt
import numpy as np
from statsmodels.robust.norms import TukeyBiweight

from robustid import HampelTanh, HardRejection, Huber, RobustPLID, metrics
from robustid.data.simulation import simulate, thesis_plant

norms = {
    "least squares": None,
    "Huber b=1.4": Huber(1.4),
    "Hampel tanh r=4, k=5": HampelTanh(4.0, 5.0),
    "hard rejection b=1.4": HardRejection(1.4),
    "hard rejection b=3": HardRejection(3.0),
    "Tukey biweight c=4.685": TukeyBiweight(4.685),
}

r = np.linspace(-7, 7, 1401)
fig, (ax_psi, ax_w) = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
for label, norm in norms.items():
    ax_psi.plot(r, r if norm is None else norm.psi(r), label=label)
    ax_w.plot(r, np.ones_like(r) if norm is None else norm.weights(r), label=label)
ax_psi.set(xlabel="r", ylabel=r"$\psi(r)$", ylim=(-3.2, 3.2))
ax_w.set(xlabel="r", ylabel=r"$w(r) = \psi(r)/r$", ylim=(-0.05, 1.1))
ax_psi.legend(fontsize="small")
for ax in (ax_psi, ax_w):
    ax.grid(alpha=0.3)
fig.tight_layout()

# %%
# Their effect: final parameter error after 2000 samples of the thesis plant over the
# thesis' contamination levels (one-sided outliers of 1000; median of 3 seeds; the
# default start ``x0 = 0``, ``P0 = 1e3``). Least squares breaks down at the first
# level; the bounded ψ stay near :math:`10^{-1.5}`. Hard rejection at ``b = 1.4``
# discards about 16 % of the *good* samples too, which shows at low contamination.

levels = [0.0, 0.01, 0.05, 0.10, 0.15]
seeds = range(3)
final = {label: np.zeros((len(levels), len(seeds))) for label in norms}
for i, eps in enumerate(levels):
    for j, seed in enumerate(seeds):
        data = simulate(thesis_plant(), 2000, epsilon=eps, magnitude=1000.0, random_state=seed)
        for label, norm in norms.items():
            plid = RobustPLID(3, psi=norm, R=0.02, Q=0.02, P0=1e3)
            plid.run(data.z, data.u, history=False)
            final[label][i, j] = metrics.parameter_error(plid.theta, data.theta)

fig, ax = plt.subplots(figsize=(7, 4))
for label, err in final.items():
    ax.plot(100 * np.array(levels), np.median(err, axis=1), "o-", label=label)
ax.set(
    xlabel="outliers (%)",
    ylabel=r"final $\log_{10}\|\hat\theta-\theta\|/\|\theta\|$",
    title="effect of ψ on the thesis plant",
)
ax.legend(fontsize="small")
ax.grid(alpha=0.3)
fig.tight_layout()

# %%
# Rules of thumb (see the user guide): Hampel's ψ with a robust start is the default
# recommendation; Huber when no robust start is available and contamination is light;
# hard rejection with ``b`` of 2.5–3.5 rather than the thesis' 1.4.

for label, err in final.items():
    print(f"{label:<24}", "  ".join(f"{e:+.2f}" for e in np.median(err, axis=1)))
