"""Benchmark of :func:`robustid.identify` on the thesis study (issue 3, spec §7).

For ε in {0, 5, 15, 40} % one-sided outliers of magnitude 1000 on the thesis plant, print
the median log10 normalised parameter error and the share of seeds <= -1.3 of

* the non-robust PLID and the thesis' robust PLID (Hampel, s(0) = 0, P(0) = 10³,
  R = Q = 0.02, ``open_loop_correction=False``);
* ``identify()`` with known noise (R = Q = 0.02) and with unknown noise;
* the efficiency reference: the non-robust PLID on the same record with every
  contaminated sample replaced by its clean value (the simulator draws the clean noise
  first, so the same seed with ε = 0 gives exactly those values);
* an oracle that knows where the outliers are: the non-robust PLID with the true
  outliers as missing samples, started at the true parameters (P(0) = 10) — the best a
  method that discards the outliers can hope for.

Run: ``python benchmarks/identify_thesis.py --seeds 20 --samples 2000``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from robustid import PLID, RobustPLID, esr, identify, metrics
from robustid.data.simulation import simulate, thesis_plant

EPSILONS = (0.0, 0.05, 0.15, 0.40)
NOISE = dict(R=0.02, Q=0.02)
GOAL = -1.3


def _plid(z, u, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        plid = (RobustPLID if "psi" in options else PLID)(3, **NOISE, **options)
        plid.run(z, u, history=False)
    return plid.theta


def errors(eps: float, seed: int, samples: int) -> dict[str, float]:
    """Log10 errors of every estimator on one record."""
    plant = thesis_plant()
    data = simulate(plant, samples, epsilon=eps, magnitude=1000.0, random_state=seed)
    clean = simulate(plant, samples, epsilon=0.0, random_state=seed)
    assert np.array_equal(clean.y, data.y) and np.array_equal(
        clean.z[~data.outliers], data.z[~data.outliers]
    )
    x_true = np.concatenate([np.zeros(3), esr.theta_from_ab(data.a, data.b)])
    est = {
        "non-robust PLID": _plid(data.z, data.u, P0=1e3),
        "thesis robust PLID": _plid(
            data.z, data.u, psi="hampel_tanh", P0=1e3, open_loop_correction=False
        ),
        "identify, known noise": identify(data.u, data.z, 3, random_state=seed, **NOISE).tf,
        "identify, unknown noise": identify(data.u, data.z, 3, random_state=seed).tf,
        "efficiency reference": _plid(clean.z, data.u, P0=1e3),
        "oracle: outliers missing": _plid(
            np.where(data.outliers, np.nan, data.z), data.u, P0=10.0, x0=x_true
        ),
    }
    return {name: metrics.parameter_error(value, data.theta) for name, value in est.items()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--samples", type=int, default=2000)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    print(
        f"thesis plant, {args.samples} samples, {args.seeds} seeds, one-sided outliers of 1000; "
        f"median log10 error (share of seeds <= {GOAL})"
    )
    table = {}
    for eps in EPSILONS:
        runs = [errors(eps, seed, args.samples) for seed in range(args.seeds)]
        table[eps] = {k: np.array([r[k] for r in runs]) for k in runs[0]}
    names = list(table[EPSILONS[0]])
    print(f"{'estimator':<26}" + "".join(f"{f'eps = {100 * e:g} %':>17}" for e in EPSILONS))
    for name in names:
        cells = "".join(
            f"{np.median(table[e][name]):>+8.2f} ({np.mean(table[e][name] <= GOAL):>4.0%})"
            for e in EPSILONS
        )
        print(f"{name:<26}{cells}")
    for name in ("identify, known noise", "identify, unknown noise", "oracle: outliers missing"):
        gaps = [
            np.median(table[e][name]) - np.median(table[e]["efficiency reference"])
            for e in EPSILONS
        ]
        print(f"gap to reference, {name:<26}" + "".join(f"{g:>+8.2f}" for g in gaps))
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
