"""Timing helpers shared by the benchmark scripts (run them from the repository root)."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
from filterpy.kalman import KalmanFilter


def describe_setup() -> str:
    """Which robustid is measured (a stale installed copy is a classic pitfall) and where."""
    import robustid

    return (
        f"robustid from {os.path.dirname(robustid.__file__)}, numba {numba.__version__}, "
        f"numpy {np.__version__}, load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )


def median_times(fns: dict, repeats: int, clock=time.perf_counter) -> dict:
    """Median time (s) of each ``fn()`` by ``clock`` (wall time; ``time.process_time``:
    CPU time), measured in interleaved rounds.

    Interleaving makes the ratios robust to a varying machine load: every round times
    every candidate once. CPU time is the steadier figure where other processes share
    the cores (a loaded machine stretches wall times unevenly between the candidates).
    """
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = clock()
            fn()
            times[name].append(clock() - t0)
    return {name: statistics.median(t) for name, t in times.items()}


def filterpy_pass(zs: np.ndarray) -> None:
    """The baseline: a 9-state filterpy ``KalmanFilter``, predict then update per sample."""
    kf = KalmanFilter(dim_x=9, dim_z=1)
    kf.F = np.eye(9) + np.eye(9, k=1) * 0.1
    kf.H[0, 2] = 1.0
    kf.Q *= 0.02
    kf.R *= 0.02
    kf.P *= 1e3
    for z in zs:
        kf.predict()
        kf.update(z)


def fresh_process_runs(code: str) -> list[list[str]]:
    """Run ``code`` in two new processes sharing an initially empty ``NUMBA_CACHE_DIR``.

    Returns the whitespace-split standard output of each: the first run compiles (each
    kernel at its first call, ``ROBUSTID_KERNELS=compiled``: what is measured here is the
    compilation, not the background compilation of a first use), the second loads the cache.
    """
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "ROBUSTID_KERNELS": "compiled"}
        return [
            subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            ).stdout.split()
            for _ in range(2)
        ]
