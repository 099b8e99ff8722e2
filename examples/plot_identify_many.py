"""
Many streams with identify_many
===============================

A plant fleet, a sensor network, a Monte Carlo study: many independent records of the
same structure. :func:`robustid.identify_many` runs :func:`robustid.identify` on each of
them, serially or through any :class:`concurrent.futures.Executor` — a
``ProcessPoolExecutor``, a ``ThreadPoolExecutor``, or a ``dask.distributed`` client's
``client.get_executor()``. Stream ``i`` gets the seed
``SeedSequence(random_state).spawn(B)[i]``, so the results are the same whichever
executor runs them and in whatever order the streams finish. With ``executor=None``
(the default) a process pool over all cores is used from 32 streams on, and serial
processing below; ``executor="serial"`` forces serial processing.

Here: eight records of the thesis plant with 5–40 % one-sided outliers of magnitude
1000, identified serially and on a pool of two processes.
"""

import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib.pyplot as plt
import numpy as np

from robustid import identify_many, metrics
from robustid.data.simulation import simulate, thesis_plant

epsilons = np.linspace(0.05, 0.40, 8)
streams = [
    simulate(thesis_plant(), 1500, epsilon=eps, magnitude=1000.0, random_state=i)
    for i, eps in enumerate(epsilons)
]
us = [d.u for d in streams]
ys = [d.z for d in streams]

start = time.perf_counter()
serial = identify_many(us, ys, 3, executor="serial", progress=False, random_state=0)
t_serial = time.perf_counter() - start

start = time.perf_counter()
with ProcessPoolExecutor(max_workers=2) as pool:
    pooled = identify_many(us, ys, 3, executor=pool, progress=False, random_state=0)
t_pool = time.perf_counter() - start

same = all(
    np.array_equal(a.theta_history, b.theta_history) for a, b in zip(serial, pooled, strict=True)
)
print(f"serial {t_serial:.2f} s, 2 processes {t_pool:.2f} s (includes starting the pool)")
print("identical results:", same)

# %%
# Each result is an :class:`~robustid.Identification`: the transfer function, the
# parameter history of the final pass and the flagged samples. The share of samples it
# flagged follows the true contamination, and the final parameter error stays low.

final = [
    metrics.parameter_error(np.concatenate([r.a, r.b]), d.tf)
    for r, d in zip(serial, streams, strict=True)
]
flagged = [r.outliers.mean() for r in serial]
true_share = [d.outliers.mean() for d in streams]

fig, (ax_f, ax_e) = plt.subplots(1, 2, figsize=(9, 3.5))
ax_f.plot(100 * np.array(true_share), 100 * np.array(flagged), "o")
ax_f.plot([0, 45], [0, 45], color="0.6", ls=":", lw=1)
ax_f.set(xlabel="true outliers (%)", ylabel="flagged by identify (%)", title="outliers found")
ax_e.plot(100 * epsilons, final, "o")
ax_e.set(
    xlabel=r"contamination $\varepsilon$ (%)",
    ylabel=r"final $\log_{10}\|\hat\theta-\theta\|/\|\theta\|$",
    title="identify_many, 8 streams",
    ylim=(-3, 0),
)
for ax in (ax_f, ax_e):
    ax.grid(alpha=0.3)
fig.tight_layout()

for eps, r, e in zip(epsilons, serial, final, strict=True):
    print(f"eps = {eps:.2f}: a = {np.round(r.a, 3)}, log10 error {e:+.2f}")
