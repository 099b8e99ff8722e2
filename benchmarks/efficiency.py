"""Efficiency of robustid against the maximum-likelihood reference (issue 13, spec §9).

The thesis plant (R = Q = 0.02), one-sided outliers of magnitude 1000 at ε = 0 / 15 / 40 %.
For every record it computes

* the **efficiency reference**: :func:`robustid.refine` with the *true* outlier positions
  treated as missing and the true noise (``noise="state", R=0.02, Q=0.02``), started
  from the truth (``--start truth``) or from least-squares ARX on the clean rows
  (``--start ls``) — what no estimator that has to find the outliers itself can beat;
* the **reference with the noise unknown**: the same, but the noise estimated as
  identify does without ``R``/``Q`` (``noise="auto"``: BIC between a free innovations
  gain and state noise ``Q ∝ R``, ``R`` estimated) — the limit of any estimator that
  is not told the noise level (the ``gap, R unknown`` column);
* :func:`robustid.identify` with the noise known (``R = Q = 0.02``: its refinement fits
  the Kalman filter of that noise), with the noise unknown (the refinement chooses the
  noise model by BIC), both on the deviation-form data (``offset=False``), and with every
  default (an offset estimated too: its ``a, b`` are scored);

and prints the median log10 parameter error (:func:`robustid.metrics.parameter_error`
over ``a, b``), the share of seeds <= -1.3, the gaps to the two references and a 90 %
bootstrap interval of the first gap (paired over the seeds; ``--seeds 100`` and
``--first-seed`` show how much a median of 20 seeds moves). Then the speed of
``refine`` on 2000 samples (order 3, SISO, from identify's estimate and flags; compile time
excluded) against one filterpy ``KalmanFilter`` predict/update pass with ``dim_x = 9``, as
medians of interleaved repeats (wall and process-CPU time: the CPU time is the robust
figure on a shared machine).

Last, on the real heating record (DaISy, when ``../shared/data/daisy`` is there), the
validation fit of least-squares ARX and of ``refine`` started from it, by the protocol of
that folder's README.

Run: ``python benchmarks/efficiency.py --seeds 20`` (about half a minute).
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import time
import warnings

import numpy as np
from _timing import describe_setup, filterpy_pass

from robustid import ConvergenceWarning, OutlierWarning, identify, metrics, refine
from robustid.data.simulation import simulate, thesis_plant
from robustid.model.esr import Structure

EPSILONS = (0.0, 0.15, 0.40)
GOAL = -1.3
NAMES = (
    "efficiency reference",
    "reference, noise unknown",
    "identify, known noise",
    "identify, unknown noise",
    "identify, defaults",
)


def _ls_clean(data) -> np.ndarray:
    """Least-squares ARX on the rows whose outputs are all clean (public order)."""
    z, u, n = data.z, data.u, 3
    rows, rhs = [], []
    for k in range(n, z.size):
        if data.outliers[k - n : k + 1].any():
            continue
        rows.append(np.concatenate([-z[k - n : k][::-1], u[k - n : k][::-1]]))
        rhs.append(z[k])
    return np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]


def errors(eps: float, seed: int, samples: int, start: str) -> tuple[dict, int]:
    data = simulate(thesis_plant(), samples, epsilon=eps, magnitude=1000.0, random_state=seed)
    truth = data.theta
    theta_ref0 = truth if start == "truth" else _ls_clean(data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        ref = refine(
            data.u, data.z, 3, theta_ref0, outliers=data.outliers, noise="state",
            R=0.02, Q=0.02, huber=None,
        )
        ref_unknown = refine(
            data.u, data.z, 3, theta_ref0, outliers=data.outliers, noise="auto", huber=None
        )
        known = identify(data.u, data.z, 3, offset=False, R=0.02, Q=0.02, random_state=seed)
        unknown = identify(data.u, data.z, 3, offset=False, random_state=seed)
        default = identify(data.u, data.z, 3, random_state=seed)
        failures = sum(issubclass(w.category, ConvergenceWarning) for w in caught)
    fits = (ref.params, ref_unknown.params, known.params, unknown.params, default.params[:6])
    est = dict(zip(NAMES, fits, strict=True))
    return {k: metrics.parameter_error(v, truth) for k, v in est.items()}, failures


def gap_interval(errors: np.ndarray, reference: np.ndarray, level: float = 0.9) -> tuple:
    """Percentile bootstrap interval of ``median(errors) - median(reference)`` over the
    seeds (resampled in pairs: both estimators see the same records); 2000 resamples.
    It shows how far the gap of a few seeds is from the gap over many."""
    rng = np.random.default_rng(0)
    picks = rng.integers(0, errors.size, size=(2000, errors.size))
    gaps = np.median(errors[picks], axis=1) - np.median(reference[picks], axis=1)
    tail = 50.0 * (1.0 - level)
    return tuple(np.percentile(gaps, [tail, 100.0 - tail]))


def _candidates(data, ident, theta0) -> dict:
    st = Structure(3)
    return {
        "refine (innovations, Huber 3)": lambda: refine(
            data.u, data.z, st, theta0, outliers=ident.outliers
        ),
        "refine (innovations, no bound)": lambda: refine(
            data.u, data.z, st, theta0, outliers=ident.outliers, huber=None
        ),
        "identify (defaults)": lambda: identify(data.u, data.z, 3, random_state=0),
        "filterpy KalmanFilter pass, dim 9": lambda: filterpy_pass(data.z),
    }


def timing(samples: int, repeats: int) -> None:
    print(f"\nSpeed: refine on {samples} samples, order 3, SISO, from identify's estimate and")
    print("flags (compile time excluded); medians of interleaved repeats, ms (wall / CPU)")
    # at 40 % of outliers 40 % are flagged, rightly: the warning is not news here
    warnings.simplefilter("ignore", OutlierWarning)
    for eps in (0.0, 0.15, 0.40):
        data = simulate(thesis_plant(), samples, epsilon=eps, magnitude=1000.0, random_state=1)
        ident = identify(data.u, data.z, 3, offset=False, random_state=0)
        theta0 = ident.params
        fns = _candidates(data, ident, theta0)
        for fn in fns.values():
            fn()  # compile / warm up
        wall = {k: [] for k in fns}
        cpu = {k: [] for k in fns}
        for _ in range(repeats):
            for name, fn in fns.items():
                t0, c0 = time.perf_counter(), time.process_time()
                fn()
                wall[name].append(time.perf_counter() - t0)
                cpu[name].append(time.process_time() - c0)
        fit = refine(data.u, data.z, 3, theta0, outliers=ident.outliers)
        base_w = statistics.median(wall["filterpy KalmanFilter pass, dim 9"])
        base_c = statistics.median(cpu["filterpy KalmanFilter pass, dim 9"])
        print(f"  ε = {eps:.0%} ({int(ident.outliers.sum())} flagged, {fit.n_iter} evaluations)")
        for name in fns:
            w, c = statistics.median(wall[name]), statistics.median(cpu[name])
            print(
                f"    {name:<36}{1e3 * w:8.1f} /{1e3 * c:7.1f}"
                f"   ({w / base_w:5.2f} / {c / base_c:5.2f} of filterpy)"
            )


def _daisy_folder() -> pathlib.Path:
    """``../shared/data/daisy`` next to the repository (or next to a folder above it, for
    a git worktree)."""
    here = pathlib.Path(__file__).resolve().parents[1]
    for parent in here.parents:
        if (parent / "shared" / "data" / "daisy").is_dir():
            return parent / "shared" / "data" / "daisy"
    return here.parent / "shared" / "data" / "daisy"


def _simulation_fit(st: Structure, theta, u, y) -> float:
    """MATLAB's NRMSE fit (%) of the free-run simulation, initial state by least squares."""
    n = st.order
    t = st.from_public(theta)
    A = np.eye(n, k=-1)
    A[:, n - 1] += t[:n]
    B = np.column_stack([t[n + j * n : n + (j + 1) * n] for j in range(st.dim_u)])
    ur = st.regressors(u)
    x, Phi = np.zeros(n), np.eye(n)
    free, resp = np.empty(y.size), np.empty((y.size, n))
    for k in range(y.size):
        free[k], resp[k] = x[n - 1], Phi[n - 1]
        x, Phi = A @ x + B @ ur[k], A @ Phi
    x0 = np.linalg.lstsq(resp, y - free, rcond=None)[0]
    yhat = free + resp @ x0
    return 100.0 * (1.0 - np.linalg.norm(y - yhat) / np.linalg.norm(y - y.mean()))


