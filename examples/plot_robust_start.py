"""
The robust start at 40 % contamination
======================================

With 40 % one-sided outliers of magnitude 1000, the robust PLID from the classic Kalman
start (:math:`\\hat s_0 = 0`, :math:`P_0 = 10^3`) depends on luck in the transient: bad
predictions and bad measurements are indistinguishable, and Hampel's redescending ψ may
reject the good samples too (thesis §5.2). The thesis found convergence at 40 % only
from a start close to the truth with a small :math:`P_0`, and proposed computing such a
start offline with LTS. :func:`robustid.initial_guess` does it on a first window (here
300 samples):

1. screen gross sample-wise outliers with a rolling median/MAD
   (:func:`robustid.screen_outliers`);
2. fit the ARX rows built from unflagged samples with least trimmed squares
   (:class:`robustid.LTS`), and refine the parameters by two-stage least squares with
   lagged inputs as instruments (the ARX equation error is coloured, so least squares
   and LTS are biased);
3. reconstruct the state after the window and return ``x0``, ``P0`` and a robust
   estimate of ``R`` (an :class:`robustid.robust.offline.InitialGuess`).

The robust PLID then continues from sample 300 with that start. :func:`robustid.identify`
wraps the whole procedure for a recorded data set (start on the whole record, a robust
PLID pass, and a final pass with the flagged samples missing).
"""

import matplotlib.pyplot as plt
import numpy as np

from robustid import RobustPLID, identify, initial_guess, metrics
from robustid.data.simulation import simulate, thesis_plant

window, n_samples, order = 300, 2000, 3
seeds = range(5)
labels = (
    "default start (x0 = 0, P0 = 1e3)",
    "initial_guess on 300 samples, then online",
    "identify() on the whole record",
)
errors = {label: [] for label in labels}
for seed in seeds:
    data = simulate(thesis_plant(), n_samples, epsilon=0.40, magnitude=1000.0, random_state=seed)
    default = RobustPLID(order, psi="hampel_tanh", R=0.02, Q=0.02, P0=1e3)
    history = default.run(data.z, data.u)
    errors[labels[0]].append(metrics.parameter_error(history.theta, data.theta))

    guess = initial_guess(data.u[:window], data.z[:window], order, random_state=seed)
    started = RobustPLID(order, psi="hampel_tanh", R=guess.R, Q=0.02, x0=guess.x0, P0=guess.P0)
    history = started.run(data.z[window:], data.u[window:])
    start_error = metrics.parameter_error(np.concatenate([guess.a, guess.b]), data.tf)
    errors[labels[1]].append(
        np.concatenate(
            [np.full(window, start_error), metrics.parameter_error(history.theta, data.theta)]
        )
    )

    result = identify(data.u, data.z, order, offset=False, random_state=seed)
    errors[labels[2]].append(metrics.parameter_error(result.theta_history, data.theta))
    if seed == 0:
        first = (data, guess)

# %%
# The screen on the first window of seed 0 (flagged samples in red), and the parameter
# error of the three approaches over five seeds. The offline start is shown as a
# constant over the window it was computed from; the curve of :func:`~robustid.identify`
# is that of its final pass, which starts from parameters learnt on the whole record, so
# only its end is comparable with the online runs.

data, guess = first
bad = guess.outliers
fig, (ax_s, ax_e) = plt.subplots(2, 1, figsize=(8, 6.5), height_ratios=(1, 2))
k = np.arange(window)
ax_s.plot(k, data.z[:window], ".", ms=3, color="0.3", label="measurement")
ax_s.plot(k[bad], data.z[:window][bad], ".", ms=4, color="C3", label="flagged")
ax_s.set(xlabel="sample k", ylabel="z[k]", yscale="symlog", title="screen, seed 0")
ax_s.legend(fontsize="small")
for i, (label, runs) in enumerate(errors.items()):
    for j, err in enumerate(runs):
        ax_e.plot(err, color=f"C{i}", lw=0.8, label=label if j == 0 else None)
ax_e.axvline(window, color="0.5", ls=":")
ax_e.set(
    xlabel="sample k",
    ylabel=r"$\log_{10}\|\hat\theta-\theta\|/\|\theta\|$",
    title="Hampel robust PLID, 40 % one-sided outliers, 5 seeds",
)
ax_e.legend(fontsize="small")
for ax in (ax_s, ax_e):
    ax.grid(alpha=0.3)
fig.tight_layout()

for label, runs in errors.items():
    final = [err[-1] for err in runs]
    print(f"{label:<42} final log10 errors", "  ".join(f"{e:+.2f}" for e in final))
print(guess)
print(
    f"flagged {bad.sum()} of {window} samples in seed 0's window, "
    f"{data.outliers[:window].sum()} were outliers; R estimated {guess.R:.4f} (true 0.02)"
)
