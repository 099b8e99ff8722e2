r"""The ARX regressor bookkeeping shared by :class:`RLS` and :class:`KalmanParameterEstimator`.

Both estimate ``θ_arx = [-a1 … -an, b1 … bn]`` of the ARX model of :ref:`theory-conventions`,
:ref:`theory-start`,

.. math:: y[k+1] = \varphi_k^\top \theta_{arx} + e[k+1], \qquad
          \varphi_k = [y[k] \dots y[k-n+1],\ u[k] \dots u[k-n+1]],

or, with ``m`` inputs and delays ``nk_j`` (:ref:`theory-real-plant`), ``θ_arx = [-a, b_1, …, b_m]``
and ``φ_k = [y[k] … y[k-n+1], ũ_1[k] … ũ_1[k-n+1], …, ũ_m[k] … ũ_m[k-n+1]]`` with the delayed
inputs ``ũ_j[k] = u_j[k - nk_j + 1]`` (before ``nk_j - 1`` inputs were seen, the first one
stands in, as in :func:`robustid.model.esr.delay_inputs`).

in the ``update(z[k])`` / ``predict(u[k])`` split of :class:`~robustid.OnlineIdentifier`:
``update(z[k])`` takes one estimator step on the row ``(φ_(k-1), z[k])``, ``predict(u[k])``
shifts ``z[k]`` and ``u[k]`` into the regressor. A missing ``z`` (None, NaN, ±inf) enters
the history as NaN, so every row that touches it (as target or as regressor entry) is
skipped, exactly like :func:`robustid.arx_regressors` drops rows with NaN.
"""

from __future__ import annotations

import abc
import math

import control
import numpy as np

from .._checks import (
    MAX_ORDER,
    as_measurement,
    as_vector,
    check_order,
    check_positive,
)
from ..model import esr
from . import OnlineIdentifier, bounded

__all__ = ["ARXIdentifier"]


def initial_theta(theta0, structure: esr.Structure) -> np.ndarray:
    """``θ_arx`` from ``theta0`` (None: zeros; ``[a1 … an, b_1 (n), …, b_m (n), (b0_j …)]``
    with the structure's feedthrough coefficients or, for one strictly proper input, a
    TransferFunction)."""
    order, p = structure.order, structure.n_theta
    if theta0 is None:
        return np.zeros(p)
    if isinstance(theta0, control.TransferFunction):
        if structure.dim_u != 1 or structure.feedthrough:
            raise ValueError("theta0 may be a transfer function for one input only")
        try:
            a, b = esr.ab_from_tf(theta0, order)
        except ValueError as err:
            raise ValueError(
                f"theta0 must be a transfer function of order <= {order}: {err}"
            ) from None
    else:
        theta = as_vector(theta0, p, "theta0")
        a, b = theta[:order], theta[order:]
    return np.concatenate([-a, b])


def sane_step(x: np.ndarray, P: np.ndarray) -> bool:
    """True when a candidate ``(x, P)`` is finite and below 1e100 in every entry."""
    return bounded(x) and bounded(P)


