"""Run :class:`robustid.plid.RobustPLID` through the compiled kernel and sync its state.

:func:`robustid._plid_kernel.plid_filter_kernel` advances plain arrays; :func:`run_compiled`
prepares them from a filter object, runs the kernel and leaves on the object exactly the
attributes that the per-sample reference path (``update(zs[k])`` then ``predict(us[k])``
for every ``k``, ALGORITHMS.md §4) would leave.  Only built-in ψ functions have a kernel
(:func:`robustid.psi.as_kernel_spec`); the callers fall back to the Python loop otherwise.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import divergence, esr
from ._plid_kernel import (
    COUNT_MISSING,
    COUNT_REASON,
    COUNT_REJECTED,
    COUNT_RESETS,
    COUNT_SAMPLES,
    LAST_LOGLIK,
    LAST_MAHAL,
    LAST_NU,
    LAST_NU_CLEAN,
    LAST_S,
    LAST_SCALE,
    LAST_W,
    LAST_Z_CLEAN,
    plid_filter_kernel,
)
from .psi import KernelSpec

if TYPE_CHECKING:
    from .plid import RobustPLID

__all__ = ["run_compiled"]


def run_compiled(
    plid: RobustPLID,
    zs: np.ndarray,
    us: np.ndarray,
    spec: KernelSpec,
    *,
    means: np.ndarray | None = None,
    covs: np.ndarray | None = None,
    means_p: np.ndarray | None = None,
    covs_p: np.ndarray | None = None,
    scalars: np.ndarray | None = None,
) -> None:
    """Advance ``plid`` over validated ``zs``, ``us`` (N,) with the compiled recursion.

    Parameters
    ----------
    plid : RobustPLID
        Filter whose state is advanced in place.
    zs, us : ndarray (N,)
        Measurements (NaN: missing) and finite inputs, as from ``check_sequences``.
    spec : (int, tuple of 4 floats)
        ``as_kernel_spec(plid.norm)``.
    means, covs, means_p, covs_p : ndarray, optional
        C-contiguous ``(N, 3n)`` / ``(N, 3n, 3n)`` records of posteriors and priors.
    scalars : ndarray (4, N), optional
        Record of ``w_k``, ``scale_k``, ``ν_k`` and ``z̃_k``.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import RobustPLID
    >>> f = RobustPLID(1, psi="huber")
    >>> run_compiled(f, np.array([1.0, np.nan]), np.ones(2), (1, (1.4, 0.0, 0.0, 0.0)))
    >>> f.n_samples
    2
    >>> f.n_missing
    1
    """
    N, d = zs.shape[0], plid.dim_x
    if N == 0:
        return
    x = np.array(plid.x, dtype=float).reshape(d)
    P = np.array(plid.P, dtype=float, order="C")
    none2, none3 = np.zeros((0, d)), np.zeros((0, d, d))
    x_post, P_post, PHt, last = np.zeros(d), np.zeros((d, d)), np.zeros(d), np.zeros(8)
    counts = np.zeros(5, dtype=np.int64)
    counts[COUNT_MISSING], counts[COUNT_RESETS] = plid.n_missing, plid.n_resets
    counts[COUNT_SAMPLES], counts[COUNT_REJECTED] = plid.n_samples, plid._n_rejected
    code, params = spec
    args = (
        np.require(zs, float, "CW"),
        np.require(us, float, "CW"),
        x,
        P,
        np.array(plid._x0, dtype=float).reshape(d),
        np.array(plid._P0, dtype=float, order="C"),
        np.array(plid.Q, dtype=float, order="C"),
        np.array(plid.Q_theta, dtype=float, order="C"),
        float(plid.R),
        float(plid.R_u),
        float(plid.fading),
        bool(plid.stochastic),
        bool(plid.open_loop_correction),
        int(code),
        tuple(float(p) for p in params),
        none2 if means is None else means,
        none3 if covs is None else covs,
        none2 if means_p is None else means_p,
        none3 if covs_p is None else covs_p,
        np.zeros((4, 0)) if scalars is None else scalars,
        x_post,
        P_post,
        PHt,
        last,
        counts,
        int(plid.max_rejections or 0),
    )
    kernel = plid_filter_kernel(plid.order)
    events = []
    start = 0
    while start < N:  # the kernel stops after each re-initialisation
        start = kernel(*args, start)
        if counts[COUNT_REASON]:
            reason = divergence.REASONS[counts[COUNT_REASON]]
            events.append((int(counts[COUNT_SAMPLES]) - 1, reason))
    _sync(plid, x, P, x_post, P_post, PHt, last, float(us[-1]))
    plid.n_missing, plid.n_resets = int(counts[COUNT_MISSING]), int(counts[COUNT_RESETS])
    plid.n_samples, plid._n_rejected = int(counts[COUNT_SAMPLES]), int(counts[COUNT_REJECTED])
    plid._z_last = float(zs[-1])
    plid.divergence_events.extend(events)
    if events:
        divergence.warn(type(plid).__name__, events, stacklevel=3)


def _sync(plid, x, P, x_post, P_post, PHt, last, u_last: float) -> None:
    """Set the attributes the reference path leaves after its last ``predict``."""
    S = last[LAST_S]
    plid.x, plid.P = x.reshape(-1, 1), P
    plid.x_prior, plid.P_prior = plid.x.copy(), P.copy()
    plid.x_post, plid.P_post = x_post.reshape(-1, 1), P_post
    plid.F = esr.transition_matrix(last[LAST_Z_CLEAN], u_last, plid.order)
    plid.K = (PHt / S).reshape(-1, 1)
    plid.y = np.array([[last[LAST_NU]]])
    plid.S = np.array([[S]])
    plid.scale = float(last[LAST_SCALE])
    plid.weight = float(last[LAST_W])
    plid.z_clean = float(last[LAST_Z_CLEAN])
    plid.log_likelihood = float(last[LAST_LOGLIK])
    plid.mahalanobis = float(last[LAST_MAHAL])
    plid._nu_clean, plid._PHt, plid._pending = float(last[LAST_NU_CLEAN]), PHt, False
