"""Coverage of identify()'s confidence intervals, and the two-input plant through outliers.

(a) The thesis plant (R = Q = 0.02), ``--runs`` Monte-Carlo records of ``--samples``
    samples, one-sided outliers of 1000 at 0 % and 15 %: the share of runs whose 95 %
    interval (:meth:`robustid.Identification.conf_int`) of each of ``a1 … a3, b1 … b3``
    contains the true value (target 90–98 %), for ``identify`` with its defaults (noise
    unknown, an offset estimated) and with the noise known.
(b) A two-input plant with different delays (order 2, delays 1 and 3, an operating point),
    10 % one-sided outliers of 1000, ``--seeds`` seeds x 2000 samples: the median log10
    normalised parameter error of ``a, b`` (target <= -1.5).
(c) Output-error data (``y = G u + v``, no process noise; order 2, 800 samples), ``--oe``
    seeds: the mean error of each of ``a, b`` against its standard error (target: below
    2 standard errors: no bias), and the spread over the seeds against the median
    reported standard error (target about 1).

Run: ``python benchmarks/coverage.py`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import robustid
from robustid import esr, identify
from robustid.data.simulation import simulate, thesis_plant

TRUTH = np.array([-1.8, 1.3, -0.4, 1.0, 0.0, 0.0])


def coverage(runs: int, samples: int, epsilon: float, **options) -> np.ndarray:
    hits = np.zeros(6)
    for seed in range(runs):
        data = simulate(
            thesis_plant(), samples, epsilon=epsilon, magnitude=1000.0, random_state=seed
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = identify(data.u, data.z, 3, random_state=seed, **options)
        ci = result.conf_int(0.05)[:6]
        hits += (ci[:, 0] <= TRUTH) & (TRUTH <= ci[:, 1])
    return 100.0 * hits / runs


def two_inputs(seeds: int, samples: int) -> np.ndarray:
    a, b, delay, c = [-1.2, 0.5], np.array([[1.0, 0.4], [0.5, -0.3]]), [1, 3], 2.0
    true = np.r_[a, b.ravel()]
    s = esr.Structure(2, 2, delay, offset=True)
    errors = []
    for seed in range(seeds):
        rng = np.random.default_rng([7, seed])
        u = rng.normal(size=(samples, 2))
        ur = s.regressors(u)
        y = np.zeros(samples)
        for k in range(2, samples):
            y[k] = c + 0.05 * rng.normal() - a[0] * y[k - 1] - a[1] * y[k - 2]
            y[k] += ur[k - 1] @ b[:, 0] + ur[k - 2] @ b[:, 1]
        z = y.copy()
        z[rng.random(samples) < 0.1] += 1000.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = identify(u, z, 2, delay=delay, random_state=seed)
        est = result.params[:6]
        errors.append(np.log10(np.linalg.norm(est - true) / np.linalg.norm(true)))
    return np.array(errors)


def output_error(seeds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean error, its standard error and spread / median reported se over ``seeds``."""
    truth = np.array([-1.5, 0.7, 1.0, 0.5])
    errors, ses = [], []
    for seed in range(seeds):
        rng = np.random.default_rng(100 + seed)
        u = rng.normal(size=800)
        x = np.zeros(800)
        for k in range(2, 800):
            x[k] = 1.5 * x[k - 1] - 0.7 * x[k - 2] + u[k - 1] + 0.5 * u[k - 2]
        y = x + 0.3 * rng.normal(size=800)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = identify(u, y, 2, offset=False, random_state=0)
        errors.append(result.params[:4] - truth)
        ses.append(result.bse[:4])
    e = np.array(errors)
    sem = e.std(axis=0, ddof=1) / np.sqrt(seeds)
    return e.mean(axis=0), sem, e.std(axis=0, ddof=1) / np.median(ses, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--oe", type=int, default=50, help="seeds of (c)")
    args = parser.parse_args()
    print(f"robustid {robustid.__version__} from {robustid.__file__}")
    t0 = time.perf_counter()
    print(f"(a) 95 % interval coverage, % of {args.runs} runs x {args.samples} samples")
    print(f"  {'setting':<34}" + "".join(f"{n:>7}" for n in ("a1", "a2", "a3", "b1", "b2", "b3")))
    for label, options in (("defaults (noise unknown, offset)", {}),
                           ("noise known (R = Q = 0.02)", {"R": 0.02, "Q": 0.02})):
        for eps in (0.0, 0.15):
            share = coverage(args.runs, args.samples, eps, **options)
            print(f"  {label + f', {eps:.0%}':<34}" + "".join(f"{v:>7.1f}" for v in share))
    err = two_inputs(args.seeds, args.samples)
    print(
        f"(b) two inputs, delays (1, 3), 10 % outliers of 1000, {args.seeds} seeds: median "
        f"log10 error {np.median(err):.2f} (worst {err.max():.2f})"
    )
    mean, sem, spread = output_error(args.oe)
    print(f"(c) output-error data, {args.oe} seeds: |mean error| / its standard error "
          + ", ".join(f"{v:.2f}" for v in np.abs(mean) / sem)
          + "; spread / reported se " + ", ".join(f"{v:.2f}" for v in spread))
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
