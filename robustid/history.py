"""The per-sample record of :meth:`robustid.RobustPLID.run`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .plid import RobustPLID

__all__ = ["RunHistory"]


@dataclass
class RunHistory:
    """Per-sample record of a :meth:`RobustPLID.run <robustid.RobustPLID.run>` (length ``N``).

    Attributes
    ----------
    theta : ndarray (N, 2n)
        Posterior parameters ``[a1 … an, b1 … bn]`` after ``update(zs[k])``.
    weight, scale, innovation, z_clean : ndarray (N,)
        ``w_k`` (0 for a missing sample), ``√S_k``, ``ν_k`` and the cleaned measurement.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RobustPLID
    >>> hist = RobustPLID(1, psi="huber").run(np.array([1.0, np.nan, 0.5]), np.ones(3))
    >>> hist.theta.shape, hist.weight.tolist()
    ((3, 2), [1.0, 0.0, 1.0])
    """

    theta: np.ndarray
    weight: np.ndarray
    scale: np.ndarray
    innovation: np.ndarray
    z_clean: np.ndarray

    @classmethod
    def empty(cls, n_samples: int, order: int) -> RunHistory:
        """Zero-filled arrays for ``n_samples`` samples of an order-``order`` model."""
        return cls(np.zeros((n_samples, 2 * order)), *np.zeros((4, n_samples)))

    def record(self, k: int, plid: RobustPLID) -> None:
        """Store the posterior of ``plid`` after its update of sample ``k``."""
        self.theta[k] = plid.theta
        self.weight[k] = plid.weight
        self.scale[k] = plid.scale
        self.innovation[k] = plid.y[0, 0]
        self.z_clean[k] = plid.z_clean
