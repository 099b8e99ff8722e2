"""Speed of the compiled RobustPLID against filterpy and a dense compiled loop (issue 6).

Run ``python benchmarks/bench_plid.py [--repeats 15] [--quick]``.  Every figure is a median
over repeats measured in this run, in process-CPU time (steady on a shared machine, where
wall times of single-threaded loops stretch with the load; ``--wall`` for wall time);
ratios are against baselines measured in the same run:

(a) filterpy ``KalmanFilter`` predict/update loop, ``dim_x = 9``, ``dim_z = 1``;
(b) ``RobustPLID.batch_filter``, order 3, Hampel ψ, and its ratio to (a);
(c) a dense compiled loop of the same step (numba, plain arrays, ``F P Fᵀ`` by full
    matrix products, written below), with the state dimension known at run time and with
    ``d = 9`` compiled in (robustid's kernel takes the sizes at run time), and the ratios (b) / (c);
(d) µs per sample for orders 1..6, and the first write of batch_filter's fresh output
    arrays alone (their page faults, which any fresh output costs: most of batch_filter's
    cost over run(history=False) from order 4 on);
(e) first-call compilation time (fresh ``NUMBA_CACHE_DIR``) and the cached call;
(f) memory of ``run(history=False)``: tracemalloc peak for 10⁵ and 10⁶ samples;
(g) the general model (spec §8): order 3 with 2 inputs, delays (1, 3) and an offset.
"""

from __future__ import annotations

import argparse
import functools
import math
import time
import tracemalloc
import warnings

import numba
import numpy as np
from _timing import describe_setup, filterpy_pass, fresh_process_runs, median_times

from robustid import RobustPLID
from robustid.data.simulation import simulate, thesis_plant
from robustid.online import check_sequences
from robustid.robust.psi import as_kernel_spec

N = 2000


@numba.njit(cache=True, inline="always")
def _dense_plid(d, zs, us, x, P, Q, R, p0, p1, p2, p3):
    """(c) the same robust step with dense matrices: F, F̃ and C formed, F̃ P F̃ᵀ by loops.

    ψ is the HampelTanh ``(p, r, c, d)``; open-loop correction and the stochastic terms on.
    """
    n = d // 3
    F = np.zeros((d, d))
    FP = np.zeros((d, d))
    Pn = np.zeros((d, d))
    C = np.zeros(d)
    for k in range(zs.shape[0]):
        PHt = P[:, n - 1].copy()
        S = max(PHt[n - 1], 0.0) + R
        scale = math.sqrt(S)
        nu, w, nu_c = 0.0, 0.0, 0.0
        if math.isfinite(zs[k]):
            nu = zs[k] - x[n - 1]
            r = nu / scale
            a = abs(r)
            psi = r if a < p0 else math.copysign(min(p2 * math.tanh(p3 * max(p1 - a, 0.0)), p0), r)
            w = 1.0 if a < p0 else psi / r
            nu_c = scale * psi
        z_clean = x[n - 1] + nu_c
        for i in range(d):
            x[i] += PHt[i] / S * nu_c
            for j in range(d):
                P[i, j] -= w * PHt[i] * PHt[j] / S
        F[:, :] = 0.0
        for i in range(d):
            F[i, i] = 1.0 if i >= n else 0.0
        for i in range(n):
            if i > 0:
                F[i, i - 1] = 1.0
            F[i, n + i] = z_clean
            F[i, 2 * n + i] = us[k]
        xn = F @ x
        for i in range(n):
            F[i, n - 1] += (1.0 - w) * x[n + i]  # F̃ for the covariance
            C[i] = -w * R * x[n + i]
        for i in range(d):
            for j in range(d):
                s = 0.0
                for m in range(d):
                    s += F[i, m] * P[m, j]
                FP[i, j] = s
        for i in range(d):
            for j in range(d):
                s = 0.0
                for m in range(d):
                    s += FP[i, m] * F[j, m]
                Pn[i, j] = s
        FPHt = F @ PHt
        for i in range(n):
            for j in range(n):
                Pn[i, j] += Q[i, j] + (x[n + i] * x[n + j] + P[n + i, n + j]) * w * w * R
        for i in range(d):
            for j in range(d):
                Pn[i, j] -= w * (FPHt[i] * C[j] + C[i] * FPHt[j] + C[i] * C[j]) / S
        for i in range(d):
            x[i] = xn[i] + C[i] * nu_c / S
            for j in range(d):
                P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


@numba.njit(cache=True)
def dense_plid(zs, us, x, P, Q, R, p0, p1, p2, p3):
    """The dense loop with the state dimension known at run time only."""
    _dense_plid(x.shape[0], zs, us, x, P, Q, R, p0, p1, p2, p3)


@functools.cache
def dense_plid_for(d: int):
    """The dense loop with ``d`` a compile-time constant, as in robustid's kernel."""

    @numba.njit(cache=True)
    def dense(zs, us, x, P, Q, R, p0, p1, p2, p3):
        _dense_plid(d, zs, us, x, P, Q, R, p0, p1, p2, p3)

    return dense


def touch_outputs(d: int) -> None:
    """Write once into fresh arrays of batch_filter's output shapes (2 × (N, d, d), 2 × (N, d))."""
    for shape in ((N, d, d), (N, d, d), (N, d), (N, d)):
        np.empty(shape).fill(0.0)


def section(title: str) -> None:
    print(f"\n== {title}")


