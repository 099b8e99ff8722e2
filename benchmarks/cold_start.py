"""Cold start: the first ``identify`` of a new installation, and the first call of new structures.

Run from the repository root (``PYTHONPATH=. python benchmarks/cold_start.py [--repeats 3]``).
Each repeat is a new process with ``NUMBA_CACHE_DIR`` at a new empty directory, so that
every numba kernel is compiled as on a fresh installation; it measures

(a) ``import robustid`` plus the first ``identify(u, z, 3)`` on 2000 samples of the thesis
    plant (15 % one-sided outliers of 1000), and the same call again (bar: import + first
    call <= 10 s on a 2-core machine); with the default ``ROBUSTID_KERNELS=auto`` the
    kernels compile in a background process meanwhile (``robustid/_first_use.py``): when
    they were ready, counted from the start of the first call;
(b) in the same process, once the compiled kernels are ready (``_first_use.wait()``: the
    calls below run compiled), the first and the second ``identify`` of each of: orders 5 and 7
    (one input), order 4 with two inputs and delays (1, 2), order 3 with three inputs (bar:
    each first call <= 1 s more than its second call: a new structure compiles nothing);
(c) when the first-use notice reached stderr (bar: within 1 s of the first call), and
    where the compile time goes: one more cold process with ``ROBUSTID_KERNELS=compiled``
    (each kernel compiled at its first call, in the calling process): its first
    ``identify`` and the CPU seconds spent compiling each robustid kernel (numba's
    ``numba:compile`` events, nested compilations counted in the outermost kernel).

A last new process sharing the cache of the first shows the cached start. Figures are the
medians over the repeats (a shared machine is noisy); the bars are checked on the medians.

(d) with ``--install``: what a user meets after ``pip install .``, which compiles the
    kernels into the built package (``setup.py``, ``robustid/_warmup.py``): the wheel of
    this checkout is built and installed into a new virtual environment (its dependencies
    from this one), and the same first process runs there with no ``NUMBA_CACHE_DIR``
    (bar: import + first call <= 10 s).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

#: the bars of issue 24
COLD_BAR, NEW_STRUCTURE_BAR, NOTICE_BAR = 10.0, 1.0, 1.0

# run in the new process: prints one JSON line of timings
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
notice = []
class _Stderr:  # the time the first-use notice reaches stderr
    def __init__(self, stream): self.stream = stream
    def write(self, s):
        if "robustid: compiling" in s and not notice: notice.append(time.perf_counter())
        return self.stream.write(s)
    def flush(self): self.stream.flush()
sys.stderr = _Stderr(sys.stderr)
from numba.core import event
compiles, depth = {}, []
class _Compiles(event.Listener):  # CPU seconds: less sensitive to a busy machine
    def on_start(self, ev):
        depth.append(time.process_time())
    def on_end(self, ev):
        dt = time.process_time() - depth.pop()
        f = ev.data["dispatcher"].py_func
        if not depth:  # outermost: nested compilations are part of it
            name = f"{f.__module__}.{f.__name__}"
            compiles[name] = compiles.get(name, 0.0) + dt
event.register("numba:compile", _Compiles())
import numpy as np
from scipy.signal import lfilter
from robustid import identify
from robustid.data.simulation import simulate, thesis_plant
t_import = time.perf_counter() - t0
d = simulate(thesis_plant(), 2000, epsilon=0.15, magnitude=1000.0, random_state=0)
def timed(*args, **kw):
    t = time.perf_counter()
    identify(*args, random_state=0, **kw)
    return time.perf_counter() - t
t_call, c_call = time.perf_counter(), time.process_time()
first = timed(d.u, d.z, 3)
out = {"import": t_import, "first": first, "first_cpu": time.process_time() - c_call,
       "second": timed(d.u, d.z, 3), "notice": notice[0] - t_call if notice else None}
from robustid import _first_use
_first_use.wait()  # the compiled kernels from here on (compiling in the background, if so)
out["ready"] = time.perf_counter() - t_call
out["compiles"] = dict(compiles)
compiles.clear()
rng = np.random.default_rng(1)
a = np.poly([0.8, -0.5, 0.6, 0.3, -0.2, 0.4, 0.1])
for label, order, m, delay in (("order 5", 5, 1, 1), ("order 7", 7, 1, 1),
                                ("order 4, 2 inputs, delays (1, 2)", 4, 2, (1, 2)),
                                ("order 3, 3 inputs", 3, 3, 1)):
    u = rng.standard_normal((2000, m))
    delays = (delay,) * m if isinstance(delay, int) else delay
    y = sum(lfilter(np.r_[np.zeros(nk), np.linspace(1.0, 0.5, order)], a[: order + 1], u[:, j])
            for j, nk in enumerate(delays))
    z = y + 0.1 * rng.standard_normal(2000)
    args = (u if m > 1 else u[:, 0], z, order)
    out[label] = [timed(*args, delay=delay), timed(*args, delay=delay)]
out["new_compiles"] = dict(compiles)
print(json.dumps(out))
"""


