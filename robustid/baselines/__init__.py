"""Baselines for robust online identification (:ref:`theory-baselines`).

* :class:`RLS` — recursive least squares on ARX regressors, robust with a ψ;
* :class:`KalmanParameterEstimator` — random-walk parameters on filterpy's Kalman filter;
* :class:`RobustKalmanFilter` — a drop-in for ``filterpy.kalman.KalmanFilter`` with the
  Masreliez–Martin robust update;
* :func:`compare_estimators` — several estimators side by side (a
  :class:`ComparisonResult`; ``compare`` is its deprecated name).
"""

from ..filters.robust_kf import RobustKalmanFilter
from ..online._arx import ARXIdentifier
from ..online.kalman import KalmanParameterEstimator
from ..online.rls import RLS
from .compare import ComparisonResult, compare, compare_estimators

__all__ = [
    "ARXIdentifier",
    "RLS",
    "KalmanParameterEstimator",
    "RobustKalmanFilter",
    "compare_estimators",
    "compare",
    "ComparisonResult",
]
