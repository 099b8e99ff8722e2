"""Robust structure selection: is the true (order, delay) chosen, with and without outliers?

Simulated plants of orders 1–4 with input delays 1–4 (random stable poles, radius
0.5–0.85, a random numerator with no zero within 0.2 of a pole, and the weakest mode at
least 1 % of the strongest: Hankel singular values ``σ_n / σ_1 >= 0.01``; white Gaussian input;
white measurement noise at 20 dB SNR; an operating point), ``--samples`` samples,
``--seeds`` seeds each; the same records clean and with 10 % one-sided outliers of
magnitude 1000. For each record
:func:`robustid.select_structure` with its defaults (orders 1–8, delays 0–10, BIC) is run;
the script prints, per plant, the share of seeds where the true structure was chosen
(clean / with outliers) and the share where the choice with outliers equals the clean one.
Beside them: how many plant draws the filter of the first sentence rejected (they are
redrawn), and the same shares on every seed's first draw, rejected or not (unfiltered).
The plants come from a random stream of their own (:func:`streams`): a seed's record has
the same input, noise and outliers with the redrawn plant and with its first draw.

Run: ``python benchmarks/structure.py --seeds 20`` (~30 min on 2 cores; longer
where draws were rejected: their first draws are scored too).
"""

from __future__ import annotations

import argparse
import itertools
import time
import warnings

import numpy as np
import scipy.linalg

import robustid


def plant(order: int, rng, filtered: bool = True) -> tuple[np.ndarray, np.ndarray, int]:
    """``(a, b, rejected)``: a random stable plant of ``order`` that is of that order to
    within 40 dB, and the number of draws rejected before it. Rejected: a zero within 0.2
    of a pole (a near pole-zero cancellation makes the true order unidentifiable from any
    data) and Hankel singular values ``σ_n / σ_1 < 0.01`` (a weaker mode is 20 dB below
    the measurement noise: the plant is then order ``n - 1`` for any data set of this
    benchmark). ``filtered=False``: the first draw, whatever it is (``rejected`` 0)."""
    rejected = 0
    while True:
        a, b = _draw(order, rng)
        if not filtered or _of_its_order(a, b):
            return a, b, rejected
        rejected += 1


def _of_its_order(a: np.ndarray, b: np.ndarray) -> bool:
    zeros = np.roots(b) if len(a) > 1 else np.zeros(0)
    poles = np.roots(np.r_[1.0, a])
    if zeros.size and np.min(np.abs(zeros[:, None] - poles[None, :])) <= 0.2:
        return False
    return hankel_ratio(a, b) >= 0.01


def hankel_ratio(a: np.ndarray, b: np.ndarray) -> float:
    """``σ_n / σ_1``, the smallest over the largest Hankel singular value of
    ``(b_1 q^-1 + … + b_n q^-n) / (1 + a_1 q^-1 + … + a_n q^-n)`` (controllable form)."""
    n = len(a)
    A = np.zeros((n, n))
    A[0] = -a
    A[1:, :-1] = np.eye(n - 1)
    B = np.eye(n, 1)
    C = np.reshape(b, (1, n))
    controllability = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    observability = scipy.linalg.solve_discrete_lyapunov(A.T, C.T @ C)
    sigma = np.sqrt(np.abs(np.linalg.eigvals(controllability @ observability)))
    return float(sigma.min() / sigma.max())


def _draw(order: int, rng) -> tuple[np.ndarray, np.ndarray]:
    poles = []
    while len(poles) < order:
        r = rng.uniform(0.5, 0.85)
        if order - len(poles) >= 2 and rng.random() < 0.5:
            phi = rng.uniform(0.3, 1.2)
            poles += [r * np.exp(1j * phi), r * np.exp(-1j * phi)]
        else:
            poles.append(r * rng.choice([-1.0, 1.0]) if len(poles) else r)
    a = np.real(np.poly(poles))[1:]
    b = rng.normal(size=order)
    b[0] = np.sign(b[0]) * max(abs(b[0]), 0.5)
    return a, b


