"""The transfer-function coefficients of a fitted result, read from its parameters.

One mixin for every result that holds ``structure`` (:class:`~robustid.model.esr.Structure`),
``params`` (public order ``[a1 … an, b_1, …, b_m, (b0_j …), (c)]``) and ``dt``:
:class:`robustid.Model` and :class:`robustid.likelihood.MLResult`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PublicCoefficients"]


class PublicCoefficients:
    """``a``, ``b``, ``b0``, ``c`` and ``tf`` of ``params`` under ``structure``.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid.model.esr import Structure
    >>> class Fit(PublicCoefficients):
    ...     structure, params, dt = Structure(1, offset=True), np.array([-0.5, 2.0, 1.0]), 0.1
    >>> fit = Fit()
    >>> fit.a, fit.b, fit.b0, fit.c
    (array([-0.5]), array([2.]), array([0.]), 1.0)
    """

    def _split(self):
        return self.structure.split(self.structure.from_public(self.params))

    @property
    def a(self) -> np.ndarray:
        """Denominator ``a1 … an`` (``den = [1, a]``), (n,)."""
        return self._split()[0]

    @property
    def b(self) -> np.ndarray:
        """Numerators: ``(n,)`` for one input, ``(m, n)`` for several."""
        b = self._split()[1]
        return b[0] if self.structure.dim_u == 1 else b

    @property
    def b0(self) -> np.ndarray:
        """Direct feedthrough ``b0_j`` of each input, ``(m,)`` (0 where ``nk_j >= 1``)."""
        return self.structure.b0(self.structure.from_public(self.params))

    @property
    def c(self) -> float:
        """The constant ``c`` of ``A(q) y = Σ B_j(q) u_j + c`` (0 without offset; whether
        there is one is ``structure.offset``, a bool, as ``identify(offset=...)``)."""
        return float(self._split()[2])

    @property
    def tf(self):
        """The plant as a ``control.TransferFunction`` (1×m, sample time ``dt``, delays as
        poles at 0, proper for a direct feedthrough)."""
        a, b, _ = self._split()
        return self.structure.tf(a, b, dt=self.dt, b0=self.b0)
