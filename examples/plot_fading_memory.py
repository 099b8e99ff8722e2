"""
Time-varying parameters: fading memory
======================================

With constant parameters the parameter covariance of the PLID shrinks like :math:`1/k`
and the identifier eventually stops adapting. Block fading (thesis T 17,
``fading=λ``) divides the parameter block of :math:`P` by :math:`\\lambda` at every step,
a memory of about :math:`1/(1-\\lambda)` samples.

Here the plant changes abruptly at sample 1500 from the thesis plant to
:math:`z^2 / (z^3 - 1.5 z^2 + 0.8 z - 0.2)`, with 5 % one-sided outliers of magnitude
1000 throughout (and 30 missing samples, NaN, for good measure). Three Hampel robust
PLIDs: no adaptation, block fading :math:`\\lambda = 0.99`, and a parameter random walk
``Q_theta = 1e-4`` instead.

Without adaptation the estimate stays near the old plant. With fading or the random walk
it moves to the new plant, but slowly and noisily — an abrupt change of this size is a
hard case for any recursive estimator with memory; when the time of a change is known
(or detected from a run of large innovations), starting a fresh identifier is faster.
The outliers stay rejected throughout.
"""

import matplotlib.pyplot as plt
import numpy as np

from robustid import RobustPLID, esr, metrics
from robustid.data.simulation import contaminate, thesis_plant

rng = np.random.default_rng(7)
n_samples, switch = 3000, 1500
plants = [thesis_plant(), esr.tf_from_ab([-1.5, 0.8, -0.2], [1.0, 0.0, 0.0])]
truth = np.array([np.concatenate(esr.ab_from_tf(p)) for p in plants])
realisations = [esr.canonical_ss(*esr.ab_from_tf(p)) for p in plants]

# simulate the switching plant in its observable canonical form (theory page, model conventions)
u = rng.normal(0.0, np.sqrt(2.0), n_samples)
x = np.zeros((n_samples, 3))
for k in range(n_samples - 1):
    ss = realisations[int(k >= switch)]
    x[k + 1] = ss.A @ x[k] + ss.B[:, 0] * u[k] + rng.normal(0.0, np.sqrt(0.02), 3)
v, outliers = contaminate(n_samples, epsilon=0.05, magnitude=1000.0, random_state=rng)
z = x[:, -1] + v
z[rng.choice(n_samples, 30, replace=False)] = np.nan  # missing samples

fig, ax = plt.subplots(figsize=(8, 4))
settings = {
    "no adaptation": {},
    "fading λ = 0.99": {"fading": 0.99},
    "random walk Q_theta = 1e-4": {"Q_theta": 1e-4},
}
for label, options in settings.items():
    plid = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02, **options)
    history = plid.run(z, u)
    err = np.concatenate(
        [
            metrics.parameter_error(history.theta[:switch], truth[0]),
            metrics.parameter_error(history.theta[switch:], truth[1]),
        ]
    )
    ax.plot(err, lw=0.9, label=label)
    print(
        f"{label:<28} error before the switch {err[switch - 1]:+.2f}, "
        f"300 samples after {err[switch + 300]:+.2f}, final {err[-1]:+.2f} "
        f"({plid.n_missing} missing samples)"
    )
ax.axvline(switch, color="0.5", ls=":")
ax.set(
    xlabel="sample k",
    ylabel=r"$\log_{10}\|\hat\theta-\theta\|/\|\theta\|$",
    title="plant change at k = 1500, 5 % outliers",
)
ax.legend()
ax.grid(alpha=0.3)
fig.tight_layout()
