"""2-D tracking through gross outliers: RobustKalmanFilter against filterpy and WoLF-IMQ.

The setting (issue #15): a constant-velocity target in the plane, state
``[x, vx, y, vy]``, sample time ``dt = 0.1``, white-noise acceleration with filterpy's
``Q_discrete_white_noise(2, dt, var=0.1)`` per axis, position measured with variance
``r = 10`` per axis. Each measurement is, with probability 5 %, replaced by a gross
outlier: the true position plus, per axis, ``±u·sqrt(r)`` with ``u ~ U(50, 100)`` and a
random sign (50 to 100 noise standard deviations). The target starts at a position drawn
from ``N(0, r)`` with a velocity from ``N(0, 1)`` per axis; every filter starts at 0 with
``P0 = diag(r, 1, r, 1)``, the spread of that start.

Filters, all on the same measurements:

* filterpy's ``KalmanFilter``;
* :class:`robustid.RobustKalmanFilter` with no ψ argument (its default, Hampel's ψ),
  with Huber's ψ, Hampel's and ``psi="imq"`` (WoLF-IMQ's update), default tuning
  (``b = 1.4``, ``r = 4, k = 5``, ``c = 3``), all with the rejection guard (on by
  default for every ψ);
* WoLF-IMQ (Duran-Martin et al., ICML 2024, "Outlier-robust Kalman filtering through
  generalised Bayes"), implemented here from the paper in plain numpy: the weighted
  likelihood filter whose update is the Kalman update with ``R / w²``,
  ``w² = c² / (c² + ||z − H x||²)``, the IMQ weight of the raw innovation of the prior
  mean. Its ``c`` is in measurement units; the same ``c`` as ``psi="imq"``, whose ``c``
  is in units of ``sqrt(r)`` (``R = r I``), is ``c·sqrt(r)``. The paper tunes ``c`` per
  problem (Bayesian optimisation), so a WoLF-IMQ with ``c`` tuned on a grid
  (``GRID``, on the first seeds, by RMSE) is reported too.

Huber's ψ: ``--huber-grid`` adds its RMSE over a grid of ``b`` (the best monotone ψ
cannot match a redescending one here: the class docstring of RobustKalmanFilter).

Printed: the RMSE of the position (pooled over seeds and steps, and the worst seed's)
of each filter next to filterpy's and the tuned WoLF-IMQ's, the cost per
predict+update step relative to filterpy's ``KalmanFilter`` (medians of interleaved
repetitions of one 500-step pass, measured in the same run,
:func:`_timing.median_times`) and the number of
re-acquisitions by the rejection guard over all seeds (false alarms: nothing here loses
the track).

Run from the repository root::

    python benchmarks/tracking.py [--seeds 100] [--steps 500] [--repeats 15]

``--epsilon`` and ``--outliers LOW HIGH`` change the contamination for a check on other
scenarios (``--epsilon 0``: Gaussian noise only; ``--outliers 0 158.1``: outliers
uniform in ±500 m).
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
import warnings

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.linalg import block_diag

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from _timing import describe_setup, median_times  # noqa: E402

from robustid import DivergenceWarning, RobustKalmanFilter  # noqa: E402
from robustid.filters.robust_kf import WOLF_C  # noqa: E402
from robustid.robust.psi import Huber  # noqa: E402

DT, Q_VAR, R_VAR, EPSILON = 0.1, 0.1, 10.0, 0.05
OUTLIER_RANGE = (50.0, 100.0)  # in noise standard deviations sqrt(r), per axis
#: WoLF-IMQ's c grid (m): 1.4 sqrt(r) (2.2 m) times 0.5 ... 8
GRID = 1.4 * np.sqrt(R_VAR) * np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0])
HUBER_GRID = (0.7, 1.0, 1.2, 1.345, 1.4, 1.6, 2.0, 2.5)

F1 = np.array([[1.0, DT], [0.0, 1.0]])
F = block_diag(F1, F1)
H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
Q = block_diag(*[Q_discrete_white_noise(2, dt=DT, var=Q_VAR)] * 2)
R = R_VAR * np.eye(2)
P0 = np.diag([R_VAR, 1.0, R_VAR, 1.0])


def simulate(
    seed: int, steps: int, epsilon: float = EPSILON, outliers: tuple = OUTLIER_RANGE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """True states (steps, 4), measurements (steps, 2, 1) and the outlier mask (steps,).

    ``epsilon`` is the outlier probability, ``outliers`` the range of ``u`` (in noise
    standard deviations); ``(0, 500 / sqrt(r))`` gives outliers uniform in ±500 m.
    """
    rng = np.random.default_rng(seed)
    x = rng.multivariate_normal(np.zeros(4), P0)
    # filterpy's Q_discrete_white_noise(2, dt, var) is G Gᵀ var, G = [dt²/2, dt]ᵀ: a
    # piecewise-constant white acceleration of variance var per axis
    G = block_diag(*[np.array([[0.5 * DT**2], [DT]])] * 2)
    truth = np.empty((steps, 4))
    for k in range(steps):
        x = F @ x + G @ rng.normal(0.0, np.sqrt(Q_VAR), 2)
        truth[k] = x
    zs = truth @ H.T + rng.normal(0.0, np.sqrt(R_VAR), (steps, 2))
    bad = rng.random(steps) < epsilon
    n_bad = int(bad.sum())
    size = rng.uniform(*outliers, (n_bad, 2)) * rng.choice([-1.0, 1.0], (n_bad, 2))
    zs[bad] = truth[bad] @ H.T + size * np.sqrt(R_VAR)
    return truth, zs[:, :, None], bad


class WoLFIMQ:
    """WoLF with the IMQ weight (Duran-Martin et al. 2024, linear-Gaussian case).

    Predict: ``x = F x``, ``P = F P Fᵀ + Q``. Update with the weighted likelihood
    ``w² log N(z | H x, R)``, ``w² = c² / (c² + ||z − H x⁻||²)``: the Kalman update with
    ``R / w²``::

        S = H P Hᵀ + R / w²,   K = P Hᵀ S⁻¹,   x ← x + K (z − H x),   P ← P − K S Kᵀ
    """

    def __init__(self, c: float):
        self.c2 = float(c) ** 2
        self.x = np.zeros((4, 1))
        self.P = P0.copy()

    def predict(self) -> None:
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def update(self, z: np.ndarray) -> None:
        e = z - H @ self.x
        w2 = self.c2 / (self.c2 + float((e * e).sum()))
        PHT = self.P @ H.T
        S = H @ PHT + R / w2
        K = np.linalg.solve(S, PHT.T).T  # S symmetric: (S⁻¹ H P)ᵀ = P Hᵀ S⁻¹
        self.x = self.x + K @ e
        self.P = self.P - K @ S @ K.T


def make(kind, c: float | None = None):
    """A fresh filter of one kind (a ``psi`` or "wolf", "filterpy", "default") at the start.

    ``c`` is WoLF-IMQ's (m), unused by the others.
    """
    if kind == "wolf":
        return WoLFIMQ(c)
    if kind == "filterpy":
        kf = KalmanFilter(dim_x=4, dim_z=2)
    elif kind == "default":
        kf = RobustKalmanFilter(dim_x=4, dim_z=2)
    else:
        kf = RobustKalmanFilter(dim_x=4, dim_z=2, psi=kind)
    kf.F, kf.H, kf.Q, kf.R = F.copy(), H.copy(), Q.copy(), R.copy()
    kf.P = P0.copy()
    return kf


def run(kf, zs: np.ndarray) -> np.ndarray:
    """Posterior positions (steps, 2) of predict + update over ``zs``."""
    out = np.empty((len(zs), 2))
    for k, z in enumerate(zs):
        kf.predict()
        kf.update(z)
        out[k] = kf.x[0, 0], kf.x[2, 0]
    return out


def squared_errors(kind, data, c: float | None = None) -> tuple[np.ndarray, int]:
    """Squared position errors (n_seeds, steps) of one filter kind, and its guard's resets."""
    errors, resets = [], 0
    for truth, zs, _ in data:
        kf = make(kind, c)
        errors.append(((run(kf, zs) - truth[:, [0, 2]]) ** 2).sum(axis=1))
        resets += getattr(kf, "n_resets", 0)
    return np.array(errors), resets


