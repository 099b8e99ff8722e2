"""Robust state filters: :class:`~robustid.filters.robust_kf.RobustKalmanFilter`, a drop-in
for ``filterpy.kalman.KalmanFilter`` with the Masreliez–Martin robust update."""

from .robust_kf import RobustKalmanFilter

__all__ = ["RobustKalmanFilter"]
