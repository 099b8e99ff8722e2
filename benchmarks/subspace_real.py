"""The state-space family on the two-output DaISy record CD_player_arm (spec §10).

The protocol of ``../shared/data/daisy/README.md``: first 2/3 for estimation (raw), last
1/3 for validation; 0 or 15 % of the entries of each estimation output replaced by spikes
at mean ± 10 sd (``real_data.contaminate``, per output, seeds 0–2); the score is MATLAB's
NRMSE fit per output of the free-run simulation on the clean validation part, initial state
by least squares, each part mean-removed (the model's dynamics from the mean-removed
validation input against the mean-removed validation output). Beside robustid: the plain
(non-robust) N4SID start of robustid and ``nfoursid`` (the README's N4SID column, on the
mean-removed estimation data), order 5, block rows ``max(2 n, 10)``, ``D`` estimated.

``--timing``: the issue's bar, in one run: ``identify_ss`` of a 3-input, 1-output record
of 4000 samples at order 6 (a simulated order-6 plant, 10 % output noise) against the SISO
order-3 ``identify`` on 2000 samples of the thesis plant (15 % outliers of 1000, as
``bench_identify.py``), CPU-time medians of interleaved rounds and their ratio (bar: < 10).

``--auto``: ``identify(..., model="auto")``'s hold-out choice against the family of the
better validation fit (both families fitted on the whole estimation part and scored on the
validation part, :func:`robustid.subspace._family.holdout_fit`) on the one-output shared
records and on simulated plants (``--plants`` seeds: random stable order-3 plants with
one or two inputs, output-error or ARMAX-like noise, 0 or 10 % spikes); it prints how often
the choice is the better family and the validation fit lost where it is not.

``--mimo``: the 2-output, 2-input order-4 plant of ``tests/test_subspace.py`` with 10 %
spikes on each output, seeds 0–9: the per-channel frequency-response error (bar: <= 5 %
in at least 9 of 10) and its gap to the ML estimate that knows the outlier positions
(bar: within 0.05 dex).

Usage::

    PYTHONPATH=. python benchmarks/subspace_real.py [--data DIR] [--seeds 3]
    PYTHONPATH=. python benchmarks/subspace_real.py --timing [--repeats 5]
    PYTHONPATH=. python benchmarks/subspace_real.py --auto [--plants 12]
    PYTHONPATH=. python benchmarks/subspace_real.py --mimo
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import robustid
from robustid.subspace import StateSpaceModel, identify_ss

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_data import DATA, contaminate  # noqa: E402
from real_data import score_ss as score  # noqa: E402

ORDER = 5
PEER = (70.8, 80.4)  # the README's nfoursid fits (with D)


def nfoursid_model(u: np.ndarray, y: np.ndarray) -> StateSpaceModel:
    import pandas as pd
    from nfoursid.nfoursid import NFourSID

    u, y = u - u.mean(axis=0), y - y.mean(axis=0)
    cols_u = [f"u{j}" for j in range(u.shape[1])]
    cols_y = [f"y{j}" for j in range(y.shape[1])]
    df = pd.DataFrame(np.hstack([u, y]), columns=cols_u + cols_y)
    ref = NFourSID(df, output_columns=cols_y, input_columns=cols_u,
                   num_block_rows=max(2 * ORDER, 10))
    ref.subspace_identification()
    ss, _ = ref.system_identification(rank=ORDER)
    p = y.shape[1]
    return StateSpaceModel(ss.a, ss.b, ss.c, ss.d, np.zeros((ORDER, p)), np.eye(p))


def miso_record(seed: int, N: int = 4000, order: int = 6, inputs: int = 3):
    """A random stable plant (poles of modulus 0.3–0.9), white inputs, 10 % output noise."""
    rng = np.random.default_rng(seed)
    poles = rng.uniform(0.3, 0.9, order // 2) * np.exp(1j * rng.uniform(0.1, 2.5, order // 2))
    A = np.zeros((order, order))
    for k, z in enumerate(poles):  # 2×2 real blocks of the complex pairs
        A[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = [[z.real, -z.imag], [z.imag, z.real]]
    plant = StateSpaceModel(A, rng.normal(size=(order, inputs)), rng.normal(size=(1, order)),
                            np.zeros((1, inputs)), np.zeros((order, 1)), np.eye(1))
    u = rng.normal(size=(N, inputs))
    y = plant.simulate(u)
    return u, y + 0.1 * y.std() * rng.normal(size=y.shape)


def timing(repeats: int) -> None:
    """The bar of issue 23: a 3-input order-6 state-space fit on 4000 samples against the
    SISO order-3 identify on 2000, CPU-time medians of interleaved rounds."""
    from robustid.data.simulation import simulate, thesis_plant

    u, y = miso_record(0)
    data = simulate(thesis_plant(), 2000, epsilon=0.15, magnitude=1000.0, random_state=0)
    fns = {"ss": lambda: identify_ss(u, y, 6, delay=1),
           "tf": lambda: robustid.identify(data.u, data.z, 3, random_state=0)}
    for fn in fns.values():  # compiled kernels loaded, caches warm
        fn()
    cpu = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            c0 = time.process_time()
            fn()
            cpu[name].append(time.process_time() - c0)
    ss, tf = (statistics.median(cpu[k]) for k in ("ss", "tf"))
    print(f"identify_ss, 3 inputs, order 6, 4000 samples: {ss:.3f} s CPU (median of "
          f"{repeats})")
    print(f"identify, SISO order 3, 2000 samples:        {tf:.3f} s CPU")
    print(f"ratio: {ss / tf:.1f} (bar: < 10)")


#: One-output shared records for --auto: label, file, columns, order, delay.
AUTO_RECORDS = [
    ("dryer", "dryer", None, 3, 3),
    ("heating", "heating_system", None, 2, 2),
    ("ballbeam", "ballbeam", {"u": 0, "y": 1}, 4, 1),
    ("CD arm u1 → y1", "CD_player_arm", {"u": 0, "y": 2}, 7, 1),
    ("CD arm u2 → y2", "CD_player_arm", {"u": 1, "y": 3}, 5, 1),
    ("thermic wall", "thermic_res_wall", {"u": [0, 1], "y": 2}, 4, 1),
]


def simulated_case(seed: int, N: int = 1200):
    """A random stable order-3 plant with 1 or 2 inputs, output-error or equation-error
    noise (the seed's parity), 10 % spikes in the estimation part for every third seed:
    ``(label, u_est, y_est, u_val, y_val, order)``."""
    rng = np.random.default_rng(1000 + seed)
    m = 1 + seed % 2
    poles = np.r_[rng.uniform(0.5, 0.95), rng.uniform(0.3, 0.9) * np.exp(
        1j * rng.uniform(0.2, 2.0) * np.array([1, -1]))]
    a = np.real(np.poly(poles))
    b = rng.normal(size=(m, 3))
    u = rng.normal(size=(N, m))
    y = np.zeros(N)
    v = rng.normal(size=N)
    oe = seed % 4 < 2
    for k in range(3, N):
        y[k] = -a[1:] @ y[k - 3 : k][::-1] + sum(b[j] @ u[k - 3 : k, j][::-1] for j in range(m))
        if not oe:  # equation error: the noise through 1 / A
            y[k] += 0.3 * v[k]
    y = y + (0.2 * y.std() * v if oe else 0.0)
    cut = int(round(N * 2 / 3))
    y_est = y[:cut].copy()
    spikes = seed % 3 == 0
    if spikes:
        y_est = contaminate(y_est, 10, seed)
    label = (f"sim {seed}: {m} input(s), {'OE' if oe else 'ARX'} noise"
             + (", 10 % spikes" if spikes else ""))
    return label, u[:cut], y_est, u[cut:], y[cut:], 3


def auto(data_dir: Path, plants: int) -> None:
    """model='auto''s hold-out choice against the family of the better validation fit."""
    from robustid.subspace._family import choose_family, holdout_fit
    from robustid.subspace._structure import SSStructure

    cases = []
    for label, file, columns, n, d in AUTO_RECORDS:
        path = data_dir / f"{file}.dat"
        if not path.is_file():
            continue
        est, val = robustid.load_daisy(path, columns=columns).split(2 / 3)
        for percent in (0, 15):
            cases.append((f"{label} ({percent} % spikes)", est.u,
                          contaminate(est.y, percent, 0), val.u, val.y, n, d))
    cases += [(*simulated_case(seed), 1) for seed in range(plants)]
    print("| case | order | chosen | hold-out fit tf / ss (mean of the stretches) | "
          "validation fit tf / ss | better | lost |")
    print("|---|---|---|---|---|---|---|")
    agree, lost, decisive = 0, [], [0, 0]
    always = {"tf": [], "ss": []}
    for label, ue, ye, uv, yv, n, d in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            chosen, held = choose_family(ue, ye, SSStructure.of(ue, ye, n, delay=d),
                                         fit_tf=robustid.identify, random_state=0)
            tf = robustid.identify(ue, ye, n, delay=d, random_state=0)
            ss = identify_ss(ue, ye, n, delay=d)
        uv2, yv2 = np.reshape(uv, (len(yv), -1)), np.reshape(yv, (-1, 1))
        val = {"tf": holdout_fit(tf, uv2, yv2), "ss": holdout_fit(ss, uv2, yv2)}
        better = max(val, key=val.get)
        for family in always:
            always[family].append(val[better] - val[family])
        agree += chosen == better
        lost.append(val[better] - val[chosen])
        if abs(val["ss"] - val["tf"]) > 0.5:  # the families differ: the choice matters
            decisive[0] += chosen == better
            decisive[1] += 1
        print(f"| {label} | {n} | {chosen} | {np.mean(held['tf']):.1f} / "
              f"{np.mean(held['ss']):.1f} | "
              f"{val['tf']:.1f} / {val['ss']:.1f} | {better} | {lost[-1]:.1f} |", flush=True)
    print(f"\nmodel='auto' picked the family of the better validation fit in {agree} of "
          f"{len(cases)} cases, in {decisive[0]} of the {decisive[1]} where the families' "
          f"validation fits differ by more than 0.5 points; validation fit lost: total "
          f"{sum(lost):.1f}, max {max(lost):.1f} points (always tf: "
          f"{sum(always['tf']):.1f}, always ss: {sum(always['ss']):.1f})")


def mimo() -> None:
    """The 2x2 order-4 plant of the tests, 10 % spikes on each output, seeds 0–9."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_subspace import OMEGA, fr_error, record

    from robustid.subspace import refine_ss, robust_start

    within = close = 0
    for seed in range(10):
        u, y, spikes = record(seed, eps=0.10)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = identify_ss(u, y, 4)
            ref = refine_ss(robust_start(u, y, 4), u, y, outliers=spikes, huber=None)
        err = fr_error(model.frequency_response(OMEGA))
        gap = np.log10(err / fr_error(ref.frequency_response(OMEGA)))
        within += bool(np.all(err <= 0.05))
        close += bool(np.all(np.abs(gap) <= 0.05))
        print(f"seed {seed}: error per channel {np.round(100 * err.ravel(), 2).tolist()} %, "
              f"gap to the ML knowing the outliers {np.round(gap.ravel(), 3).tolist()} dex")
    print(f"within 5 % in every channel: {within} of 10 (bar 9); within 0.05 dex of the "
          f"reference: {close} of 10")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--timing", action="store_true", help="the 10x timing bar")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--auto", action="store_true", help="model='auto' against validation")
    parser.add_argument("--plants", type=int, default=12)
    parser.add_argument("--mimo", action="store_true", help="2x2 plant, 10 % spikes, 10 seeds")
    args = parser.parse_args(argv)
    if args.timing:
        return timing(args.repeats)
    if args.auto:
        return auto(args.data, args.plants)
    if args.mimo:
        return mimo()
    rec = np.loadtxt(args.data / "CD_player_arm.dat")
    cut = int(round(rec.shape[0] * 2 / 3))
    u_est, y_est = rec[:cut, :2], rec[:cut, 2:]
    u_val, y_val = rec[cut:, :2], rec[cut:, 2:]
    print(f"CD_player_arm: {rec.shape[0]} samples, estimation {cut}, order {ORDER}; "
          f"README nfoursid: {PEER[0]} / {PEER[1]}")
    print("| spikes % | seed | nfoursid | robustid plain start | robustid start | "
          "robustid ML | flagged % | ML time s |")
    print("|---|---|---|---|---|---|---|---|")
    for percent in (0, 15):
        for seed in range(1 if percent == 0 else args.seeds):
            y = np.column_stack([contaminate(y_est[:, j], percent, 100 * seed + j)
                                 for j in range(2)])
            fits = [score(nfoursid_model(u_est, y), u_val, y_val),
                    score(identify_ss(u_est, y, ORDER, robust=False, refine=None), u_val,
                          y_val),
                    score(identify_ss(u_est, y, ORDER, refine=None), u_val, y_val)]
            t0 = time.perf_counter()
            ml = identify_ss(u_est, y, ORDER)
            elapsed = time.perf_counter() - t0
            fits.append(score(ml, u_val, y_val))
            cells = " | ".join(f"{f[0]:.1f} / {f[1]:.1f}" for f in fits)
            print(f"| {percent} | {seed} | {cells} | {100 * ml.flags.mean():.1f} | "
                  f"{elapsed:.1f} |", flush=True)
    print(f"(robustid {robustid.__version__}; wall times on a loaded machine)")


if __name__ == "__main__":
    main()
