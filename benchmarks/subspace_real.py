"""The state-space family on the two-output DaISy record CD_player_arm (spec §10).

The protocol of ``../shared/data/daisy/README.md``: first 2/3 for estimation (raw), last
1/3 for validation; 0 or 15 % of the entries of each estimation output replaced by spikes
at mean ± 10 sd (``real_data.contaminate``, per output, seeds 0–2); the score is MATLAB's
NRMSE fit per output of the free-run simulation on the clean validation part, initial state
by least squares, each part mean-removed (the model's dynamics from the mean-removed
validation input against the mean-removed validation output). Beside robustid: the plain
(non-robust) N4SID start of robustid and ``nfoursid`` (the README's N4SID column, on the
mean-removed estimation data), order 5, block rows ``max(2 n, 10)``, ``D`` estimated.

Usage::

    PYTHONPATH=. python benchmarks/subspace_real.py [--data DIR] [--seeds 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import robustid
from robustid.subspace import StateSpaceModel, identify_ss

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_data import DATA, contaminate  # noqa: E402

ORDER = 5
PEER = (70.8, 80.4)  # the README's nfoursid fits (with D)


def score(model: StateSpaceModel, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-output fit of the dynamics on the mean-removed validation part."""
    dev = StateSpaceModel(model.A, model.B, model.C, model.D, model.K, model.Lam, dt=model.dt)
    return dev.compare(u - u.mean(axis=0), y - y.mean(axis=0)).fit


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


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args(argv)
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
