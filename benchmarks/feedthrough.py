"""Direct feedthrough (``delay=0``, issue 23 part 1): a simulated MISO plant with
``nk = (0, 2)``, an operating point and 10 % spikes.

The plant: order 2 (poles 0.8 and −0.5), input 1 acting in the same sample
(``B_1(q) = 0.7 + q⁻¹ + 0.5 q⁻²``), input 2 after two samples
(``B_2(q) = (0.3 q⁻¹ − 0.8 q⁻²) q⁻¹``), offset ``c = 0.4``; white Gaussian inputs,
``--samples`` samples, white measurement noise of ``--noise`` times the output's standard
deviation (0.1: 20 dB SNR) and 10 % of the samples shifted by ±10 standard deviations of
the output. For each of ``--seeds`` seeds:

* ``identify(order=2, delay=(0, 2), offset=True)``: the relative 2-norm error of each
  channel's frequency response over the unit circle (512 frequencies in ``[0, π]``);
* ``identify(order=2, delay="auto", offset=True)``: the delays it chooses.

The issue's bars: both channels within 5 % in at least 9 of 10 seeds, ``(0, 2)`` found in
at least 8 of 10. ``tests/test_feedthrough.py`` checks the same on two seeds.

Run: ``python benchmarks/feedthrough.py --seeds 10`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import robustid
from robustid import esr
from robustid.validation import simulate

A = np.poly([0.8, -0.5])[1:]
B = np.array([[1.0, 0.5], [0.3, -0.8]])
B0 = np.array([0.7, 0.0])
C = 0.4
STRUCT = esr.Structure(2, dim_u=2, delay=(0, 2), offset=True)
THETA = STRUCT.public(STRUCT.theta_esr(A, B, C, B0))
OMEGA = np.linspace(0.0, np.pi, 512)


def record(seed: int, n_samples: int, noise: float, spikes: float = 0.1):
    """``(u, z)``: the plant's output with noise and spikes."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    y = simulate(STRUCT, THETA, u)
    z = y + noise * np.std(y) * rng.standard_normal(n_samples)
    hit = rng.random(n_samples) < spikes
    z[hit] += 10.0 * np.std(y) * rng.choice([-1.0, 1.0], hit.sum())
    return u, z


def fr_errors(model) -> list[float]:
    """Relative 2-norm error of each channel's frequency response over the unit circle."""
    truth = STRUCT.tf(A, B, b0=B0)
    z = np.exp(1j * OMEGA)
    out = []
    for j in range(2):
        est, ref = np.ravel(model.tf[0, j](z)), np.ravel(truth[0, j](z))
        out.append(float(np.linalg.norm(est - ref) / np.linalg.norm(ref)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--samples", type=int, default=1500)
    parser.add_argument("--noise", type=float, default=0.1)
    args = parser.parse_args()
    within, found = 0, 0
    start = time.perf_counter()
    print(f"{'seed':>4}  {'FR err u1':>9}  {'FR err u2':>9}  {'b0 (0.7)':>8}  auto delay")
    for seed in range(args.seeds):
        u, z = record(seed, args.samples, args.noise)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = robustid.identify(u=u, y=z, order=2, delay=(0, 2), offset=True,
                                    random_state=0)
            auto = robustid.identify(u=u, y=z, order=2, delay="auto", offset=True,
                                     random_state=0)
        err = fr_errors(fit)
        within += max(err) < 0.05
        found += auto.delay == (0, 2)
        print(f"{seed:>4}  {100 * err[0]:>8.2f}%  {100 * err[1]:>8.2f}%  {fit.b0[0]:>8.4f}  "
              f"{auto.delay}")
    print(f"both channels within 5 %: {within} of {args.seeds} seeds (bar: 9 of 10)")
    print(f"delay='auto' found (0, 2): {found} of {args.seeds} seeds (bar: 8 of 10)")
    print(f"{time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
