r"""The extended state representation (ESR) of a SISO plant (:ref:`theory-conventions`,
:ref:`theory-esr`, thesis T 6–31).

A strictly proper transfer function of order ``n``

.. math::

    H(z) = \frac{b_1 z^{n-1} + \dots + b_n}{z^n + a_1 z^{n-1} + \dots + a_n}

is written in observable canonical form with ``y`` the *last* state (T 6–7),

.. math::

    x[k+1] = J x[k] + \theta_a y[k] + \theta_b u[k] + w[k], \qquad y[k] = x_n[k],

with :math:`\theta_a = [-a_n, \dots, -a_1]^T` and :math:`\theta_b = [b_n, \dots, b_1]^T`.
Stacking ``s = [x; θa; θb]`` (length ``3n``) gives the ESR, linear in ``s`` once the
measured ``y[k]`` and ``u[k]`` are put into the transition matrix :math:`F_k` (T 13–31).

Public coefficient arrays are always in transfer-function order: ``a = [a1 … an]``
(``den = [1, a1 … an]``) and ``b = [b1 … bn]`` (``num``). The internal ESR order
(``θ = [θa; θb]``) never leaves this module and the filters built on it.
"""

from __future__ import annotations

import math

import control
import numpy as np

from .._checks import as_real_array, as_signal, check_order, check_positive

__all__ = [
    "Structure",
    "as_structure",
    "check_delay",
    "delay_inputs",
    "shift_matrix",
    "measurement_matrix",
    "transition_matrix",
    "theta_from_ab",
    "ab_from_theta",
    "tf_from_ab",
    "ab_from_tf",
    "canonical_ss",
    "reconstruct_state",
]


def shift_matrix(order: int) -> np.ndarray:
    """The ``(n, n)`` shift matrix ``J`` (ones on the sub-diagonal), :eq:`ocf`.

    Examples
    --------
    >>> shift_matrix(3)
    array([[0., 0., 0.],
           [1., 0., 0.],
           [0., 1., 0.]])
    """
    n = check_order(order)
    return np.eye(n, k=-1)


def measurement_matrix(order: int) -> np.ndarray:
    """The ``(1, 3n)`` measurement matrix ``H`` that picks ``x_n`` (:eq:`esr-transition`, T 14).

    Examples
    --------
    >>> measurement_matrix(2)
    array([[0., 1., 0., 0., 0., 0.]])
    """
    n = check_order(order)
    H = np.zeros((1, 3 * n))
    H[0, n - 1] = 1.0
    return H


