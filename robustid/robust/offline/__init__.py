"""Offline robust regression for the initial guess (:ref:`theory-start`).

High-breakdown estimators in statsmodels style (``Model(endog, exog).fit()``):
:class:`LTS` (FAST-LTS with robustbase's corrections), :class:`LMS`, the statsmodels
MM-estimator :func:`fit_mm`, the Huber M-estimator :func:`fit_huber`, the dispatcher
:func:`fit_robust`, and the ARX design helpers :func:`arx_regressors` and
:func:`screen_outliers`, and the PLID start :func:`initial_guess`.
"""

from ._results import OUTLIER_CUTOFF, RobustRegressionResults
from .arx import ExcitationWarning, arx_regressors, screen_outliers
from .lms import LMS
from .lts import LTS, ltscnp2, ltscnp2_rew
from .mm import METHODS, fit_huber, fit_mm, fit_robust
from .screen import model_screen
from .start import Fallback, InitialGuess, initial_guess

__all__ = [
    "LTS",
    "LMS",
    "fit_mm",
    "fit_huber",
    "fit_robust",
    "METHODS",
    "RobustRegressionResults",
    "OUTLIER_CUTOFF",
    "ltscnp2",
    "ltscnp2_rew",
    "arx_regressors",
    "screen_outliers",
    "ExcitationWarning",
    "initial_guess",
    "InitialGuess",
    "Fallback",
    "model_screen",
]