def streams(order: int, delay: int, seed: int) -> tuple[np.random.Generator, ...]:
    """The plant's random stream and the record's (input, noise, outliers): two children
    of ``SeedSequence([order, delay, seed])``. A rejected plant draw is redrawn from the
    first alone, so a seed's record has the same input, noise draws (scaled to the
    plant's 20 dB SNR) and outliers whichever plant it ends with: filtered and
    unfiltered scores are paired."""
    plant_seq, record_seq = np.random.SeedSequence([order, delay, seed]).spawn(2)
    return np.random.default_rng(plant_seq), np.random.default_rng(record_seq)


def record(order: int, delay: int, seed: int, samples: int, outliers: float,
           filtered: bool = True):
    """``(u, z)``: the record of the plant of ``(order, delay, seed)`` (``filtered=False``:
    the plant's first draw, rejected or not), with ``outliers`` one-sided outliers of 1000."""
    plant_rng, rng = streams(order, delay, seed)
    a, b, _ = plant(order, plant_rng, filtered)
    u = rng.normal(size=samples)
    s = robustid.model.esr.Structure(order, delay=delay, offset=True)
    ur = s.regressors(u)[:, 0]
    x = np.zeros(samples)
    for k in range(order, samples):
        x[k] = -a @ x[k - order : k][::-1] + b @ ur[k - order : k][::-1]
    y = x + 0.1 * x.std() * rng.normal(size=samples) + 5.0
    z = y.copy()
    bad = rng.random(samples) < outliers
    z[bad] += 1000.0
    return u, z


def choose(u, z, seed) -> tuple[int, int]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sel = robustid.select_structure(u, z, random_state=seed)
    return sel.order, sel.delay


def hits(order: int, delay: int, seed: int, samples: int, filtered: bool) -> np.ndarray:
    """``[true clean, true with outliers, same]`` (0/1) of the record of ``seed``."""
    clean = choose(*record(order, delay, seed, samples, 0.0, filtered), seed)
    dirty = choose(*record(order, delay, seed, samples, 0.1, filtered), seed)
    return np.array([clean == (order, delay), dirty == (order, delay), clean == dirty], float)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--orders", type=int, nargs="+", default=[1, 2, 3, 4])
    parser.add_argument("--delays", type=int, nargs="+", default=[1, 2, 3, 4])
    args = parser.parse_args()
    print(f"robustid {robustid.__version__} from {robustid.__file__}")
    print(
        f"select_structure(u, y) (orders 1-8, delays 0-10, BIC); {args.seeds} seeds x "
        f"{args.samples} samples; outliers: 10 % one-sided of 1000"
    )
    print("plants of their order (rejected draws redrawn) | every first draw (unfiltered)")
    columns = f"{'true, clean':>12} {'true, outliers':>15} {'same':>6}"
    print(f"{'order':>5} {'delay':>5} {columns} {'rejected':>9} | {columns}")
    t0 = time.perf_counter()
    totals = np.zeros((2, 3))
    total_rejected = 0
    for order, delay in itertools.product(args.orders, args.delays):
        row = np.zeros((2, 3))
        rejected = 0
        for seed in range(args.seeds):
            n = plant(order, streams(order, delay, seed)[0])[2]
            rejected += n
            kept = hits(order, delay, seed, args.samples, True)
            first = kept if n == 0 else hits(order, delay, seed, args.samples, False)
            row += [kept, first]
        totals += row
        total_rejected += rejected
        print(f"{order:>5} {delay:>5} {_shares(row[0], args.seeds, 0)} {rejected:>9} | "
              f"{_shares(row[1], args.seeds, 0)}")
    n = args.seeds * len(args.orders) * len(args.delays)
    print(f"{'all':>11} {_shares(totals[0], n, 1)} {total_rejected:>9} | "
          f"{_shares(totals[1], n, 1)}")
    print(f"({time.perf_counter() - t0:.0f} s)")


def _shares(hits: np.ndarray, n: int, digits: int) -> str:
    share = 100.0 * hits / n
    return f"{share[0]:>11.{digits}f}% {share[1]:>14.{digits}f}% {share[2]:>5.{digits}f}%"


if __name__ == "__main__":
    main()
