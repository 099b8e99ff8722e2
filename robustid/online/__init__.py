"""The interface shared by every online identifier (:ref:`theory-baselines`: baselines on equal
footing).

An :class:`OnlineIdentifier` processes one sample at a time with filterpy's pair
``update(z)`` (the measurement ``z[k]``) then ``predict(u)`` (the input ``u[k]``), keeps
its estimate in ``x`` / ``P``, and reports its parameters in transfer-function order
through :attr:`~OnlineIdentifier.theta`, :attr:`~OnlineIdentifier.a`,
:attr:`~OnlineIdentifier.b` and :attr:`~OnlineIdentifier.tf`.
"""

from __future__ import annotations

import abc
import math
import warnings

import control
import numpy as np

from .._checks import as_input, as_real_array, as_signal
from ..model import esr
from .checkpoint import Checkpointable
from .divergence import DIVERGED, bounded

__all__ = ["OnlineIdentifier", "check_sequences", "check_inputs", "bounded", "DIVERGED"]


def check_sequences(zs, us) -> tuple[np.ndarray, np.ndarray]:
    """Validate a measurement and an input sequence of equal length (NaN ``zs`` = missing)."""
    zs = as_signal(zs, "zs")
    us = as_signal(us, "us", allow_nan=False)
    if zs.size != us.size:
        raise ValueError(f"zs and us must have the same length, got {zs.size} and {us.size}")
    return zs, us