class ARXIdentifier(OnlineIdentifier):
    """Base class of the ARX-regression baselines (:ref:`theory-baselines`).

    Subclasses implement :meth:`_step` (one estimator step on a complete row) and keep
    ``x`` = ``θ_arx`` as a column and ``P``.

    Attributes
    ----------
    weight : float
        Weight of the last row (1 for a least-squares step or an incomplete regressor,
        0 for a missing sample).
    n_missing : int
        Number of missing samples met by :meth:`update`.
    n_rows : int
        Number of rows the estimator has used.
    n_skipped : int
        Number of rows skipped because their step would make ``x`` or ``P`` non-finite
        or larger than 1e100 (absurd values such as ``1e300``); their ``z`` then enters
        the regressor as missing.

    Examples
    --------
    :class:`~robustid.RLS` is an ``ARXIdentifier``; its regressor fills as samples arrive:

    >>> from robustid import RLS
    >>> rls = RLS(1)
    >>> rls.update(2.0); rls.predict(0.5)
    >>> rls.phi
    array([2. , 0.5])
    """

    _checkpoint_config = {
        "order": "order",
        "dim_u": "structure.dim_u",
        "delay": "structure.delay",
        "dt": "dt",
    }
    _checkpoint_state = (
        *("_y_past", "_u_past", "_u_buf", "_z", "_pending"),
        *("weight", "n_missing", "n_rows", "n_skipped"),
    )
    _checkpoint_optional = ("dim_u", "delay", "_u_buf")

    def __init__(self, order: int | esr.Structure, dt: float = 1.0, dim_u: int = 1, delay=1):
        if isinstance(order, esr.Structure) and order.offset:
            raise ValueError(
                f"{type(self).__name__} fits no offset: the structure must have "
                f"offset=False, got {order!r}"
            )
        self._structure = st = esr.as_structure(order, dim_u, delay,
                                                defaults={"dim_u": 1, "delay": 1})
        self.order = check_order(st.order, maximum=MAX_ORDER)
        self.dt = check_positive(dt, "dt")
        self._y_past = np.full(self.order, math.nan)
        # ũ_1[k] … ũ_1[k-n+1], …, ũ_m[k] … ũ_m[k-n+1]: the input part of φ
        self._u_past = np.full(self.order * st.dim_u, math.nan)
        # u[k-1] … u[k-L] (L = max(nk) - 1) for the delays; NaN until the first input
        self._u_buf = np.full((max(st.lags), st.dim_u), math.nan)
        self._z = math.nan
        self._pending = False
        self.weight = 1.0
        self.n_missing = 0
        self.n_rows = 0
        self.n_skipped = 0

    @abc.abstractmethod
    def _step(self, phi: np.ndarray, z: float) -> float | None:
        """One step on the row ``(phi, z)``; returns the row's weight.

        May replace ``self._z`` (the value that enters the regressor) by a cleaned one.
        Returns None, leaving the estimate unchanged, when the step would overflow
        (see :func:`sane_step`).
        """

    @property
    def phi(self) -> np.ndarray:
        """The regressor ``φ`` the next :meth:`update` will use (NaN entries: incomplete;
        without the ``u_j[k]`` of a direct feedthrough, which that update appends)."""
        return np.concatenate([self._y_past, self._u_past])

    def _ab(self) -> tuple[np.ndarray, np.ndarray]:
        theta = self.x[:, 0]
        n, m = self.order, self._structure.dim_u
        b = theta[n : n * (1 + m)].copy()
        return -theta[:n].copy(), (b if m == 1 else b.reshape(m, n))

    def _b0(self) -> np.ndarray:
        st = self._structure
        out = np.zeros(st.dim_u)
        out[list(st.feedthrough)] = self.x[st.order * (1 + st.dim_u) :, 0]
        return out

    def _theta_cov(self) -> np.ndarray:
        """``P`` with the signs of ``a`` flipped: the covariance of :attr:`theta` for
        :class:`~robustid.KalmanParameterEstimator`, and for :class:`~robustid.RLS` up to
        the (unknown) equation-error variance, by which it is normalised."""
        sign = np.ones(self.x.shape[0])
        sign[: self.order] = -1.0
        return sign[:, None] * self.P * sign[None, :]

    def update(self, z, u=None) -> None:
        """Estimator step on the row ``(φ_(k-1), z[k])`` (skipped while ``φ`` is incomplete).

        Parameters
        ----------
        z : float or None
            The measurement ``z[k]``; None, NaN or ±inf is a missing sample.
        u : float or array_like (m,), optional
            The current input ``u[k]``, required with a direct feedthrough (``delay`` 0):
            its ``u_j[k]`` end the row.
        """
        z = as_measurement(z)
        u_now = self._current_input(u)
        phi = self.phi
        if u_now is not None:
            phi = np.concatenate([phi, u_now[list(self._structure.feedthrough)]])
        self._z, self._pending = z, True
        if not math.isfinite(z):
            self._z, self.weight = math.nan, 0.0
            self.n_missing += 1
        elif np.all(np.isfinite(phi)):
            w = self._step(phi, z)
            if w is None:
                self._z, self.weight = math.nan, 0.0
                self.n_skipped += 1
            else:
                self.weight = w
                self.n_rows += 1
        else:
            self.weight = 1.0

    def _advance(self, u) -> None:
        """Shift ``z[k]`` (NaN if missing) and the delayed ``ũ[k]`` into the regressor."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        buf, n = self._u_buf, self.order
        if buf.shape[0]:
            if math.isnan(buf[0, 0]):  # the first input, held backwards
                buf[:] = u
            lags = self._structure.lags
            reg = [u[j] if lag == 0 else buf[lag - 1, j] for j, lag in enumerate(lags)]
            buf[1:] = buf[:-1].copy()
            buf[0] = u
        else:
            reg = u
        self._y_past = np.roll(self._y_past, 1)
        self._y_past[0] = self._z
        for j, value in enumerate(reg):
            block = self._u_past[j * n : (j + 1) * n]
            block[:] = np.roll(block, 1)
            block[0] = value