def daisy() -> None:
    """The heating record (DaISy 99-001) by the protocol of ../shared/data/daisy/README.md:
    first 2/3 estimation, last 1/3 validation, each part mean-removed, delay 2."""
    path = _daisy_folder() / "heating_system.dat"
    if not path.exists():
        print(f"\n(DaISy heating record not found at {path}: skipped)")
        return
    data = np.loadtxt(path)
    u, y = data[:, 1], data[:, 2]
    ne = 2 * y.size // 3
    ue, ye = u[:ne] - u[:ne].mean(), y[:ne] - y[:ne].mean()
    uv, yv = u[ne:] - u[ne:].mean(), y[ne:] - y[ne:].mean()
    print("\nDaISy heating record, validation fit (%) of the free-run simulation, delay 2")
    print(f"  {'order':<8}{'LS-ARX':>8}{'refine':>8}{'auto':>8}   (peers: SIPPY OE, N4SID)")
    peers = {2: "92.6, 92.9", 3: "92.3, 89.8"}
    for order in (2, 3):
        st = Structure(order, delay=2)
        rows = [np.concatenate([-ye[k - order : k][::-1], ue[k - order - 1 : k - 1][::-1]])
                for k in range(order + 1, ne)]
        ls = np.linalg.lstsq(np.array(rows), ye[order + 1 :], rcond=None)[0]
        fits = [ls, refine(ue, ye, st, ls).params, refine(ue, ye, st, ls, noise="auto").params]
        scores = [_simulation_fit(st, th, uv, yv) for th in fits]
        print(f"  {order:<8}" + "".join(f"{v:>8.1f}" for v in scores) + f"   ({peers[order]})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0,
                        help="seeds first-seed, …, first-seed + seeds - 1")
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--start", choices=("truth", "ls"), default="truth",
                        help="start of the reference: the truth or LS-ARX on the clean rows")
    parser.add_argument("--repeats", type=int, default=15, help="timing repeats (0: skip)")
    args = parser.parse_args()
    print(describe_setup())
    print(
        f"thesis plant, R = Q = 0.02, {args.seeds} seeds x {args.samples} samples, one-sided "
        f"outliers of 1000; reference started from {args.start}"
    )
    t0 = time.perf_counter()
    for eps in EPSILONS:
        rows = {k: [] for k in NAMES}
        warned = 0
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            err, w = errors(eps, seed, args.samples, args.start)
            warned += w
            for k, v in err.items():
                rows[k].append(v)
        ref_median = float(np.median(rows[NAMES[0]]))
        ref_unknown = float(np.median(rows[NAMES[1]]))
        print(f"\nε = {eps:.0%}" + (f"  ({warned} ConvergenceWarnings)" if warned else ""))
        print(
            f"  {'estimator':<26}{'median log10 err':>17}{'share <= -1.3':>15}{'gap':>8}"
            f"{'gap, R unknown':>16}{'gap, 90 % interval':>20}"
        )
        for k in NAMES:
            e = np.asarray(rows[k])
            med = float(np.median(e))
            low, high = gap_interval(e, np.asarray(rows[NAMES[0]]))
            print(
                f"  {k:<26}{med:>17.3f}{np.mean(e <= GOAL):>15.0%}"
                f"{med - ref_median:>8.3f}{med - ref_unknown:>16.3f}"
                f"{f'[{low:.3f}, {high:.3f}]':>20}"
            )
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    daisy()
    if args.repeats:
        timing(args.samples, args.repeats)


if __name__ == "__main__":
    main()
