"""
Identify, validate, inspect: a plant with an operating point, a delay and two inputs
====================================================================================

The workflow on a record of a real-looking plant: two inputs, one of them acting only
after a dead time, an operating point (the output does not sit at zero), and 10 % of the
output samples replaced by spikes. :func:`robustid.identify` fits the model on the first
two thirds, :meth:`~robustid.Model.compare` scores its free-run simulation on the last
third, :meth:`~robustid.Model.residuals` checks its prediction errors,
:meth:`~robustid.Model.summary` and :meth:`~robustid.Model.plot_bode` give the statistics,
and :func:`robustid.select_structure` asks whether the order and the delays were right.
The theory is on :ref:`theory-real-plant` and :ref:`theory-ml`.
"""

# %%
# A simulated plant with two inputs, delays 1 and 3, and an operating point
# ---------------------------------------------------------------------------
# ``A(q) y = B_1(q) u_1[k] + B_2(q) u_2[k - 2] + c`` with
# ``A(z) = z² − 1.5 z + 0.7``: the output settles at ``y0 = (B_1(1) u_1 + B_2(1) u_2 + c) / A(1)``.
# The inputs are random binary levels held for a few samples (a typical test signal);
# the output is measured with white noise, and 10 % of the samples are spikes.
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import robustid
from robustid import esr
from robustid.validation import simulate

rng = np.random.default_rng(7)
N = 1200
structure = esr.Structure(2, dim_u=2, delay=[1, 3], offset=True)
# public order: a1, a2 | b_1 (2 values) | b_2 (2 values) | c
theta_true = np.array([-1.5, 0.7, 1.0, 0.5, 0.4, -0.2, 2.0])

u = np.repeat(rng.choice([-1.0, 1.0], size=(N // 6, 2)), 6, axis=0) + [3.0, 1.0]
y_clean = simulate(structure, theta_true, u, x0=np.full(2, 0.0))
y = y_clean + 0.05 * rng.normal(size=N)
spikes = rng.random(N) < 0.10
y[spikes] += rng.choice([-1.0, 1.0], spikes.sum()) * 5.0

data = pd.DataFrame({"heater": u[:, 0], "fan": u[:, 1], "temperature": y})
est, val = data.iloc[: 2 * N // 3], data.iloc[2 * N // 3 :]
print(f"operating point of the record: y ≈ {np.median(y):.2f}; {spikes.mean():.0%} spikes")

# %%
# Identify on the estimation part
# -------------------------------
# A DataFrame goes in with the column names; ``delay`` has one entry per input and
# ``offset=True`` (the default) estimates the operating point with the dynamics.
model = robustid.identify(
    est, u=["heater", "fan"], y="temperature", order=2, delay=[1, 3], random_state=0
)
print(model.tf)
print(f"flagged {model.outliers.sum()} of {model.outliers.size} samples "
      f"({spikes[: len(est)].sum()} spikes were put in)")

# %%
# The final model on the estimation data: the flagged samples, the free-run simulation
# and its fit, the inputs, and each sample's weight in the final fit
# (``model.plot_convergence()`` shows the robust pass sample by sample).
fig = model.plot()

# %%
# Validate on held-out data
# -------------------------
# MATLAB's ``compare``: the NRMSE fit (%) of the free-run simulation from the validation
# inputs, with the initial state fitted by least squares. The validation part is clean of
# spikes here only for the score: validation data with outliers would need them removed
# first (or a fit that ignores them).
u_val = val[["heater", "fan"]].to_numpy()
y_val_clean = y_clean[2 * N // 3 :] + 0.05 * rng.normal(size=len(val))
result = model.compare(u_val, y_val_clean)
print(f"validation fit: {result.fit:.1f} %")
fig = result.plot()
fig.suptitle(f"held-out data: fit {result.fit:.1f} %")

# %%
# Residuals
# ---------
# The one-step prediction errors should be white and uncorrelated with the inputs past
# (MATLAB's ``resid``); each test fails when a stem leaves its 99 % band.
res = model.residuals(u_val, y_val_clean)
fig = res.plot()

# %%
# Statistics
# ----------
# The parameters with standard errors from the observed information of the
# maximum-likelihood refinement, the noise model it chose, AIC and BIC.
print(model.summary())

# %%
# Frequency response with its confidence band
# -------------------------------------------
# One Bode plot per input; the shaded band is the 95 % band from the parameter
# covariance (delta method).
fig = model.plot_bode()

# %%
# Were the order and the delays right?
# ------------------------------------
# :func:`robustid.select_structure` fits every candidate on the same samples (the outliers
# flagged once for all) and ranks them by BIC. The delays of both inputs are searched.
choice = robustid.select_structure(
    est[["heater", "fan"]].to_numpy(), est["temperature"].to_numpy(),
    orders=[1, 2, 3], delays=[1, 3], random_state=0,
)
print(f"chosen: order {choice.order}, delay {choice.delay}")
print(choice.table.head(6).to_string(index=False))
plt.show()
