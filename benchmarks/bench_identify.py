"""Speed of :func:`robustid.identify` and :func:`robustid.identify_many` (issue 6).

Run ``python benchmarks/bench_identify.py [--repeats 15] [--seeds 1000]``.  Every figure
is measured in this run:

(a) ``identify(u, z, 3)`` on 2000 samples of the thesis plant (15 % one-sided outliers of
    1000, then clean; robust start included) against one filterpy ``KalmanFilter`` pass
    over the same 2000 samples (``dim_x = 9``, ``dim_z = 1``, predict + update),
    CPU-time and wall-time medians of interleaved rounds and their ratios (target < 1);
    then identify's own cost split into its stages (start, robust pass, screens,
    refinement and, within it, the likelihood fits), CPU time per call;
(b) ``identify_many`` over S seeds × 2000 samples with the default executor (a process
    pool over all cores, start-up included) and serially (target: S = 1000 in <= 20 s on
    2 cores);
(c) first-call compilation (new process, empty ``NUMBA_CACHE_DIR``: import + the first
    ``identify``) and the same in a second new process with the cache filled (target: the
    compilation <= 10 s);
(d) ``RLS.batch_filter`` (order 3) compiled against its Python update/predict loop, µs per
    sample.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import time
from collections import defaultdict

import numpy as np
from _timing import describe_setup, filterpy_pass, fresh_process_runs, median_times

import robustid.identification.pipeline as pipeline
import robustid.likelihood as likelihood
from robustid import RLS, identify, identify_many
from robustid._parallel import default_workers
from robustid.data.simulation import simulate, thesis_plant

N = 2000


def median_cpu_wall(fns: dict, repeats: int) -> tuple[dict, dict]:
    """Median CPU time (``time.process_time``) and wall time (s) of each ``fn()``, in
    interleaved rounds (every round times every candidate once; CPU time is robust to
    the other processes of a shared machine, wall time is what a user waits)."""
    cpu = {name: [] for name in fns}
    wall = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    return (
        {name: statistics.median(t) for name, t in cpu.items()},
        {name: statistics.median(t) for name, t in wall.items()},
    )
EPSILON, MAGNITUDE = 0.15, 1000.0
#: The stages of identify (robustid.identification.pipeline): (label, module or class,
#: attribute) of the function timed. A stage called inside another (the refinement's
#: re-screen) counts for the outer one; indented rows are parts of the row above.
STAGES = (
    ("screen (GrossScreen)", pipeline.GrossScreen, "__call__"),
    ("start (OfflineStart)", pipeline.OfflineStart, "__call__"),
    ("robust pass (RobustPass)", pipeline.RobustPass, "__call__"),
    ("flags (ModelScreen)", pipeline.ModelScreen, "__call__"),
    ("refinement (MaximumLikelihood)", pipeline.MaximumLikelihood, "__call__"),
    ("  of which likelihood fits", likelihood, "_estimate"),  # refine's quiet form
)


@contextlib.contextmanager
def stage_timers():
    """CPU seconds and calls of each stage while the block runs (the stage functions
    wrapped in timers; a nested call of the same stage is counted once)."""
    cpu, calls, active = defaultdict(float), defaultdict(int), set()
    saved = []

    def timed(label, function):
        top = not label.startswith(" ")

        def wrapper(*args, **kwargs):
            if label in active or top and any(not a.startswith(" ") for a in active):
                return function(*args, **kwargs)
            active.add(label)
            t0 = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                cpu[label] += time.process_time() - t0
                calls[label] += 1
                active.discard(label)

        return wrapper

    for label, owner, name in STAGES:
        saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, timed(label, getattr(owner, name)))
    try:
        yield cpu, calls
    finally:
        for owner, name, function in reversed(saved):
            setattr(owner, name, function)


def stage_split(data, repeats: int) -> None:
    """identify's CPU time per stage, over ``repeats`` calls on ``data``."""
    with stage_timers() as (cpu, calls):
        t0 = time.process_time()
        for _ in range(repeats):
            identify(data.u, data.z, 3, random_state=0)
        total = (time.process_time() - t0) / repeats
    never = [label.strip() for label, _, _ in STAGES if not calls[label]]
    if never:  # a stage renamed or no longer called that way: the split would lie
        raise RuntimeError(f"stage timers never called: {never} (STAGES is out of date)")
    print(f"  stage split (CPU per identify, {repeats} calls):")
    for label in dict.fromkeys(label for label, _, _ in STAGES):
        t = cpu[label] / repeats
        print(f"  {label:32s} {1e3 * t:5.1f} ms {100 * t / total:4.0f} %  "
              f"({calls[label] / repeats:.1f} calls)")
    rest = total - sum(cpu[label] for label in cpu if not label.startswith(" ")) / repeats
    print(f"  {'other':32s} {1e3 * rest:5.1f} ms {100 * rest / total:4.0f} %")