def compile_times() -> None:
    """(e) first call with an empty cache, then the cached call, each in a new process."""
    code = (
        "import time, numpy as np\n"
        "t0 = time.perf_counter()\n"
        "from robustid import RobustPLID\n"
        "t1 = time.perf_counter()\n"
        "RobustPLID(3, psi='hampel_tanh').batch_filter(np.ones(5), us=np.ones(5))\n"
        "t2 = time.perf_counter()\n"
        "print(f'{t1 - t0:.2f} {t2 - t1:.2f}')\n"
    )
    for label, out in zip(
        ("first call (empty cache)", "cached call (new process)"),
        fresh_process_runs(code),
        strict=True,
    ):
        print(f"{label:28s} import {out[0]} s, first batch_filter {out[1]} s")


def memory(quick: bool) -> None:
    """(f) tracemalloc peak of run(history=False): it must not grow with N."""
    rng = np.random.default_rng(0)
    for n_samples in (10**5, 10**5 if quick else 10**6):
        zs, us = rng.standard_normal(n_samples), rng.standard_normal(n_samples)
        f = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
        f.run(zs[:10], us[:10], history=False)
        tracemalloc.start()
        t0 = time.perf_counter()
        f.run(zs, us, history=False)
        dt = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        tracemalloc.start()
        check_sequences(zs, us)  # the input validation alone, for attribution
        peak_check = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(
            f"N = {n_samples:>8d}: peak {peak / 1024:8.1f} KiB, of which input validation "
            f"{peak_check / 1024:8.1f} KiB (inputs {2 * zs.nbytes / 2**20:.1f} MiB, not counted), "
            f"{dt / n_samples * 1e6:.2f} µs/sample"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--quick", action="store_true", help="fewer repeats, 10⁵ in (f)")
    parser.add_argument("--wall", action="store_true", help="wall time instead of CPU time")
    args = parser.parse_args()
    reps = 5 if args.quick else args.repeats
    clock = time.perf_counter if args.wall else time.process_time
    timed = functools.partial(median_times, clock=clock)
    data = simulate(thesis_plant(), N, epsilon=0.05, magnitude=1000.0, random_state=1)
    zs, us = data.z, data.u
    opts = {"R": 0.02, "Q": 0.02, "P0": 1e3}
    warnings.simplefilter("ignore", RuntimeWarning)
    print(describe_setup())
    print(f"N = {N}, medians of {reps}, {'wall' if args.wall else 'process-CPU'} time")

    f = RobustPLID(3, psi="hampel_tanh", **opts)  # built once: construction is not per sample
    f.batch_filter(zs[:5], us=us[:5])  # compile / load from the cache
    p = as_kernel_spec(f.norm)[1]
    Q = 0.02 * np.eye(3)

    def dense(loop=dense_plid):
        loop(zs, us, np.zeros(9), 1e3 * np.eye(9), Q, 0.02, *p)

    dense9 = functools.partial(dense, dense_plid_for(9))
    dense()
    dense9()
    t = timed(
        {
            "filterpy": lambda: filterpy_pass(zs),
            "batch_filter": lambda: f.batch_filter(zs, us=us),
            "run()": lambda: f.run(zs, us),
            "run(history=False)": lambda: f.run(zs, us, history=False),
            "dense": dense,
            "dense9": dense9,
        },
        reps,
    )
    t = {name: v / N for name, v in t.items()}

    section("(a) filterpy KalmanFilter, dim_x = 9")
    print(f"filterpy predict/update          {t['filterpy'] * 1e6:8.2f} µs/step")

    section("(b) RobustPLID order 3, Hampel (batch_filter: the kernel's fast path of these sizes)")
    for label in ("batch_filter", "run()", "run(history=False)"):
        ratio = t["filterpy"] / t[label]
        print(f"{label:32s} {t[label] * 1e6:8.3f} µs/sample  {ratio:6.0f}x filterpy (target >= 30)")

    section("(c) dense compiled loop of the same step (numba, plain arrays)")
    print(f"dense loop, sizes known at run time {t['dense'] * 1e6:8.3f} µs/sample")
    print(f"dense loop, d = 9 compiled in       {t['dense9'] * 1e6:8.3f} µs/sample")
    for label in ("batch_filter", "run()", "run(history=False)"):
        print(
            f"{label:20s} / dense loop {t[label] / t['dense']:6.2f}, "
            f"/ dense loop (d = 9) {t[label] / t['dense9']:6.2f}  (target <= 2)"
        )

    section("(d) run(history=False) and batch_filter by order")
    for order in range(1, 7):
        g = RobustPLID(order, psi="hampel_tanh", **opts)
        g.run(zs[:5], us[:5])
        t = timed(
            {
                "run": lambda g=g: g.run(zs, us, history=False),
                "bf": lambda g=g: g.batch_filter(zs, us=us),
                "touch": lambda g=g: touch_outputs(g.dim_x),
            },
            reps,
        )
        print(
            f"order {order} (dim_x {3 * order:2d})  run(history=False) {t['run'] / N * 1e6:7.3f}  "
            f"batch_filter {t['bf'] / N * 1e6:7.3f}  fresh output write "
            f"{t['touch'] / N * 1e6:7.3f} µs/sample"
        )

    section("(e) compilation")
    compile_times()

    section("(f) memory of run(history=False)")
    memory(args.quick)

    section("(g) MISO: order 3, dim_u 2, delays (1, 3), offset (dim_x 13)")
    us2 = np.c_[us, np.sin(0.1 * np.arange(N))]
    g = RobustPLID(3, dim_u=2, delay=(1, 3), offset=True, psi="hampel_tanh", **opts)
    g.run(zs[:5], us2[:5])
    t = timed(
        {
            "run": lambda: g.run(zs, us2, history=False),
            "bf": lambda: g.batch_filter(zs, us=us2),
        },
        reps,
    )
    print(
        f"run(history=False) {t['run'] / N * 1e6:7.3f}  batch_filter {t['bf'] / N * 1e6:7.3f} "
        f"µs/sample"
    )


if __name__ == "__main__":
    main()
