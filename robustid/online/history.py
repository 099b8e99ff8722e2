"""The per-sample record of :meth:`robustid.RobustPLID.run`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["RunHistory"]


@dataclass
class RunHistory:
    """Per-sample record of a :meth:`RobustPLID.run <robustid.RobustPLID.run>` (length ``N``).

    Attributes
    ----------
    theta : ndarray (N, n_theta)
        Posterior parameters after ``update(zs[k])`` in public order
        ``[a1 … an, b_1 (n), …, b_m (n), (c)]`` (:meth:`robustid.model.esr.Structure.public`;
        ``[a1 … an, b1 … bn]`` for one input without offset).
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
    def empty(cls, n_samples: int, n_theta: int) -> RunHistory:
        """Zero-filled arrays for ``n_samples`` samples of ``n_theta`` parameters."""
        return cls(np.zeros((n_samples, n_theta)), *np.zeros((4, n_samples)))

    def record(self, k: int, plid) -> None:
        """Store the posterior of ``plid`` (a :class:`~robustid.RobustPLID`) after its
        update of sample ``k``."""
        self.theta[k] = plid.theta
        self.weight[k] = plid.weight
        self.scale[k] = plid.scale
        self.innovation[k] = plid.y[0, 0]
        self.z_clean[k] = plid.z_clean