def single(repeats: int) -> None:
    """(a) identify() against a filterpy pass over the same samples, at 15 % one-sided
    outliers (the headline) and on clean data."""
    for eps in (EPSILON, 0.0):
        data = simulate(thesis_plant(), N, epsilon=eps, magnitude=MAGNITUDE, random_state=1)
        identify(data.u, data.z, 3, random_state=0)  # compile / load the kernels
        cpu, wall = median_cpu_wall(
            {
                "identify": lambda data=data: identify(data.u, data.z, 3, random_state=0),
                "filterpy": lambda data=data: filterpy_pass(data.z),
            },
            repeats,
        )
        print(f"{f'{eps:.0%} outliers':42s} {'CPU':>8s} {'wall':>8s}")
        for label, key in (
            ("identify(u, z, 3), robust start included", "identify"),
            ("filterpy KalmanFilter pass (dim_x = 9)", "filterpy"),
        ):
            print(f"{label:42s} {1e3 * cpu[key]:5.1f} ms {1e3 * wall[key]:5.1f} ms")
        print(
            f"{'ratio identify / filterpy pass':42s} {cpu['identify'] / cpu['filterpy']:8.2f} "
            f"{wall['identify'] / wall['filterpy']:8.2f}"
        )
        stage_split(data, repeats)


def many(seeds: int) -> None:
    """(b) identify_many over many seeds: default executor against serial."""
    runs = [
        simulate(thesis_plant(), N, epsilon=EPSILON, magnitude=MAGNITUDE, random_state=s)
        for s in range(seeds)
    ]
    us, zs = [r.u for r in runs], [r.z for r in runs]
    times, results = {}, {}
    for label, executor in (("default executor", None), ("serial", "serial")):
        t0 = time.perf_counter()
        results[label] = identify_many(us, zs, 3, executor=executor, progress=False, random_state=0)
        times[label] = time.perf_counter() - t0
    same = all(
        np.array_equal(a.theta_history, b.theta_history)
        for a, b in zip(*results.values(), strict=True)
    )
    workers = default_workers()
    for label, t in times.items():
        print(f"{label:18s} {t:7.1f} s  ({1e3 * t / seeds:5.1f} ms per stream)")
    print(
        f"speed-up on {workers} workers: {times['serial'] / times['default executor']:.2f}; "
        f"results identical: {same}"
    )


def compile_times() -> None:
    """(c) import + first identify() in new processes, empty cache then filled cache."""
    code = (
        "import time\n"
        "t0 = time.perf_counter()\n"
        "from robustid import identify\n"
        "from robustid.data.simulation import simulate, thesis_plant\n"
        "t1 = time.perf_counter()\n"
        "d = simulate(thesis_plant(), 500, epsilon=0.15, magnitude=1000.0, random_state=0)\n"
        "t2 = time.perf_counter()\n"
        "identify(d.u, d.z, 3, random_state=0)\n"
        "t3 = time.perf_counter()\n"
        "print(f'{t1 - t0:.2f} {t3 - t2:.2f}')\n"
    )
    for label, out in zip(
        ("first call (empty cache)", "cached (new process)"), fresh_process_runs(code), strict=True
    ):
        print(f"{label:26s} import {out[0]} s, first identify {out[1]} s")


def rls(repeats: int) -> None:
    """(d) RLS.batch_filter: compiled loop against the Python reference loop."""
    data = simulate(thesis_plant(), N, epsilon=EPSILON, magnitude=MAGNITUDE, random_state=1)
    for psi in (None, "hampel_tanh"):
        RLS(3, psi=psi).batch_filter(data.z, us=data.u)  # compile / load
        t = median_times(
            {
                "compiled": lambda psi=psi: RLS(3, psi=psi).batch_filter(data.z, us=data.u),
                "python": lambda psi=psi: RLS(3, psi=psi)._batch_loop(
                    data.z, data.u.reshape(-1, 1), True, None
                ),
            },
            max(3, repeats // 3),
        )
        print(
            f"RLS(3, psi={psi!r:8}) compiled {1e6 * t['compiled'] / N:6.2f} µs/sample, "
            f"Python loop {1e6 * t['python'] / N:6.1f} µs/sample, "
            f"ratio {t['python'] / t['compiled']:5.0f}"
        )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="rounds of (a)")
    parser.add_argument("--seeds", type=int, default=1000, help="streams S of (b)")
    args = parser.parse_args(argv)
    print(describe_setup())
    print(f"\n== (a) identify() on {N} samples vs a filterpy pass, medians of {args.repeats}")
    single(args.repeats)
    print(f"\n== (b) identify_many, {args.seeds} seeds x {N} samples")
    many(args.seeds)
    print("\n== (c) compilation (numba cache=True)")
    compile_times()
    print(f"\n== (d) RLS.batch_filter on {N} samples")
    rls(args.repeats)
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