def transition_matrix(z: float, u: float, order: int) -> np.ndarray:
    """The ESR transition matrix :math:`F_k` of :eq:`esr-transition` (T 13, 22).

    .. math::

        F_k = \\begin{bmatrix} J & z[k] I_n & u[k] I_n \\\\ 0 & I_{2n} \\end{bmatrix}

    Parameters
    ----------
    z, u : float
        The measured (or cleaned) output and the input at sample ``k``.
    order : int
        Plant order ``n``.

    Returns
    -------
    ndarray, shape (3n, 3n)

    Examples
    --------
    >>> transition_matrix(2.0, 3.0, 1)
    array([[0., 2., 3.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    n = check_order(order)
    F = np.eye(3 * n)
    F[:n, :n] = shift_matrix(n)
    idx = np.arange(n)
    F[idx, n + idx] = z
    F[idx, 2 * n + idx] = u
    return F


def _ab_arrays(a, b) -> tuple[np.ndarray, np.ndarray]:
    a = as_signal(a, "a", allow_nan=False)
    b = as_signal(b, "b", allow_nan=False)
    if a.size < 1:
        raise ValueError("a must hold at least one coefficient (a1 … an)")
    if b.size != a.size:
        raise ValueError(f"b must have the same length as a ({a.size}), got {b.size}")
    return a, b


def theta_from_ab(a, b) -> np.ndarray:
    """ESR parameter vector ``θ = [θa; θb] = [-an … -a1, bn … b1]`` (:ref:`theory-conventions`).

    Examples
    --------
    >>> theta_from_ab([-1.8, 1.3, -0.4], [1.0, 0.0, 0.0])
    array([ 0.4, -1.3,  1.8,  0. ,  0. ,  1. ])
    """
    a, b = _ab_arrays(a, b)
    return np.concatenate([-a[::-1], b[::-1]])


def ab_from_theta(theta) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`theta_from_ab`: ``(a, b)`` in transfer-function order.

    Parameters
    ----------
    theta : array_like, shape (..., 2n)
        One parameter vector or a history of them (leading axes are kept).

    Examples
    --------
    >>> a, b = ab_from_theta([0.4, -1.3, 1.8, 0.0, 0.0, 1.0])
    >>> a, b
    (array([-1.8,  1.3, -0.4]), array([1., 0., 0.]))
    """
    try:
        theta = np.asarray(theta, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("theta must be a numeric array of shape (..., 2n)") from None
    if theta.ndim < 1 or theta.shape[-1] < 2 or theta.shape[-1] % 2:
        raise ValueError(f"theta must have an even length 2n >= 2, got shape {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta must be finite")
    n = theta.shape[-1] // 2
    return -theta[..., n - 1 :: -1] + 0.0, theta[..., : n - 1 : -1].copy()


def tf_from_ab(a, b, dt: float = 1.0, delay=1, b0=None) -> control.TransferFunction:
    """The plant ``B(z) / (A(z) z^(nk − 1))`` as a ``control.TransferFunction``.

    ``num = b``, ``den = [1, a1 … an]`` followed by ``nk − 1`` zeros (poles at the
    origin for an input delay ``nk``, :eq:`delay-tf`). A direct feedthrough (``nk = 0``,
    :ref:`theory-every-plant`) is proper: ``num = [b0, b1 … bn]`` over ``den = [1, a1 … an]``.
    A 2-D ``b`` of shape ``(m, n)`` (one numerator per input) gives a 1×m transfer
    function with a shared ``A``.

    Parameters
    ----------
    a : array_like (n,)
    b : array_like (n,) or (m, n)
    dt : float
        Sample time.
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0``.
    b0 : float or array_like (m,), optional
        Feedthrough coefficients ``b0_j`` of the inputs with ``nk_j = 0`` (entries of the
        other inputs must be 0); zeros by default.

    Examples
    --------
    >>> G = tf_from_ab([-1.8, 1.3, -0.4], [1.0, 0.0, 0.0])
    >>> round(float(G.dcgain()), 9)
    10.0
    >>> tf_from_ab([-0.5], [2.0], delay=3).den[0][0]
    array([ 1. , -0.5,  0. ,  0. ])
    >>> tf_from_ab([-0.5], [2.0], delay=0, b0=1.0).num[0][0]
    array([1., 2.])
    """
    dt = check_positive(dt, "dt")
    b_arr = np.asarray(b, dtype=float)
    rows = [_ab_arrays(a, row) for row in (b_arr if b_arr.ndim == 2 else [b])]
    if not rows:
        raise ValueError("b must hold at least one row (one per input)")
    nk = check_delay(delay, len(rows))
    d0 = np.zeros(len(rows)) if b0 is None else np.asarray(b0, dtype=float).reshape(-1)
    if d0.shape != (len(rows),) or not np.all(np.isfinite(d0)):
        raise ValueError(f"b0 must hold {len(rows)} finite values (one per input), got {b0!r}")
    if np.any(d0[np.asarray(nk) > 0]):
        raise ValueError(f"b0 must be 0 for the inputs with delay >= 1 (delay {nk}), got {b0!r}")
    nums, dens = [], []
    for (ar, br), d, d0_j in zip(rows, nk, d0, strict=True):
        nums.append(np.concatenate([[d0_j], br]) if d == 0 else br)
        dens.append(np.concatenate([[1.0], ar, np.zeros(max(d - 1, 0))]))
    if b_arr.ndim == 2:
        return control.tf([nums], [dens], dt)
    return control.tf(nums[0], dens[0], dt)


def ab_from_tf(tf, order: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``(a, b)`` of a strictly proper SISO discrete transfer function.

    The denominator is normalised to be monic and the numerator padded on the left to
    ``n`` coefficients ``b1 … bn``. ``order`` (default: the denominator degree) may be
    larger than the degree; the extra coefficients are zero.

    Examples
    --------
    >>> import control
    >>> ab_from_tf(control.tf([2.0], [1.0, -0.5], 1.0))
    (array([-0.5]), array([2.]))
    """
    if not isinstance(tf, control.TransferFunction):
        raise TypeError(f"tf must be a control.TransferFunction, got {type(tf).__name__}")
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise ValueError("tf must be SISO")
    num = np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float)))
    den = np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float)))
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    den = np.trim_zeros(den, "f")
    deg = den.size - 1
    if deg < 1:
        raise ValueError("tf must have a denominator of degree >= 1")
    if num.size > deg:
        raise ValueError("tf must be strictly proper (relative degree >= 1)")
    n = deg if order is None else check_order(order)
    if n < deg:
        raise ValueError(f"order must be >= the denominator degree {deg}, got {n}")
    num, den = num / den[0], den / den[0]
    a = np.zeros(n)
    a[:deg] = den[1:]
    b = np.zeros(n)
    b[deg - num.size : deg] = num
    return a, b


def canonical_ss(a, b, dt: float = 1.0) -> control.StateSpace:
    """The observable canonical realisation of :ref:`theory-conventions` (T 6–7) as
    ``control.StateSpace``.

    ``A = J + θa e_nᵀ``, ``B = θb``, ``C = e_nᵀ``, ``D = 0``.

    Examples
    --------
    >>> import control
    >>> sys = canonical_ss([-0.5], [2.0])
    >>> control.ss2tf(sys).num[0][0]
    array([2.])
    """
    a, b = _ab_arrays(a, b)
    n = a.size
    theta = theta_from_ab(a, b)
    A = shift_matrix(n)
    A[:, n - 1] += theta[:n]
    C = np.zeros((1, n))
    C[0, n - 1] = 1.0
    return control.ss(A, theta[n:].reshape(n, 1), C, np.zeros((1, 1)), check_positive(dt, "dt"))


def reconstruct_state(theta, u_past, y_past) -> np.ndarray:
    """Observable-canonical state ``x[k+1]`` from the last ``n`` samples (:ref:`theory-start`).

    .. math::

        x_1[k+1] = \\theta_{a,1} y[k] + \\theta_{b,1} u[k], \\quad
        x_i[k+1] = x_{i-1}[k] + \\theta_{a,i} y[k] + \\theta_{b,i} u[k],

    unrolled: :math:`x[k+1] = \\sum_{j=0}^{n-1} J^j (\\theta_a y[k-j] + \\theta_b u[k-j])`,
    exact for a noise-free plant because :math:`J^n = 0`.

    Parameters
    ----------
    theta : array_like, shape (2n,)
        ESR parameters ``[θa; θb]``.
    u_past, y_past : array_like, shape (n,)
        ``u[k-n+1] … u[k]`` and ``y[k-n+1] … y[k]`` (oldest first).

    Returns
    -------
    ndarray, shape (n,)
        The state at ``k + 1``; its last entry is the one-step prediction of ``y``.

    Examples
    --------
    >>> reconstruct_state([0.5, 2.0], [1.0], [4.0])   # y[k+1] = 0.5 y[k] + 2 u[k]
    array([4.])
    """
    theta = as_signal(theta, "theta", allow_nan=False)
    n = theta.size // 2
    u_past = as_signal(u_past, "u_past", allow_nan=False)
    y_past = as_signal(y_past, "y_past", allow_nan=False)
    if theta.size != 2 * n or n < 1:
        raise ValueError(f"theta must have an even length 2n >= 2, got {theta.size}")
    if u_past.size != n or y_past.size != n:
        raise ValueError(f"u_past and y_past must each hold the last {n} samples")
    x = np.zeros(n)
    for uk, yk in zip(u_past, y_past, strict=True):
        x = np.concatenate([[0.0], x[:-1]]) + theta[:n] * yk + theta[n:] * uk
    return x


# --------------------------------------------------------------------------------------
# The general model of a real plant: several inputs, input delays, an offset (theory page,
# "The model of a real plant")


def check_delay(delay, dim_u: int = 1) -> tuple[int, ...]:
    """Input delays ``nk_j >= 0`` (MATLAB's ``nk``) as a tuple of ``dim_u`` ints.

    ``delay`` is one int for every input or one per input; ``nk = 1`` is the thesis'
    structure (the input acts after one sample), ``nk = 0`` a direct feedthrough (the
    input acts in the same sample, :ref:`theory-every-plant`).

    Raises
    ------
    ValueError
        For a negative delay, a non-integer one or a per-input delay whose length is not
        ``dim_u`` (the message names ``delay`` and both shapes).

    Examples
    --------
    >>> check_delay(2, 3)
    (2, 2, 2)
    >>> check_delay([0, 3], 2)
    (0, 3)
    """
    values = np.atleast_1d(np.asarray(delay, dtype=object))
    if values.ndim != 1 or values.size not in (1, dim_u):
        raise ValueError(
            f"delay must be an int or {dim_u} ints (one per input, shape ({dim_u},)), "
            f"got {delay!r} of shape {np.shape(values)}"
        )
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise ValueError(f"delay must hold integers >= 0, got {delay!r}")
        if v < 0:
            raise ValueError(
                f"delay must be >= 0 (samples before the input acts; 0 is direct "
                f"feedthrough), got {delay!r} (shape {np.shape(values)} for dim_u={dim_u})"
            )
        out.append(int(v))
    return tuple(out * dim_u) if len(out) == 1 else tuple(out)


def delay_inputs(u, delay) -> np.ndarray:
    """The regressor inputs ``ũ_j[k] = u_j[k - nk_j + 1]`` of the ESR (:ref:`theory-real-plant`).

    Samples before the start of the record are taken equal to the first one (the plant
    is assumed at rest at its first input). A direct feedthrough (``nk_j = 0``) has the
    regressor of ``nk_j = 1`` (its ``b1 … bn`` act on ``u_j[k] …``); its ``b0_j u_j[k]``
    enters the measurement ``z[k]`` (:meth:`Structure.measurement_matrix`).

    Parameters
    ----------
    u : array_like, shape (N,) or (N, m)
        Inputs.
    delay : int or sequence of m ints
        ``nk_j >= 0``.

    Returns
    -------
    ndarray, shape (N, m)

    Examples
    --------
    >>> delay_inputs([1.0, 2.0, 3.0, 4.0], 3)[:, 0]
    array([1., 1., 1., 2.])
    """
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if u.ndim != 2:
        raise ValueError(f"u must have shape (N,) or (N, m), got {u.shape}")
    nk = check_delay(delay, u.shape[1])
    out = np.empty_like(u)
    for j, d in enumerate(nk):
        lag = max(d - 1, 0)
        if lag == 0:
            out[:, j] = u[:, j]
        elif u.shape[0]:
            out[:lag, j] = u[0, j]
            out[lag:, j] = u[: u.shape[0] - lag, j]
    return out


class Structure:
    r"""Model structure of a plant of order ``n`` with ``m`` inputs (:ref:`theory-real-plant`).

    .. math::

        A(q) y[k] = \sum_j B_j(q) u_j[k - nk_j + 1] + c + e[k]

    The ESR state is ``s = [x; θa; θb_1; …; θb_m; (b0); (θc)]`` of length
    ``dim_x = n (2 + m) + m0 + offset``: ``n`` plant states, ``n`` denominator parameters,
    ``n`` numerator parameters per input, one constant feedthrough ``b0_j`` for each of
    the ``m0`` inputs with ``nk_j = 0`` (:ref:`theory-every-plant`: ``B_j(q) = b0_j + b1_j
    q⁻¹ + … + bn_j q⁻ⁿ``, the state recursion unchanged, the measurement
    ``z[k] = x_n[k] + Σ_j b0_j u_j[k] + v[k]``) and, with ``offset=True``, one constant
    ``θc = c`` that enters the first state (``G = e_1``). Public parameter vectors are in
    transfer-function order ``[a1 … an, b_11 … b_1n, …, b_m1 … b_mn, (b0_j …), (c)]``.

    Parameters
    ----------
    order : int
        ``n >= 1``.
    dim_u : int
        Number of inputs ``m >= 1``.
    delay : int or sequence of m ints
        Input delays ``nk_j >= 0`` (0: direct feedthrough).
    offset : bool
        Estimate the constant ``c`` (operating point).

    Examples
    --------
    >>> s = Structure(2, dim_u=2, delay=[1, 3], offset=True)
    >>> s.dim_x, s.n_theta, s.delay
    (9, 7, (1, 3))
    >>> a, b, c = s.split(s.theta_esr([-1.5, 0.7], [[1.0, 0.5], [0.0, 2.0]], 0.3))
    >>> a, b[1], c
    (array([-1.5,  0.7]), array([0., 2.]), 0.3)
    >>> f = Structure(1, dim_u=2, delay=(0, 2))
    >>> f.feedthrough, f.n_theta, f.names()
    ((0,), 4, ['a1', 'b1_1', 'b2_1', 'b1_0'])
    >>> f.b0(f.theta_esr([-0.5], [[1.0], [2.0]], b0=[3.0, 0.0]))
    array([3., 0.])
    """

    __slots__ = ("order", "dim_u", "delay", "offset")

    def __init__(self, order: int, dim_u: int = 1, delay=1, offset: bool = False):
        self.order = check_order(order)
        self.dim_u = check_order(dim_u, "dim_u")
        self.delay = check_delay(delay, self.dim_u)
        if not isinstance(offset, bool | np.bool_):
            raise TypeError(f"offset must be a bool, got {offset!r}")
        self.offset = bool(offset)

    def __eq__(self, other) -> bool:
        return isinstance(other, Structure) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def _key(self):
        return (self.order, self.dim_u, self.delay, self.offset)

    def __repr__(self) -> str:
        return (
            f"Structure(order={self.order}, dim_u={self.dim_u}, "
            f"delay={list(self.delay)}, offset={self.offset})"
        )

    @property
    def feedthrough(self) -> tuple[int, ...]:
        """Indices ``j`` of the inputs with a direct feedthrough (``nk_j = 0``)."""
        return tuple(j for j, d in enumerate(self.delay) if d == 0)

    @property
    def lags(self) -> tuple[int, ...]:
        """Regressor lags ``max(nk_j − 1, 0)``: ``ũ_j[k] = u_j[k − lag_j]``."""
        return tuple(max(d - 1, 0) for d in self.delay)

    @property
    def feed_positions(self) -> np.ndarray:
        """Positions of ``b0_j`` (one per :attr:`feedthrough` input) in the ESR state."""
        start = self.order * (2 + self.dim_u)
        return np.arange(start, start + len(self.feedthrough), dtype=np.int64)

    @property
    def n_theta(self) -> int:
        """Number of parameters ``n (1 + m) + m0 + offset`` (``m0``: feedthrough inputs)."""
        return self.order * (1 + self.dim_u) + len(self.feedthrough) + int(self.offset)

    @property
    def dim_x(self) -> int:
        """Length of the extended state ``n + n_theta``."""
        return self.order + self.n_theta

    @property
    def siso(self) -> bool:
        """True for one input, delay 1 and no offset (the thesis' structure)."""
        return self.dim_u == 1 and self.delay == (1,) and not self.offset

    def as_b(self, b) -> np.ndarray:
        """Numerators as an ``(m, n)`` array (a 1-D ``(n,)`` is accepted for ``m = 1``)."""
        b = np.asarray(b, dtype=float)
        if b.ndim == 1 and self.dim_u == 1:
            b = b[None, :]
        if b.shape != (self.dim_u, self.order):
            raise ValueError(
                f"b must have shape ({self.dim_u}, {self.order}) (one row per input), "
                f"got {b.shape}"
            )
        return b

    def as_b0(self, b0) -> np.ndarray:
        """Feedthrough coefficients as an ``(m,)`` array (None: zeros); entries of inputs
        with ``nk_j >= 1`` must be 0."""
        if b0 is None:
            return np.zeros(self.dim_u)
        v = np.asarray(b0, dtype=float).reshape(-1)
        if v.shape != (self.dim_u,):
            raise ValueError(f"b0 must have shape ({self.dim_u},) (one per input), got {v.shape}")
        if np.any(v[np.asarray(self.delay) > 0]):
            raise ValueError(f"b0 must be 0 for the inputs with delay >= 1 ({self.delay}), got {v}")
        return v

    def theta_esr(self, a, b, c: float = 0.0, b0=None) -> np.ndarray:
        """ESR parameters ``[θa; θb_1; …; θb_m; (b0); (θc)]`` from ``a``, ``b``, ``c``, ``b0``."""
        n = self.order
        a = np.asarray(a, dtype=float).reshape(-1)
        if a.size != n:
            raise ValueError(f"a must have {n} coefficients, got {a.size}")
        b = self.as_b(b)
        parts = [-a[::-1], *(row[::-1] for row in b), self.as_b0(b0)[list(self.feedthrough)]]
        if self.offset:
            parts.append([float(c)])
        return np.concatenate(parts)

    def b0(self, theta_esr) -> np.ndarray:
        """Feedthrough ``b0 (..., m)`` from ESR parameters (0 for inputs with ``nk_j >= 1``)."""
        t = np.asarray(theta_esr, dtype=float)
        if t.shape[-1] != self.n_theta:
            raise ValueError(f"theta must have {self.n_theta} entries, got {t.shape[-1]}")
        out = np.zeros((*t.shape[:-1], self.dim_u))
        start = self.order * (1 + self.dim_u)
        out[..., list(self.feedthrough)] = t[..., start : start + len(self.feedthrough)]
        return out

    def split(self, theta_esr) -> tuple[np.ndarray, np.ndarray, float]:
        """``(a (n,), b (m, n), c)`` from ESR parameters (``c = 0`` without offset).

        Leading axes of a history ``(..., n_theta)`` are kept.
        """
        t = np.asarray(theta_esr, dtype=float)
        n, m = self.order, self.dim_u
        if t.shape[-1] != self.n_theta:
            raise ValueError(f"theta must have {self.n_theta} entries, got {t.shape[-1]}")
        a = -t[..., n - 1 :: -1] + 0.0
        b = t[..., n : n * (1 + m)].reshape(*t.shape[:-1], m, n)[..., ::-1].copy()
        c = t[..., -1] + 0.0 if self.offset else np.zeros(t.shape[:-1])
        return a, b, (float(c) if np.ndim(c) == 0 else c)

    def public(self, theta_esr) -> np.ndarray:
        """Transfer-function order ``[a, b_1, …, b_m, (b0_j …), (c)]`` of ESR parameters."""
        t = np.asarray(theta_esr, dtype=float)
        a, b, c = self.split(t)
        parts = [a, b.reshape(*t.shape[:-1], -1), self.b0(t)[..., list(self.feedthrough)]]
        if self.offset:
            parts.append(np.asarray(c)[..., None])
        return np.concatenate(parts, axis=-1)

    def from_public(self, theta) -> np.ndarray:
        """Inverse of :meth:`public`."""
        t = np.asarray(theta, dtype=float).reshape(-1)
        if t.size != self.n_theta:
            raise ValueError(f"theta must have {self.n_theta} entries, got {t.size}")
        n, m = self.order, self.dim_u
        c = t[-1] if self.offset else 0.0
        b0 = np.zeros(m)
        b0[list(self.feedthrough)] = t[n * (1 + m) : n * (1 + m) + len(self.feedthrough)]
        return self.theta_esr(t[:n], t[n : n * (1 + m)].reshape(m, n), c, b0)

    def names(self) -> list[str]:
        """Parameter names in public order: ``a1 … an``, ``b1 … bn`` (``b{j}_{i}`` for
        several inputs), ``b0`` (``b{j}_0``) of the feedthrough inputs and ``c``."""
        n, m = self.order, self.dim_u
        out = [f"a{i + 1}" for i in range(n)]
        for j in range(m):
            out += [f"b{i + 1}" if m == 1 else f"b{j + 1}_{i + 1}" for i in range(n)]
        out += ["b0" if m == 1 else f"b{j + 1}_0" for j in self.feedthrough]
        return out + (["c"] if self.offset else [])

    def inputs(self, u) -> np.ndarray:
        """Validated inputs as an ``(N, m)`` float array (NaN allowed)."""
        v = as_real_array(u, "u", "a numeric array of shape (N,) or (N, m)")
        if v.ndim == 1 and self.dim_u == 1:
            v = v[:, None]
        if v.ndim != 2 or v.shape[1] != self.dim_u:
            raise ValueError(
                f"u must have shape (N, {self.dim_u}) for dim_u={self.dim_u}, got {v.shape}"
            )
        return v

    def regressors(self, u) -> np.ndarray:
        """The delayed inputs ``ũ (N, m)`` of :func:`delay_inputs`."""
        return delay_inputs(self.inputs(u), self.delay)

    def tf(self, a, b, dt: float = 1.0, b0=None) -> control.TransferFunction:
        """The plant ``B_j(z) / (A(z) z^(nk_j − 1))`` (1×m; SISO for ``m = 1``); proper
        (``num = [b0_j, b1_j … bn_j]``) for ``nk_j = 0``."""
        return tf_from_ab(a, self.as_b(b), dt=dt, delay=self.delay, b0=self.as_b0(b0))

    def dc_offset(self, a, c: float) -> float:
        """``y0 = c / A(1)``: the output level the offset alone settles at (``u = 0``)."""
        A1 = 1.0 + float(np.sum(a))
        return float(c) / A1 if A1 != 0.0 else math.nan

    def transition_matrix(self, z: float, u_reg) -> np.ndarray:
        """``F_k`` of :eq:`miso-transition` for the measured (cleaned) ``z[k]`` and regressors
        ``ũ[k]``."""
        n, m = self.order, self.dim_u
        u_reg = np.asarray(u_reg, dtype=float).reshape(-1)
        F = np.eye(self.dim_x)
        F[:n, :n] = shift_matrix(n)
        idx = np.arange(n)
        F[idx, n + idx] = z
        for j in range(m):
            F[idx, (2 + j) * n + idx] = u_reg[j]
        if self.offset:
            F[0, self.dim_x - 1] = 1.0
        return F

    def measurement_matrix(self, u=None) -> np.ndarray:
        """``H_k`` of shape ``(1, dim_x)``: picks ``x_n`` and, for each feedthrough input,
        ``u_j[k] b0_j`` (:ref:`theory-every-plant`).

        Parameters
        ----------
        u : array_like (m,), optional
            The current raw input ``u[k]``; needed only with a feedthrough.
        """
        H = np.zeros((1, self.dim_x))
        H[0, self.order - 1] = 1.0
        if self.feedthrough:
            if u is None:
                raise ValueError(
                    f"u: a structure with direct feedthrough (delay {self.delay}) needs the "
                    "current input u[k] in its measurement"
                )
            u = np.asarray(u, dtype=float).reshape(-1)
            H[0, self.feed_positions] = u[list(self.feedthrough)]
        return H

    def reconstruct_state(self, theta_esr, u_past, y_past) -> np.ndarray:
        """Observable-canonical ``x[k+1]`` from the last ``n`` samples (:ref:`theory-start`,
        :ref:`theory-real-plant`).

        Parameters
        ----------
        theta_esr : array_like (n_theta,)
        u_past : array_like (n, m)
            Regressor inputs ``ũ[k-n+1] … ũ[k]`` (oldest first, already delayed).
        y_past : array_like (n,)
        """
        t = np.asarray(theta_esr, dtype=float)
        n, m = self.order, self.dim_u
        u_past = np.asarray(u_past, dtype=float).reshape(n, m)
        y_past = np.asarray(y_past, dtype=float).reshape(n)
        th_b = t[n : n * (1 + m)].reshape(m, n)
        x = np.zeros(n)
        for uk, yk in zip(u_past, y_past, strict=True):
            x = np.concatenate([[0.0], x[:-1]]) + t[:n] * yk + uk @ th_b
            if self.offset:
                x[0] += t[-1]
        return x


def as_structure(order, dim_u: int = 1, delay=1, offset: bool = False, *, defaults) -> Structure:
    """The :class:`Structure` of a public call that takes ``order`` or a whole structure.

    A public entry point keeps the MATLAB spelling (``order``, ``delay=``, ``offset=``)
    and also accepts a :class:`Structure` where the order goes. ``dim_u``, ``delay`` and
    ``offset`` left at the caller's ``defaults`` are the structure's; a value given as
    well must agree with it.

    Parameters
    ----------
    order : int or Structure
        The order ``n`` (the structure is built from the other arguments) or a structure.
    dim_u, delay, offset
        As in :class:`Structure` (``dim_u`` may be None: not known to the caller).
    defaults : dict
        The caller's default value of each argument it takes (names as above); an
        argument missing from it must agree with the structure.

    Raises
    ------
    ValueError
        A ``dim_u``, ``delay`` or ``offset`` that disagrees with the given structure (the
        message names the argument and both values).

    Examples
    --------
    >>> as_structure(3, delay=2, defaults={"delay": 1})
    Structure(order=3, dim_u=1, delay=[2], offset=False)
    >>> s = Structure(3, delay=2, offset=True)
    >>> as_structure(s, delay=1, offset=False, defaults={"delay": 1, "offset": False}) is s
    True
    >>> as_structure(s, delay=4, defaults={"delay": 1})
    Traceback (most recent call last):
    ...
    ValueError: delay=4 disagrees with the structure Structure(order=3, dim_u=1, delay=[2], \
offset=True); give it in the structure only
    """
    if not isinstance(order, Structure):
        return Structure(order, dim_u=1 if dim_u is None else dim_u, delay=delay, offset=offset)
    for name, value in (("dim_u", dim_u), ("delay", delay), ("offset", offset)):
        if value is None and name == "dim_u":
            continue
        if name in defaults and _same(value, defaults[name]):
            continue
        if not _agrees(order, name, value):
            raise ValueError(
                f"{name}={value!r} disagrees with the structure {order!r}; give it in the "
                "structure only"
            )
    return order


def _same(value, default) -> bool:
    """``value`` is the scalar ``default`` (an argument left as the caller's default)."""
    return np.ndim(value) == 0 and not isinstance(value, str) and value == default


def _agrees(structure: Structure, name: str, value) -> bool:
    if name == "delay":
        try:
            return check_delay(value, structure.dim_u) == structure.delay
        except ValueError:
            return False
    return value == getattr(structure, name)
