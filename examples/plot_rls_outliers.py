"""
RLS breaks under outliers
=========================

The thesis' introduction: the first-order plant :math:`y[k+1] = 0.8\\, y[k] + 0.6\\, u[k]`
identified by recursive least squares. With Gaussian measurement noise RLS converges;
with **20 %** of the samples replaced by outliers of magnitude 1000 it is destroyed: one
outlier enters the regression with the weight of a thousand good samples, and since it
also sits in the regressor of the next row it is a leverage point as well.

:func:`robustid.compare_estimators` runs several online identifiers on the same record; the
``plot`` method of its result draws the thesis' standard figure, the
:math:`\\log_{10}` normalised parameter error over time.
"""

import matplotlib.pyplot as plt

from robustid import PLID, RLS, KalmanParameterEstimator, RobustPLID, compare_estimators
from robustid.data.simulation import intro_plant, simulate

plant = intro_plant()


def estimators():
    return {
        "RLS": RLS(1),
        "Kalman parameter estimator (filterpy)": KalmanParameterEstimator(1, R=0.02),
        # scale: std of the ARX equation error, √(0.02 (1 + 0.8²) + 0.02) ≈ 0.22
        "robust RLS (Huber)": RLS(1, psi="huber", scale=0.22),
        "PLID": PLID(1, R=0.02, Q=0.02),
        "robust PLID (Hampel)": RobustPLID(1, psi="hampel_tanh", R=0.02, Q=0.02),
    }


clean = simulate(plant, 1000, random_state=0)
dirty = simulate(plant, 1000, epsilon=0.20, magnitude=1000.0, random_state=0)
results = {
    "Gaussian noise": compare_estimators(
        clean.u, clean.z, 1, estimators=estimators(), truth=plant
    ),
    "20 % outliers of 1000": compare_estimators(
        dirty.u, dirty.z, 1, estimators=estimators(), truth=plant
    ),
}

fig = plt.figure(figsize=(11, 4), layout="constrained")
for panel, (title, result) in zip(fig.subfigures(1, 2), results.items(), strict=True):
    ax = result.plot(fig=panel).axes[0]
    ax.set(title=title, ylim=(-3.5, 2.0))
    ax.grid(alpha=0.3)
fig.subfigs[1].axes[0].get_legend().remove()

# %%
# The final errors and the cost per sample:

for title, result in results.items():
    print(title)
    print(result.table[["log10_error", "us_per_sample", "n_flagged"]].round(2).to_string())
