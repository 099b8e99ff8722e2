"""The structure of a state-space model of the family: :class:`SSStructure`.

The transfer-function family's :class:`~robustid.model.esr.Structure` has one output and
lays out the ESR parameter vector; the state-space family has several outputs and its
own parameters (the matrices of :class:`~robustid.subspace.StateSpaceModel`), so its
structure is this small record: what :func:`~robustid.subspace.identify_ss` is asked to
estimate, built once from its arguments and passed whole to the start, the refinement and
``identify(model=)``'s family choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import check_order

__all__ = ["SSStructure", "as_delay"]


def as_delay(delay, m: int) -> np.ndarray:
    """``delay`` (an int or one per input, MATLAB's ``nk >= 0``) as an int array (m,)."""
    d = np.asarray(delay)
    if d.dtype.kind not in "iu" and not (d.dtype.kind == "f" and np.all(d == np.round(d))):
        raise TypeError(f"delay must be an integer or a sequence of integers, got {delay!r}")
    d = np.broadcast_to(d, (m,)) if d.ndim == 0 else d
    if d.shape != (m,):
        raise ValueError(f"delay must be one integer or {m} (one per input), got shape "
                         f"{np.shape(delay)}")
    if np.any(d < 0):
        raise ValueError(f"delay must be >= 0, got {np.asarray(delay).tolist()}")
    return d.astype(int)


@dataclass(frozen=True)
class SSStructure:
    r"""Structure of a state-space model: order ``n``, ``m`` inputs, ``p`` outputs, the
    input delays and whether the operating point is estimated.

    .. math::

        x[k+1] = A x + B (ũ − u_0) + K e, \qquad y = C x + D (ũ − u_0) + y_0 + e,

    ``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m), ``K`` (n, p), ``ũ_j[k] =
    u_j[k − max(nk_j − 1, 0)]``; the column ``D[:, j]`` is free where ``nk_j = 0``
    (:attr:`feedthrough`), else 0; ``offset=False`` fixes ``u_0 = 0`` and ``y_0 = 0``.

    Parameters
    ----------
    order : int
        ``n >= 1``.
    dim_u, dim_y : int
        Inputs ``m >= 1`` and outputs ``p >= 1``.
    delay : int or sequence of m ints
        ``nk_j >= 0`` per input (stored as a tuple).
    offset : bool
        Estimate the operating point ``(u0, y0)``.

    Examples
    --------
    >>> s = SSStructure(2, dim_u=2, dim_y=3, delay=[0, 2])
    >>> s.delay, s.feedthrough.tolist(), s.offset
    ((0, 2), [True, False], True)
    >>> SSStructure(2, dim_u=2, dim_y=1, delay=[0, 2]).transfer_function()
    Structure(order=2, dim_u=2, delay=[0, 2], offset=True)
    """

    order: int
    dim_u: int
    dim_y: int
    delay: tuple[int, ...] = (0,)
    offset: bool = True

    def __post_init__(self):
        object.__setattr__(self, "order", check_order(self.order))
        object.__setattr__(self, "dim_u", check_order(self.dim_u, "dim_u"))
        object.__setattr__(self, "dim_y", check_order(self.dim_y, "dim_y"))
        delay = tuple(int(d) for d in as_delay(self.delay, self.dim_u))
        object.__setattr__(self, "delay", delay)
        object.__setattr__(self, "offset", bool(self.offset))

    @classmethod
    def of(cls, u, y, order: int, delay=0, offset: bool = True) -> SSStructure:
        """The structure of ``order``, ``delay`` and ``offset`` for inputs ``u`` (N,) or
        (N, m) and outputs ``y`` (N,) or (N, p).

        Examples
        --------
        >>> import numpy as np
        >>> SSStructure.of(np.zeros((9, 2)), np.zeros(9), 3, delay=1)
        SSStructure(order=3, dim_u=2, dim_y=1, delay=(1, 1), offset=True)
        """
        dims = [1 if np.ndim(a) == 1 else np.shape(a)[1] for a in (u, y)]
        return cls(order, *dims, delay, offset)

    @property
    def feedthrough(self) -> np.ndarray:
        """The free columns of ``D``, bool (m,): the inputs with ``nk_j = 0``."""
        return np.asarray(self.delay) == 0

    def transfer_function(self):
        """The transfer-function family's :class:`~robustid.model.esr.Structure` of the same
        order, delays and offset (one output only: ``model="auto"``'s other family).

        Returns
        -------
        robustid.model.esr.Structure
        """
        from ..model import esr

        if self.dim_y != 1:
            raise ValueError(f"a transfer-function structure has one output, got "
                             f"dim_y={self.dim_y}")
        return esr.Structure(self.order, self.dim_u, self.delay, self.offset)
