"""The model-based outlier screen (:ref:`theory-model-screen`): :func:`model_screen`.

The cleaner of :func:`~robustid.robust.offline.initial_guess` (step 4 of the
:mod:`robustid.robust.offline.start` docstring) with given parameters, and its helpers: the
robust (MAD) scale of the one-step errors, the floor of that scale, and the call of the
compiled :func:`._kernels.sequential_clean`.
"""

from __future__ import annotations

import numpy as np

from ..._memo import by_content
from .._scale import CLEAN_SIGMAS, mad_scale, median
from ._kernels import raw_errors, sequential_clean
from .arx import arx_regressors, gross_screen

__all__ = ["ScreenRecord", "model_screen"]

#: Cut-off of the model-based cleaner, in robust standard deviations of the one-step error.
CLEAN_CUTOFF = CLEAN_SIGMAS


def _robust_scale(resid: np.ndarray) -> float:
    """:func:`robustid.robust._scale.mad_scale` of the residuals (0 when none is finite)."""
    return mad_scale(resid, empty=0.0)


# the start and each model screen of one identify ask for the same record's floor
@by_content(kept=4)
def _scale_floor(y: np.ndarray) -> float:
    """Smallest residual scale: rounding of ``y`` (a noise-free record fits exactly), and
    half the step of a quantised record (:func:`resolution`): where most one-step errors
    are exactly 0 their MAD is 0, and every change by one step would be an outlier.
    Remembered for the last 4 records (:func:`robustid._memo.by_content`)."""
    finite = np.abs(y[np.isfinite(y)])
    rounding = 1e-9 * max(float(finite.max()) if finite.size else 1.0, 1e-300)
    return max(rounding, 0.5 * resolution(y))


def resolution(y) -> float:
    """The quantisation step of ``y`` (an A/D converter's), else 0: the most frequent gap
    between neighbouring distinct values, when at least 90 % of the samples lie on its
    grid (so that a few outliers off the grid do not hide it).

    Examples
    --------
    >>> resolution(0.25 * np.array([3, 4, 4, 7, 2, 3]) + 100.0)
    0.25
    >>> resolution(np.random.default_rng(0).normal(size=50))
    0.0
    """
    v = np.asarray(y, dtype=float)
    v = v[np.isfinite(v)]
    levels, counts = np.unique(v, return_counts=True)
    if levels.size < 3:
        return 0.0
    gaps = np.diff(levels)
    tol = 1e-9 * max(float(np.max(np.abs(levels))), 1e-300)  # the values' own rounding
    rounded = np.round(gaps / tol)
    values, seen = np.unique(rounded, return_counts=True)
    mode = values[np.argmax(seen)]
    q = float(np.median(gaps[rounded == mode]))  # the gaps themselves, not their rounding
    if not q > 10.0 * tol or seen.max() < 2:
        return 0.0
    steps = (v - levels[np.argmax(counts)]) / q
    on_grid = np.abs(steps - np.round(steps)) <= 1e-6 + 10.0 * tol / q * np.maximum(
        np.abs(steps), 1.0
    )
    return q if np.mean(on_grid) >= 0.9 else 0.0


class _Cleaner:
    """:func:`._kernels.sequential_clean` with the ARX coefficients ``params``
    (:func:`~robustid.robust.offline.arx.arx_regressors` order) on one record: called with
    a scale ``sigma``, it returns ``(flags, y_clean, err)`` of the kernel.

    What does not depend on ``sigma`` is prepared once: the kernel's coefficients and
    inputs, and the centre and scale of the raw one-step errors (how the measured past
    typically misses: a run of flags that the model follows like this, an unmodelled
    transient, is withdrawn, one it misses by far is not). The result of each ``sigma``
    is remembered (a screen that re-takes its scale and finds the same one, or the start's
    cleaning at the scale its candidates were counted at, runs the kernel once).

    A direct feedthrough ``b0_j u_j[t]`` enters the cleaner as one more input,
    ``u_j[t]`` one sample early (``ũ'[t - 1] = u_j[t]``, weights ``[b0_j, 0, …]``): the
    regressor of an ``nk_j = 0`` input is ``u_j`` itself.
    """

    def __init__(self, structure, params, y, ut, gross, first):
        n, m = structure.order, structure.dim_u
        self.params = params
        alpha = np.ascontiguousarray(params[:n])
        beta = params[n : n * (1 + m)].reshape(m, n)
        feed = list(structure.feedthrough)
        if feed:
            early = np.vstack([ut[1:, feed], ut[-1:, feed]])
            ut = np.column_stack([ut, early])
            b0 = np.zeros((len(feed), n))
            b0[:, 0] = params[n * (1 + m) : n * (1 + m) + len(feed)]
            beta = np.vstack([beta, b0])
        beta = np.ascontiguousarray(beta)
        c0 = float(params[-1]) if structure.offset else 0.0
        y, ut, gross = (np.ascontiguousarray(v) for v in (y, ut, gross))
        raw = raw_errors(y, ut, gross, alpha, beta, c0, first + 1, y.size - 1)
        raw = raw[np.isfinite(raw)]
        self._raw = (median(raw) if raw.size else 0.0, _robust_scale(raw))
        self._kernel_args = (y, ut, gross, alpha, beta, c0, first)
        self._max_run = 2 * n + 3
        self._done: dict[float, tuple] = {}

    def __call__(self, sigma):
        sigma = float(sigma)
        if sigma not in self._done:
            follow = (self._raw[0], max(sigma, self._raw[1]))
            self._done[sigma] = sequential_clean(
                *self._kernel_args, sigma, CLEAN_CUTOFF, self._max_run, follow
            )
        return self._done[sigma]