def check_inputs(zs, us, dim_u: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Measurements ``(N,)`` (NaN: missing) and finite inputs as an ``(N, m)`` array.

    ``us`` may be ``(N,)`` for ``dim_u = 1``; the error names both shapes otherwise.

    Examples
    --------
    >>> zs, us = check_inputs([1.0, 2.0], [[0.0, 1.0], [1.0, 0.0]], dim_u=2)
    >>> zs.shape, us.shape
    ((2,), (2, 2))
    """
    zs = as_signal(zs, "zs")
    u = as_real_array(us, "us", "a numeric array of shape (N,) or (N, m)")
    if dim_u == 1 and (u.ndim == 1 or (u.ndim == 2 and 1 in u.shape)):
        u = u.reshape(-1, 1)
    if u.ndim != 2 or u.shape != (zs.size, dim_u):
        expected = f"({zs.size},)" if dim_u == 1 else f"({zs.size}, {dim_u})"
        raise ValueError(
            f"zs and us must have the same length, with one column of us per input: zs has "
            f"shape {zs.shape}, us {u.shape} (expected {expected} for dim_u={dim_u})"
        )
    if u.size and not (math.isfinite(u.min()) and math.isfinite(u.max())):
        raise ValueError("us must be finite (no NaN or inf)")
    return zs, np.ascontiguousarray(u)


class OnlineIdentifier(Checkpointable, abc.ABC):
    """Base class of RobustPLID, PLID, RLS and KalmanParameterEstimator.

    Subclasses set ``order`` and ``dt`` (and, for several inputs, delays or an offset,
    ``_structure``, an :class:`robustid.model.esr.Structure`), keep their estimate in ``x``
    (a column) and ``P``, and implement :meth:`update` (which sets ``_pending``),
    ``_advance`` (the time update behind :meth:`predict`) and ``_ab`` (``a`` and ``b``,
    with ``b`` of shape ``(n,)`` or ``(m, n)``; ``_c`` gives the offset, 0 by default).
    They declare ``_checkpoint_config`` and ``_checkpoint_state`` for the checkpoints
    (:meth:`~robustid.online.checkpoint.Checkpointable.to_dict`,
    :meth:`~robustid.online.checkpoint.Checkpointable.from_dict`,
    :mod:`robustid.online.checkpoint`).

    Examples
    --------
    A constant-parameter "identifier" that knows the answer already:

    >>> import numpy as np
    >>> class Known(OnlineIdentifier):
    ...     order, dt = 1, 1.0
    ...     x, P = np.zeros((2, 1)), np.eye(2)
    ...     def update(self, z): self._pending = True
    ...     def _advance(self, u): pass
    ...     def _ab(self): return np.array([-0.8]), np.array([0.6])
    >>> Known().theta
    array([-0.8,  0.6])
    >>> Known().tf.den[0][0]
    array([ 1. , -0.8])
    """

    order: int
    dt: float
    x: np.ndarray
    P: np.ndarray

    @abc.abstractmethod
    def update(self, z, u=None) -> None:
        """Measurement update with ``z[k]`` (None or NaN: a missing sample) and, for a
        structure with direct feedthrough (``delay`` 0), the current input ``u[k]``."""

    _pending = False  # an update is waiting for its predict
    _structure: esr.Structure | None = None

    @property
    def structure(self) -> esr.Structure:
        """The model structure (order, inputs, delays, offset),
        :class:`robustid.model.esr.Structure`."""
        s = self._structure
        return s if s is not None else esr.Structure(self.order)

    def _input(self, u):
        """``u[k]`` validated: a float for one input, an ``(m,)`` array for several."""
        m = self.structure.dim_u
        if m == 1:
            return as_input(u)
        if u is None:
            return np.zeros(m)
        if isinstance(u, str | bytes):
            raise TypeError(f"u must be a numeric vector of shape ({m},), got a string")
        try:
            v = np.asarray(u, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError(f"u must be a numeric vector of shape ({m},)") from None
        if v.shape != (m,):
            raise ValueError(
                f"u must have shape ({m},) (one value per input, dim_u={m}), "
                f"got shape {np.shape(u)}"
            )
        if not np.isfinite(v).all():
            raise ValueError(f"u must be finite, got {v}")
        return v

    def _current_input(self, u):
        """``u[k]`` for the measurement of a feedthrough structure (None otherwise)."""
        if not self.structure.feedthrough:
            return None
        if u is None:
            raise ValueError(
                f"u: update(z, u) needs the current input u[k] for a structure with direct "
                f"feedthrough (delay {self.structure.delay})"
            )
        return np.atleast_1d(self._input(u))

    def _update_at(self, z, u) -> None:
        """``update(z, u)`` for a structure with direct feedthrough, else ``update(z)`` (a
        subclass written before the feedthrough takes no ``u``)."""
        if self.structure.feedthrough:
            self.update(z, u)
        else:
            self.update(z)

    def predict(self, u=0.0) -> None:
        """Time update with the input ``u[k]`` (finite; None means 0, as in filterpy).

        Called without a preceding :meth:`update`, the sample is treated as missing.

        Parameters
        ----------
        u : float or array_like (m,)
            The input ``u[k]``: a scalar for one input, one value per input otherwise.
        """
        u = self._input(u)
        if not self._pending:
            self._update_at(None, u)
        self._advance(u)
        self._pending = False

    @abc.abstractmethod
    def _advance(self, u) -> None:
        """The estimator's own time update with the validated input ``u[k]``."""

    @abc.abstractmethod
    def _ab(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(a, b)`` in transfer-function order (``b`` (n,) or (m, n))."""

    def _c(self) -> float:
        """Current offset ``c`` (0 without one)."""
        return 0.0

    def _b0(self) -> np.ndarray:
        """Current feedthrough ``b0`` (m,) (zeros without one)."""
        return np.zeros(self.structure.dim_u)

    def _theta_cov(self) -> np.ndarray:
        """Covariance of :attr:`theta` (subclasses that have one override this)."""
        raise NotImplementedError(f"{type(self).__name__} has no parameter covariance")

    @property
    def theta(self) -> np.ndarray:
        """Parameters in public order ``[a1 … an, b_1 (n), …, b_m (n), (b0_j …), (c)]``,
        (n_theta,); ``b0_j`` only for the inputs with direct feedthrough."""
        a, b = self._ab()
        parts = [a, np.asarray(b).reshape(-1), self._b0()[list(self.structure.feedthrough)]]
        if self.structure.offset:
            parts.append([self._c()])
        return np.concatenate(parts)

    @property
    def a(self) -> np.ndarray:
        """Denominator coefficients ``a1 … an`` (``den = [1, a1 … an]``), shape (n,)."""
        return self._ab()[0]

    @property
    def b(self) -> np.ndarray:
        """Numerator coefficients ``b1 … bn``: shape (n,) for one input, (m, n) (one row
        per input) for ``dim_u >= 2``."""
        b = np.asarray(self._ab()[1])
        return b.reshape(-1) if self.structure.dim_u == 1 else b.reshape(self.structure.dim_u, -1)

    @property
    def b0(self) -> np.ndarray:
        """Direct feedthrough ``b0_j`` of each input, shape (m,) (0 where ``nk_j >= 1``)."""
        return np.asarray(self._b0(), dtype=float)

    @property
    def c(self) -> float:
        """Offset ``c`` of ``A(q) y = Σ B_j(q) ũ_j + c`` (0.0 without ``offset``)."""
        return float(self._c())

    @property
    def y0(self) -> float:
        """``c / A(1)``: the output level of the operating point for ``u = 0`` (NaN if
        ``A(1) = 0``; 0 without offset)."""
        return self.structure.dc_offset(self.a, self.c)

    @property
    def delay(self) -> tuple[int, ...]:
        """Input delays ``nk_j`` (one per input)."""
        return self.structure.delay

    @property
    def theta_cov(self) -> np.ndarray:
        """The estimator's own approximation of the covariance of :attr:`theta`
        (public order), shape (n_theta, n_theta)."""
        return self._theta_cov()

    def _structure_repr(self) -> str:
        """The ``, dim_u=…, delay=…, offset=True`` of a ``repr`` (what differs from one
        input, delay 1 and no offset)."""
        st = self._structure
        extra = "" if st.dim_u == 1 else f", dim_u={st.dim_u}"
        if st.delay != (1,) * st.dim_u:
            extra += f", delay={st.delay[0] if len(set(st.delay)) == 1 else list(st.delay)}"
        return extra + (", offset=True" if st.offset else "")

    @property
    def tf(self) -> control.TransferFunction:
        """The current estimate as a ``control.TransferFunction`` with sample time ``dt``:
        ``B_j(z) / (A(z) z^(nk_j - 1))``, 1×m (SISO for one input); proper for ``nk_j = 0``."""
        a, b = self._ab()
        return self.structure.tf(a, b, dt=self.dt, b0=self._b0())

    def batch_filter(
        self, zs, Fs=None, Qs=None, Hs=None, Rs=None, Bs=None, us=None,
        update_first: bool = True, saver=None,
    ):  # fmt: skip
        """Run :meth:`update` and :meth:`predict` over whole sequences, with filterpy's
        keywords (:meth:`filterpy.kalman.KalmanFilter.batch_filter`).

        For every ``k``, ``update(zs[k])`` then ``predict(us[k])``: the measurement
        ``z[k]`` is regressed on the inputs up to ``u[k - nk]`` (``nk`` the delay), and
        ``predict(u[k])`` shifts ``u[k]`` into the regressor of ``z[k + 1]``.

        Parameters
        ----------
        zs : array_like (N,)
            Measurements; NaN marks a missing sample.
        Fs, Qs, Hs, Rs, Bs : None
            Filterpy's per-step matrices. The estimator builds ``F_k`` and ``H_k`` from
            the data and keeps its own noise settings, so any of them other than None
            raises a TypeError. A 1-D or 2-D array as the second positional argument
            (where 0.1 took ``us``; ``Fs`` is 3-D) is taken as ``us`` with a
            FutureWarning, until 0.3.
        us : array_like (N,) or (N, m)
            Inputs (finite), one column per input. Required (filterpy's default of zero
            inputs leaves nothing to identify).
        update_first : bool
            True (the default here; filterpy's default is False): ``update`` before
            ``predict`` at every step, as above. False is filterpy's order,
            ``predict(us[k])`` then ``update(zs[k])``: the input ``u[k]`` then enters
            one step earlier, so ``z[k]`` is regressed on the inputs up to ``u[k-nk+1]``,
            and the first ``predict`` (with no update before it) treats the sample before
            ``zs[0]`` as missing, as :meth:`predict` always does. It runs the per-sample
            loop, and needs a structure without direct feedthrough (``update(z[k], u[k])``
            would need the input after ``u[k]``).
        saver : filterpy.common.Saver, optional
            Saved after every step (runs the per-sample loop).

        Returns
        -------
        means : ndarray (N, dim_x, 1)
            Posteriors after ``update(zs[k])``.
        covariances : ndarray (N, dim_x, dim_x)
            Their covariances.
        means_p : ndarray (N, dim_x, 1)
            Predictions after ``predict(us[k])`` (``x[k+1|k]`` with ``update_first``).
        covariances_p : ndarray (N, dim_x, dim_x)
            Their covariances.

        Raises
        ------
        TypeError
            For ``Fs``, ``Qs``, ``Hs``, ``Rs`` or ``Bs``, or without ``us``.

        Examples
        --------
        >>> from robustid import RLS
        >>> from robustid.data.simulation import intro_plant, simulate
        >>> data = simulate(intro_plant(), 200, random_state=0)
        >>> means, covs, means_p, covs_p = RLS(1).batch_filter(data.z, us=data.u)
        >>> means.shape, covs_p.shape
        ((200, 2, 1), (200, 2, 2))
        """
        us = _filterpy_inputs(type(self).__name__, Fs, Qs, Hs, Rs, Bs, us)
        zs, us = check_inputs(zs, us, self.structure.dim_u)
        if update_first and saver is None:
            out = self._compiled_batch(zs, us)
            if out is not None:
                return out
        if not update_first and self.structure.feedthrough:
            raise ValueError(
                f"update_first=False needs a structure without direct feedthrough, got "
                f"delay {self.structure.delay}: update(z[k], u[k]) after predict(u[k]) "
                f"would need the next input"
            )
        return self._batch_loop(zs, us, bool(update_first), saver)

    def _compiled_batch(self, zs: np.ndarray, us: np.ndarray):
        """A compiled :meth:`batch_filter` (update first, no saver) on validated ``zs``
        ``(N,)`` and ``us`` ``(N, m)``, or None where there is none (the loop runs)."""
        return None

    def _batch_loop(self, zs: np.ndarray, us: np.ndarray, update_first: bool, saver):
        """:meth:`batch_filter` as the per-sample loop, on validated sequences."""
        if self.structure.dim_u == 1:
            us = us[:, 0]
        N, d = zs.size, self.x.shape[0]
        means, means_p = np.zeros((N, d, 1)), np.zeros((N, d, 1))
        covs, covs_p = np.zeros((N, d, d)), np.zeros((N, d, d))
        for k in range(N):
            if not update_first:
                self.predict(us[k])
                means_p[k], covs_p[k] = self.x, self.P
            self._update_at(zs[k], us[k])
            means[k], covs[k] = self.x, self.P
            if update_first:
                self.predict(us[k])
                means_p[k], covs_p[k] = self.x, self.P
            if saver is not None:
                saver.save()
        return means, covs, means_p, covs_p


def _filterpy_inputs(owner: str, Fs, Qs, Hs, Rs, Bs, us):
    """``us`` from filterpy's ``batch_filter`` keywords; TypeError for the matrices."""
    if Fs is not None:
        try:
            legacy = np.ndim(Fs) <= 2 and np.asarray(Fs).dtype.kind in "biuf"
        except ValueError:  # ragged
            legacy = False
        if not legacy or us is not None:
            raise TypeError(
                f"{owner}.batch_filter does not take Fs: the estimator builds F_k from the "
                f"data (pass the inputs as us=)"
            )
        warnings.warn(
            f"{owner}.batch_filter(zs, us): pass the inputs by keyword, "
            f"batch_filter(zs, us=us) (the second positional argument is filterpy's Fs; "
            f"taking it as us ends in 0.3)",
            FutureWarning,
            stacklevel=3,
        )
        us = Fs
    given = [name for name, v in (("Qs", Qs), ("Hs", Hs), ("Rs", Rs), ("Bs", Bs)) if v is not None]
    if given:
        raise TypeError(
            f"{owner}.batch_filter does not take {', '.join(given)}: the estimator builds "
            f"H_k and the input row from the data and keeps the noise settings it was "
            f"constructed with (pass saver= by keyword)"
        )
    if us is None:
        raise TypeError(f"{owner}.batch_filter needs the inputs: batch_filter(zs, us=us)")
    return us