def _child(cache: str | None, python: str = sys.executable, cwd: str | None = None,
           kernels: str = "auto") -> dict:
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "ROBUSTID_KERNELS": kernels}
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is None:
        env.pop("PYTHONPATH", None)  # the installed package, not this checkout
    else:
        env["NUMBA_CACHE_DIR"] = cache
    run = subprocess.run(
        [python, "-c", CHILD], env=env, capture_output=True, text=True, check=True, cwd=cwd
    )
    return json.loads(run.stdout.strip().splitlines()[-1])


def _installed() -> dict:
    """(d): the first process after ``pip install`` of this checkout's wheel."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        wheels, venv = os.path.join(tmp, "wheels"), os.path.join(tmp, "venv")
        quiet = {"check": True, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", wheels, root],
                       **quiet)
        subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", venv], **quiet)
        python = os.path.join(venv, "bin", "python")
        wheel = os.path.join(wheels, os.listdir(wheels)[0])
        subprocess.run([python, "-m", "pip", "install", "--no-deps", wheel], **quiet)
        return _child(None, python, cwd=tmp)


def _verdict(ok: bool) -> str:
    return "pass" if ok else "FAIL"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="cold processes (median)")
    parser.add_argument("--install", action="store_true",
                        help="(d): also build, install and time a wheel of this checkout")
    args = parser.parse_args(argv)
    import robustid

    print(f"robustid from {os.path.dirname(robustid.__file__)}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; medians of {args.repeats} cold processes")
    runs = []
    with tempfile.TemporaryDirectory() as keep:
        for i in range(args.repeats):
            with tempfile.TemporaryDirectory() as cache:
                runs.append(_child(keep if i == 0 else cache))
        cached = _child(keep)
    with tempfile.TemporaryDirectory() as cache:
        compiling = _child(cache, kernels="compiled")
    med = lambda key: statistics.median(r[key] for r in runs)  # noqa: E731
    cold = med("import") + med("first")
    ok = cold <= COLD_BAR
    print("\n== (a) import + first identify(order 3, 2000 samples), empty cache")
    print(f"import {med('import'):6.2f} s, first identify {med('first'):6.2f} s, "
          f"together {cold:6.2f} s (bar <= {COLD_BAR:g} s: {_verdict(ok)}); "
          f"second identify {med('second'):6.3f} s")
    print(f"CPU time of the first identify {med('first_cpu'):6.2f} s (less sensitive to load)")
    print(f"compiled kernels ready {med('ready'):6.2f} s after the first call started")
    print(f"cached (new process): import {cached['import']:6.2f} s, "
          f"first identify {cached['first']:6.3f} s")
    print("\n== (b) first call of a new structure, same process (bar: <= 1 s over the second)")
    for label in ("order 5", "order 7", "order 4, 2 inputs, delays (1, 2)", "order 3, 3 inputs"):
        first = statistics.median(r[label][0] for r in runs)
        second = statistics.median(r[label][1] for r in runs)
        good = first - second <= NEW_STRUCTURE_BAR
        ok &= good
        print(f"{label:34s} first {first:6.3f} s, second {second:6.3f} s, "
              f"extra {first - second:+6.3f} s: {_verdict(good)}")
    new = sorted({k for r in runs for k in r["new_compiles"]})
    print(f"kernels compiled by these calls: {', '.join(new) if new else 'none'}")
    print("\n== (c) where the compile time goes: ROBUSTID_KERNELS=compiled, one cold process")
    print(f"import {compiling['import']:6.2f} s, first identify {compiling['first']:6.2f} s "
          f"(compiling); CPU s compiling each robustid kernel (outermost):")
    per = compiling["compiles"]
    for name, t in sorted(per.items(), key=lambda kv: -kv[1]):
        if t >= 0.05:
            print(f"  {t:6.2f} s  {name}")
    print(f"  {sum(per.values()):6.2f} s  in all ({len(per)} kernels)")
    print(f"kernels compiled by the first process of (a) itself: "
          f"{', '.join(sorted(runs[0]['compiles'])) or 'none'}")
    # a run that waited over NOTICE_BAR must have said so within NOTICE_BAR
    late = [r["notice"] if r["notice"] is not None else r["first"] for r in runs]
    waits = [r["first"] > NOTICE_BAR for r in runs]
    good = all(t <= NOTICE_BAR for t, wait in zip(late, waits, strict=True) if wait)
    ok &= good
    said = [r["notice"] for r in runs if r["notice"] is not None]
    when = f"{statistics.median(said):.2f} s after the first call started" if said else "none"
    print(f"first-use notice on stderr: {when} ({len(said)} of {len(runs)} runs; bar: within "
          f"{NOTICE_BAR:g} s when the first call takes longer: {_verdict(good)})")
    if args.install:
        inst = _installed()
        total = inst["import"] + inst["first"]
        good = total <= COLD_BAR
        ok &= good
        print("\n== (d) after pip install (kernels compiled into the wheel), a new process")
        print(f"import {inst['import']:6.2f} s, first identify {inst['first']:6.2f} s, "
              f"together {total:6.2f} s (bar <= {COLD_BAR:g} s: {_verdict(good)}); kernels "
              f"compiled: {', '.join(sorted(inst['compiles'])) or 'none'}")
    print(f"\nall bars: {_verdict(ok)}; load average at end {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
