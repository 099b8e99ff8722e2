"""
Identify, then design a controller
==================================

The point of identifying a plant is usually to control it. Here the thesis plant is
identified from 2000 samples with 10 % one-sided outliers of magnitude 1000, an
observer-based state-feedback controller is designed on each estimate with
python-control's :func:`control.place`, and both controllers are then connected to the
**true** plant.

The design, for an estimate :math:`(A, B, C)` in the observable canonical form of the
identified transfer function (:func:`robustid.model.esr.canonical_ss`):

* state feedback :math:`u = -K\\hat x + N r` with the closed-loop poles
  :math:`0.6, 0.5 \\pm 0.2j` (``control.place(A, B, poles)``);
* a full-order observer with poles :math:`0.2, 0.25, 0.3`
  (``control.place(A.T, C.T, poles).T``);
* the reference gain :math:`N` that gives unit DC gain *on the estimated model*.

The controller is :math:`u = N r - K \\hat x` with the observer
:math:`\\hat x[k+1] = A\\hat x[k] + B u[k] + L (y[k] - C \\hat x[k])`.
"""

import control
import matplotlib.pyplot as plt
import numpy as np

from robustid import PLID, RobustPLID, esr
from robustid.data.simulation import simulate, thesis_plant

plant = thesis_plant()
data = simulate(plant, 2000, epsilon=0.10, magnitude=1000.0, random_state=0)
options = dict(R=0.02, Q=0.02, P0=1e3)
estimates = {}
for name, plid in {
    "robust PLID (Hampel)": RobustPLID(3, psi="hampel_tanh", **options),
    "non-robust PLID": PLID(3, **options),
}.items():
    plid.run(data.z, data.u, history=False)
    estimates[name] = plid.tf
    print(f"{name}: {plid.tf}")


def design(model: control.TransferFunction):
    """State-feedback gain K, observer gain L and reference gain N for ``model``."""
    a, b = esr.ab_from_tf(model)
    ss = esr.canonical_ss(a, b, dt=model.dt)
    A, B, C = ss.A, ss.B, ss.C
    K = control.place(A, B, [0.6, 0.5 + 0.2j, 0.5 - 0.2j])
    L = control.place(A.T, C.T, [0.2, 0.25, 0.3]).T
    # with a perfect model the loop from r to y is C (zI - A + B K)^-1 B N
    N = 1.0 / float(control.dcgain(control.ss(A - B @ K, B, C, 0, model.dt)))
    return (A, B, C), K, L, N


def close_loop(plant: control.TransferFunction, model, K, L, N) -> control.StateSpace:
    """Closed loop from r to y of ``plant`` with the controller designed on ``model``.

    Plant ``xp+ = Ap xp + Bp u, y = Cp xp``; controller ``u = N r - K x̂``,
    observer ``x̂+ = A x̂ + B u + L (y - C x̂)`` (it knows the applied ``u``).
    """
    A, B, C = model
    p = control.ss(plant)
    Ap, Bp, Cp = p.A, p.B, p.C
    A_cl = np.block([[Ap, -Bp @ K], [L @ Cp, A - B @ K - L @ C]])
    B_cl = np.vstack([Bp * N, B * N])
    C_cl = np.hstack([Cp, np.zeros_like(C)])
    return control.ss(A_cl, B_cl, C_cl, 0, plant.dt)


# %%
# Close each loop around the true plant and, for reference, around the model it was
# designed on (which is what its designer expects to see).

steps = 40
fig, ax = plt.subplots(figsize=(7, 4))
for name, model in estimates.items():
    realisation, K, L, N = design(model)
    intended = close_loop(model, realisation, K, L, N)
    actual = close_loop(plant, realisation, K, L, N)
    poles = control.poles(actual)
    stable = bool(np.all(np.abs(poles) < 1.0))
    t, y = control.step_response(actual, T=np.arange(steps))
    line = ax.step(t, y, where="post", label=f"{name} on the true plant")[0]
    t, y = control.step_response(intended, T=np.arange(steps))
    ax.step(t, y, where="post", ls=":", color=line.get_color(), label=f"{name}, as designed")
    print(
        f"{name:<22} closed loop on the true plant: "
        f"max |pole| = {np.abs(poles).max():.3f} ({'stable' if stable else 'UNSTABLE'}), "
        f"DC gain {float(control.dcgain(actual)):.3f}"
    )
ax.set(xlabel="sample k", ylabel="y[k]", ylim=(-1.0, 2.5), title="closed-loop step responses")
ax.legend(fontsize="small")
ax.grid(alpha=0.3)
fig.tight_layout()

# %%
# The controller designed on the robust estimate behaves on the true plant as designed:
# the dotted and the solid curves coincide, with a DC gain within 1 % of one. The one
# designed on the non-robust estimate — a model wrecked by the outliers — looks fine on
# its own model and destabilises the true plant.
