"""Soak test: 10⁶ samples with 20 % outliers, bursts and absurd values through RobustPLID.

Feeds the thesis plant (spec §7) contaminated with 20 % gross outliers, bursts of
outliers (200 to 2000 samples long), runs of missing samples and absurd finite values
(±1e300) to ``RobustPLID.run(history=False)`` in chunks, as an unattended process would,
and reports the throughput, the peak traced memory (``tracemalloc``, which sees numpy
allocations), whether the state stayed finite, the divergence events and the final
parameter error.  Run::

    python benchmarks/soak.py [--samples 1000000] [--chunk 100000] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
import warnings

import numpy as np

from robustid import RobustPLID
from robustid.data.simulation import simulate, thesis_plant
from robustid.metrics import parameter_error


def contaminated(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(z, u, theta)``: 20 % outliers, bursts, missing runs and ±1e300 values."""
    d = simulate(thesis_plant(), n_samples, epsilon=0.2, magnitude=1000.0, random_state=seed)
    rng = np.random.default_rng(seed + 1)
    z = d.z.copy()
    for start in rng.integers(0, n_samples - 2000, size=n_samples // 50_000):
        length = int(rng.integers(200, 2000))
        z[start : start + length] = 1000.0 * rng.standard_normal(length)  # outlier burst
    for start in rng.integers(0, n_samples - 500, size=n_samples // 100_000):
        z[start : start + 500] = np.nan  # sensor drop-out
    idx = rng.choice(n_samples, size=n_samples // 10_000, replace=False)
    z[idx] = rng.choice([1e300, -1e300], size=idx.size)
    return z, d.u, d.theta


def soak(n_samples: int = 1_000_000, chunk: int = 100_000, seed: int = 0) -> dict:
    """Run the soak test and return its figures."""
    z, u, theta = contaminated(n_samples, seed)
    f = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
    f.run(z[:10], u[:10], history=False)  # compile / load the kernel before measuring
    f = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
    finite = True
    tracemalloc.start()
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the events are kept on the filter
        for k in range(0, n_samples, chunk):
            f.run(z[k : k + chunk], u[k : k + chunk], history=False)
            finite &= bool(np.isfinite(f.x).all() and np.isfinite(f.P).all())
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    reasons: dict[str, int] = {}
    for _, reason in f.divergence_events:
        reasons[reason] = reasons.get(reason, 0) + 1
    return {
        "samples": n_samples,
        "seconds": seconds,
        "us_per_sample": 1e6 * seconds / n_samples,
        "peak_traced_bytes": peak,
        "finite_state": finite,
        "min_eig_P": float(np.linalg.eigvalsh(f.P).min()),
        "n_missing": f.n_missing,
        "n_resets": f.n_resets,
        "reasons": reasons,
        "final_log10_error": parameter_error(f.theta, theta),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--chunk", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for key, value in soak(args.samples, args.chunk, args.seed).items():
        print(f"{key:>20}: {value}")


if __name__ == "__main__":
    main()