def _pass(kind, c: float | None, zs: np.ndarray):
    """One timed pass: build a filter and run it over ``zs``."""
    return lambda: run(make(kind, c), zs)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=15, help="timing repetitions")
    parser.add_argument("--tune-seeds", type=int, default=10, help="seeds for WoLF's c grid")
    parser.add_argument("--epsilon", type=float, default=EPSILON, help="outlier probability")
    parser.add_argument(
        "--outliers",
        type=float,
        nargs=2,
        default=OUTLIER_RANGE,
        metavar=("LOW", "HIGH"),
        help="outlier size range, in noise standard deviations sqrt(r) per axis",
    )
    parser.add_argument("--huber-grid", action="store_true", help="also Huber's ψ over a grid of b")
    args = parser.parse_args(argv)
    print(describe_setup())
    t0 = time.perf_counter()
    outliers = tuple(args.outliers)
    data = [simulate(seed, args.steps, args.epsilon, outliers) for seed in range(args.seeds)]
    c_same = WOLF_C * np.sqrt(R_VAR)
    tune = data[: args.tune_seeds]
    c_tuned = min(GRID, key=lambda c: squared_errors("wolf", tune, c)[0].mean())
    filters = {
        "filterpy KalmanFilter": ("filterpy", None),
        "RobustKalmanFilter default (hampel)": ("default", None),
        "RobustKalmanFilter huber": ("huber", None),
        "RobustKalmanFilter hampel (guard)": ("hampel_tanh", None),
        "RobustKalmanFilter imq (WoLF-IMQ)": ("imq", None),
        f"WoLF-IMQ, c = {c_same:.2f} (same c)": ("wolf", c_same),
        f"WoLF-IMQ, c = {c_tuned:.2f} (tuned)": ("wolf", c_tuned),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DivergenceWarning)
        results = {name: squared_errors(kind, data, c) for name, (kind, c) in filters.items()}
        _, zs, _ = data[0]
        fns = {name: _pass(kind, c, zs) for name, (kind, c) in filters.items()}
        for fn in fns.values():  # warm-up (compiles the ψ kernel once)
            fn()
        times = median_times(fns, args.repeats)
    base_rmse = np.sqrt(results["filterpy KalmanFilter"][0].mean())
    wolf_rmse = np.sqrt(results[list(filters)[-1]][0].mean())  # the tuned WoLF-IMQ
    base_time = times["filterpy KalmanFilter"]
    print(
        f"{args.seeds} seeds x {args.steps} steps, dt = {DT}, q = {Q_VAR}, r = {R_VAR}, "
        f"{args.epsilon:.0%} outliers of {outliers[0]:g}-{outliers[1]:g} sqrt(r)"
    )
    print(
        f"{'filter':<36} {'RMSE (m)':>9} {'/filterpy':>10} {'/WoLF tuned':>12} "
        f"{'worst seed':>11} {'cost/step':>10} {'resets':>7}"
    )
    for name, (sq, resets) in results.items():
        rmse = np.sqrt(sq.mean())
        worst = np.sqrt(sq.mean(axis=1)).max()
        ratio = times[name] / base_time
        print(
            f"{name:<36} {rmse:9.3f} {rmse / base_rmse:10.3f} {rmse / wolf_rmse:12.3f} "
            f"{worst:11.3f} "
            f"{ratio:9.2f}x {resets:7d}"
        )
    print(
        f"filterpy KalmanFilter: {1e6 * base_time / args.steps:.1f} us per step; "
        f"timing: median of {args.repeats} interleaved passes of {args.steps} steps"
    )
    if args.huber_grid:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DivergenceWarning)
            for b in HUBER_GRID:
                rmse = np.sqrt(squared_errors(Huber(b), data)[0].mean())
                print(f"Huber b = {b:<5g} RMSE {rmse:6.3f}  /WoLF tuned {rmse / wolf_rmse:6.3f}")
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
