"""
The open-loop correction versus the thesis' covariance propagation
==================================================================

When the robust PLID down-weights a sample (weight :math:`w < 1`), the *cleaned*
measurement :math:`\\tilde z = H\\hat s + \\tilde\\nu` — largely the filter's own
prediction — replaces the measurement in the transition matrix. The thesis keeps
propagating the covariance as if the measurement noise were the whole error of that
regressor, so after a run of rejected samples the covariance is far too small, good
samples start to look like outliers, and a redescending ψ stops learning: the "local
minimum" of thesis §5.2.

robustid propagates the covariance of the cleaned regressor instead
(:ref:`theory-open-loop`, *beyond the thesis*; ``open_loop_correction=True``, the
default). This script repeats the trial of
the specification: the thesis plant, Hampel's ψ with :math:`r = 4, k = 5`, **40 %**
one-sided outliers of magnitude 1000, a start off by 0.1 in every parameter with
:math:`P(0) = 10` (the thesis' best start), 10 seeds of 2000 samples.
"""

import matplotlib.pyplot as plt
import numpy as np

from robustid import HampelTanh, RobustPLID, esr, metrics
from robustid.data.simulation import simulate, thesis_plant

plant = thesis_plant()
a, b = esr.ab_from_tf(plant)
s0 = np.concatenate([np.zeros(3), esr.theta_from_ab(a, b) + 0.1])  # [x; θa; θb]
seeds = range(10)
settings = {"open-loop correction (robustid)": True, "thesis propagation": False}

errors = {}
for label, correction in settings.items():
    runs = []
    for seed in seeds:
        data = simulate(plant, 2000, epsilon=0.40, magnitude=1000.0, random_state=seed)
        plid = RobustPLID(
            3,
            psi=HampelTanh(r=4.0, k=5.0),
            R=0.02,
            Q=0.02,
            x0=s0,
            P0=10.0,
            open_loop_correction=correction,
        )
        history = plid.run(data.z, data.u)
        runs.append(metrics.parameter_error(history.theta, data.theta))
    errors[label] = np.array(runs)

# %%
# Median error over the seeds (line) with the inter-quartile band, and the final error
# of every seed. Without the correction most seeds stay at :math:`\log_{10}` error
# :math:`\approx 0` (the estimate is as large as its error); with it they converge.

fig, (ax_t, ax_f) = plt.subplots(1, 2, figsize=(10, 4), width_ratios=(3, 1), sharey=True)
for i, (label, err) in enumerate(errors.items()):
    q25, q50, q75 = np.percentile(err, [25, 50, 75], axis=0)
    k = np.arange(err.shape[1])
    ax_t.plot(k, q50, color=f"C{i}", label=label)
    ax_t.fill_between(k, q25, q75, color=f"C{i}", alpha=0.25)
    ax_f.plot(
        np.full(len(seeds), i) + np.linspace(-0.15, 0.15, len(seeds)),
        err[:, -1],
        "o",
        color=f"C{i}",
    )
ax_t.set(
    xlabel="sample k",
    ylabel=r"$\log_{10}\|\hat\theta-\theta\|/\|\theta\|$",
    title="Hampel robust PLID, 40 % one-sided outliers",
)
ax_t.legend()
ax_f.set(
    xticks=[0, 1],
    xticklabels=["corrected", "thesis"],
    xlim=(-0.5, 1.5),
    title="final error, 10 seeds",
)
for ax in (ax_t, ax_f):
    ax.grid(alpha=0.3)
fig.tight_layout()

for label, err in errors.items():
    print(f"{label:<34} median final log10 error {np.median(err[:, -1]):+.2f}")
