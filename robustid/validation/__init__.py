r"""Model validation: simulation, k-step prediction, fit, residual analysis, delay estimate.

The functions take a model as an :class:`~robustid.model.esr.Structure` and its parameters
``theta`` in public (transfer-function) order ``[a1 … an, b_1 (n), …, b_m (n), (c)]``
(:ref:`theory-real-plant`), and arrays ``u`` (N,) or (N, m) and ``y`` (N,) with NaN marking a
missing output sample. They are what MATLAB's ``sim``, ``predict``, ``compare``, ``resid`` and
``delayest`` do for a polynomial model.

The realisation is the observable canonical form of :ref:`theory-conventions` with ``y`` the last
state,

.. math::

    x[k+1] = A x[k] + \sum_j \theta_{b,j}\, \tilde u_j[k] + c\, e_1, \qquad
    \hat y[k] = x_n[k], \qquad A = J + \theta_a e_n^T,

``ũ = structure.regressors(u)`` the delayed inputs ``ũ_j[k] = u_j[k − nk_j + 1]``.

**Delays and the initial state.** Input samples before the start of the record are
taken equal to the first one, as in :func:`robustid.model.esr.delay_inputs` (and in the
estimators), so the initial state is the ``n`` plant states ``x[0]`` only. MATLAB
realises a delay ``nk`` as ``nk − 1`` extra states and estimates them too; here the
held first input stands in for them (for a record that starts at rest the two agree).

**Predictors.** ``K=None`` is the equation-error (ARX) predictor of the realisation,
``x[k+1] = J x[k] + θa y[k] + Σ θb_j ũ_j[k] + c e_1`` (the innovations form with
``K = θa``, exact after ``n`` samples). A given ``K`` (n,) is the gain of the
innovations form ``x[k+1] = A x + Σ θb_j ũ_j + c e_1 + K (y[k] − x_n[k])`` (what a
maximum-likelihood refinement delivers; ``K = 0`` is the output-error predictor, the
free run). A missing ``y[k]`` skips the correction (the predictor runs open loop).

Examples
--------
>>> import numpy as np
>>> from robustid import esr, validation
>>> s = esr.Structure(1, delay=2, offset=True)
>>> theta = [-0.5, 1.0, 0.2]                  # y[k+1] = 0.5 y[k] + u[k-1] + 0.2
>>> u = np.r_[0.0, 0.0, np.ones(6)]
>>> validation.simulate(s, theta, u, x0=[0.4])      # at rest at 0.4, step at k = 2
array([0.4  , 0.4  , 0.4  , 0.4  , 1.4  , 1.9  , 2.15 , 2.275])
"""

from __future__ import annotations

from ._compare import (
    CompareResult,
    compare,
    estimate_initial_state,
    fit_percent,
    predict,
    simulate,
)
from ._delay import LEAD_T as LEAD_T  # documented constant, not in __all__
from ._delay import DelayScan, estimate_delay, scan_delays
from ._detrend import detrend
from ._residuals import ResidualAnalysis, residuals

__all__ = [
    "fit_percent",
    "simulate",
    "predict",
    "estimate_initial_state",
    "compare",
    "CompareResult",
    "residuals",
    "ResidualAnalysis",
    "estimate_delay",
    "scan_delays",
    "DelayScan",
    "detrend",
]