def model_screen(
    structure, theta, u, y, *, prior=None, screen_window: int = 51, gross=None
) -> np.ndarray:
    r"""Outliers judged against what the model ``theta`` predicts (:ref:`theory-model-screen`).

    The cleaner of :func:`initial_guess` (step 4 of the :mod:`robustid.robust.offline.start`
    docstring) with given parameters: walk forward, flag ``y[t]`` when its one-step ARX
    prediction error from the cleaned past exceeds ``CLEAN_CUTOFF`` standard deviations
    (grown like the multi-step error inside a run of flags), and withdraw a long run of
    flags that are not gross (:func:`~robustid.robust.offline.arx.gross_screen`) as an unmodelled
    transient. The scale is the robust scale of the one-step errors of the rows free of
    ``prior`` flags, re-taken once from the cleaner's accepted errors. Without a single
    complete ARX row (too many missing samples) only the gross flags are returned.

    Parameters
    ----------
    structure : robustid.model.esr.Structure
    theta : array_like (n_theta,)
        Parameters in public order ``[a, b_1, …, b_m, (b0_j …), (c)]``.
    u : array_like (N,) or (N, m)
        Inputs (finite).
    y : array_like (N,)
        Output (NaN: missing).
    prior : array_like of bool (N,), optional
        Samples already suspected (left out of the first scale estimate).
    screen_window : int
        Window of the gross screen.
    gross : array_like of bool (N,), optional
        The gross screen of ``y`` with this window, when already computed (it depends on
        ``y`` only: repeated screens of one record share it).

    Returns
    -------
    ndarray of bool, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> rng = np.random.default_rng(1)
    >>> u = np.repeat([1.0, -1.0] * 10, 20)
    >>> y = np.zeros(400)
    >>> for k in range(1, 400):
    ...     y[k] = 0.8 * y[k - 1] + u[k - 1] + 0.05 * rng.normal()
    >>> y[[50, 200]] += 8.0
    >>> np.flatnonzero(model_screen(esr.Structure(1), [-0.8, 1.0], u, y))
    array([ 50, 200])
    """
    return ScreenRecord(structure, u, y, screen_window)(theta, prior, gross)


class ScreenRecord:
    """:func:`model_screen` of one record and structure, for any ``theta``: what does not
    depend on ``theta`` (the regressors, the ARX rows, the scale floor) is prepared once,
    and ``record(theta, prior, gross)`` is ``model_screen(structure, theta, u, y,
    prior=prior, screen_window=screen_window, gross=gross)`` (repeated screens of one
    record: :class:`robustid.identification.pipeline.ModelScreen`).

    Examples
    --------
    >>> import numpy as np
    >>> from robustid import esr
    >>> u = np.repeat([1.0, -1.0] * 10, 20)
    >>> y = np.zeros(400)
    >>> for k in range(1, 400):
    ...     y[k] = 0.8 * y[k - 1] + u[k - 1] + 0.01 * np.cos(k)
    >>> y[[50, 200]] += 8.0
    >>> record = ScreenRecord(esr.Structure(1), u, y)
    >>> np.flatnonzero(record([-0.8, 1.0])), np.flatnonzero(record([-0.8, 1.0], prior=y > 5))
    (array([ 50, 200]), array([ 50, 200]))
    """

    def __init__(self, structure, u, y, screen_window: int = 51):
        self.structure = structure
        self.y = y = np.asarray(y, dtype=float)
        self.ut = structure.regressors(u)
        self.first = structure.order - 1 + max(structure.lags)
        self.window = min(screen_window, max(3, y.size // 5))
        try:
            self.rows = arx_regressors(u, y, structure)
        except ValueError:  # no complete row (e.g. every other sample missing): no scale
            self.rows = None
        self.floor = None if self.rows is None else _scale_floor(y)

    def __call__(self, theta, prior=None, gross=None) -> np.ndarray:
        structure, y = self.structure, self.y
        n = structure.order
        a, b, c = structure.split(structure.from_public(theta))
        b0 = structure.b0(structure.from_public(theta))[list(structure.feedthrough)]
        params = np.concatenate([-a, b.reshape(-1), b0, [c] if structure.offset else []])
        if gross is None:
            gross = gross_screen(y, self.window)
        gross = np.asarray(gross, dtype=bool)
        if self.rows is None:
            return gross & np.isfinite(y)
        phi, target, rows = self.rows
        suspect = gross if prior is None else (gross | np.asarray(prior, dtype=bool))
        lags = rows[:, None] - np.arange(n)
        clean_rows = ~suspect[rows + 1] & ~np.any(suspect[lags], axis=1)
        resid = target - phi @ params
        resid = resid[clean_rows & np.isfinite(resid)]
        floor = self.floor
        sigma = max(_robust_scale(resid) if resid.size else floor, floor)
        clean = _Cleaner(structure, params, y, self.ut, gross, self.first)
        flags, _, err = clean(sigma)
        accepted = err[~flags & np.isfinite(err)]
        if accepted.size:
            flags = clean(max(_robust_scale(accepted), floor))[0]
        return flags & np.isfinite(y)
