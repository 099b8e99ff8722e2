"""The result of the robust offline start (:func:`~robustid.robust.offline.initial_guess`):
the :class:`InitialGuess` of a :class:`~robustid.RobustPLID`, its state and covariance, the
fit's parameters and flags, and where the fit left its default path."""

from __future__ import annotations

import functools

import control
import numpy as np

from ...model import esr

__all__ = ["P0_FLOOR", "InitialGuess"]

#: Lower bound on the parameter variances of ``P0`` (the regression covariance ignores the
#: colour of the equation error and would make the PLID over-confident in its start).
P0_FLOOR = 0.01

class InitialGuess:
    """The start of a :class:`~robustid.RobustPLID` from an offline fit (:ref:`theory-start`,
    :ref:`theory-real-plant`).

    Attributes
    ----------
    structure : robustid.model.esr.Structure
        Order, inputs, delays and offset of the model.
    x0 : ndarray, shape (structure.dim_x,)
        Extended state ``[x; θa; θb_1; …; θb_m; (θc)]`` for the filter's first sample
        after the window (index :attr:`start`).
    P0 : ndarray, shape (dim_x, dim_x)
        Its covariance, symmetric: ``max(σ_e², 0.01) I`` on the state block, the 2SLS
        (or regression) covariance plus ``0.01 I`` on the parameter block, in ESR order.
    R, Q : float
        Measurement-noise variance and the state-noise variance it assumes (``Q`` as
        given, else ``Q = R``), split from ``σ_e²`` (module docstring).
    residual_scale : float
        ``σ_e``: robust (MAD) scale of the one-step prediction errors of the accepted
        samples.
    theta : ndarray, shape (structure.n_theta,)
        Parameters in public (transfer-function) order
        ``[a1 … an, b_1 …, …, b_m …, (b0_j …), (c)]``
        (:meth:`robustid.model.esr.Structure.public`; the ESR order is ``x0[n:]``).
    a : ndarray, shape (n,)
    b : ndarray, shape (n,) for one input, (m, n) for several
    b0 : ndarray, shape (m,)
        Direct feedthrough ``b0_j`` (0 for the inputs with ``nk_j >= 1``).
    c : float
        Offset (0 without one).
    tf : control.TransferFunction
        ``B_j(z) / (A(z) z^(nk_j - 1))`` (1×m for several inputs), sample time ``dt``
        (built when first read).
    dt : float
        The sample time of :attr:`tf`.
    outliers : ndarray of bool, shape (window,)
        Samples of the window judged outliers by the model-based cleaner.
    gross_outliers : ndarray of bool, shape (window,)
        Samples flagged by the gross pre-screen (left out of the first fit only), without
        the step responses withdrawn from them (:attr:`screened`).
    screened : bool
        False when some of the pre-screen's flags were withdrawn as step responses (runs at
        an input step within the record's levels: the transient of a step test, mostly at
        one level); :attr:`gross_outliers` then holds the remaining ones, and the later
        screens judge the withdrawn samples by the model only.
    result : RobustRegressionResults or None
        The robust ARX regression of step 2 (None if every method failed and least
        squares was used).
    rows : ndarray of int
        The ``k`` of the ARX rows (target ``y[k+1]``) of the final fit.
    regression : str
        The regression of the final fit: ``"lts"``, ``"lms"``, ``"mm"``, ``"huber"``, or
        ``"ls"`` (least squares: every method failed, or the ``"candidates"`` fallback).
    iv : bool
        Whether the 2SLS step ran.
    fallbacks : tuple of Fallback
        Where the fit left its default path, in the order of the steps (empty: nowhere).
    method : str
        The label of the three above (read-only; the 0.1 form, kept in the model JSON):
        the regression, ``"+iv"`` when the 2SLS step ran (``"iv"`` alone after least
        squares), and in parentheses the :attr:`Fallback.note` of each fallback, e.g.
        ``"lts+iv"`` or ``"huber+iv (lts found no nonsingular subset; mm failed: …)"``.
    start : int
        Index of the sample that :attr:`x0` belongs to (the window length).
    screen_window : int
        Window of the gross pre-screen.

    Examples
    --------
    >>> import numpy as np
    >>> from robustid.robust.offline import initial_guess
    >>> from robustid.data.simulation import simulate, thesis_plant
    >>> data = simulate(thesis_plant(), 1000, epsilon=0.2, magnitude=1000.0, random_state=2)
    >>> guess = initial_guess(data.u, data.z, 3, random_state=0)
    >>> bool(np.allclose(guess.a, [-1.8, 1.3, -0.4], atol=0.15)), guess.x0.shape
    (True, (9,))
    >>> guess.method, guess.fallbacks, bool(guess.outliers[data.outliers].all())
    ('lts+iv', (), True)
    """

    def __init__(
        self,
        *,
        structure: esr.Structure,
        theta_esr,
        P_theta,
        state,
        sigma_e,
        R,
        Q,
        outliers,
        gross,
        result,
        rows,
        regression,
        iv,
        fallbacks=(),
        dt,
        screen,
        screened=True,
    ):
        s = self.structure = structure
        n = s.order
        a, b, c = s.split(theta_esr)
        self.a = a
        self.b = b[0] if s.dim_u == 1 else b
        self.b0 = s.b0(theta_esr)
        self.c = float(c)
        self.theta = s.public(theta_esr)
        self.dt = dt
        self.x0 = np.concatenate([state, theta_esr])
        P0 = np.zeros((s.dim_x, s.dim_x))
        P0[:n, :n] = max(sigma_e**2, P0_FLOOR) * np.eye(n)
        P0[n:, n:] = P_theta + P0_FLOOR * np.eye(s.n_theta)
        self.P0 = 0.5 * (P0 + P0.T)
        self.residual_scale = float(sigma_e)
        self.R, self.Q = float(R), float(Q)
        self.outliers = outliers
        self.gross_outliers = gross
        self.result = result
        self.rows = rows
        self.regression, self.iv = regression, bool(iv)
        self.fallbacks = tuple(fallbacks)
        self.start = outliers.size
        self.screen_window = screen
        self.screened = bool(screened)

    @functools.cached_property
    def tf(self) -> control.TransferFunction:
        """``B_j(z) / (A(z) z^(nk_j - 1))`` (class docstring), built when first asked for: most
        starts (those of :func:`robustid.identify`) never are."""
        return self.structure.tf(self.a, self.b, dt=self.dt, b0=self.b0)

    @property
    def method(self) -> str:
        """The label of :attr:`regression`, :attr:`iv` and :attr:`fallbacks` (class
        docstring)."""
        name = self.regression
        label = "iv" if name == "ls" and self.iv else name + ("+iv" if self.iv else "")
        if self.fallbacks:
            label += f" ({'; '.join(f.note for f in self.fallbacks)})"
        return label

    def __repr__(self) -> str:
        b = np.round(self.b, 4).tolist()
        c = f", c={self.c:.4g}" if self.structure.offset else ""
        return (
            f"InitialGuess(method={self.method!r}, a={np.round(self.a, 4).tolist()}, "
            f"b={b}{c}, R={self.R:.4g})"
        )
