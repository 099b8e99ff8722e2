"""The first use of the kernels (robustid._first_use): their Python source while they
compile in a background process, the same results as compiled, then the compiled kernels."""

import json
import os
import pathlib
import subprocess
import sys
import tempfile
import textwrap

import numpy as np
import pytest
from numba.core import event

from robustid import RLS, RobustKalmanFilter, _first_use, identify
from robustid._jit import kernel
from robustid._linalg import cholesky_lower
from robustid.data.simulation import simulate, thesis_plant
from robustid.model.esr import Structure


class _Compiles(event.Listener):
    """Counts the robustid kernels numba starts compiling."""

    def __init__(self):
        self.names = []

    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        if f.__module__.startswith("robustid."):
            self.names.append(f.__name__)

    def on_end(self, ev):
        pass


def _runs(u, y):
    """The outputs of the kernels on the paths a first session takes: identify (the
    robust start, the PLID pass, the screens, the likelihood refinement, the validation),
    identify of several inputs with delays and an offset, the robust RLS and the robust
    Kalman filter."""
    siso = identify(u[:, 0], y, 3, random_state=0)
    miso = identify(u, y, Structure(2, 2, delay=(1, 2), offset=True), random_state=0)
    rls = RLS(3, psi="huber")
    rls.batch_filter(y, us=u[:, 0])
    kf = RobustKalmanFilter(dim_x=2, dim_z=1, psi="huber")
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q *= 0.1
    means = kf.batch_filter(np.cumsum(u[:, 1])[:, None])[0]
    return {"siso": siso.params, "outliers": siso.outliers, "siso_llf": siso.llf,
            "miso": miso.params, "fit": siso.compare(u[:, 0], y).fit,
            "rls": rls.theta, "kf": means}


@pytest.fixture(scope="module")
def record():
    d = simulate(thesis_plant(), 400, epsilon=0.1, magnitude=1000.0, random_state=3)
    u2 = np.column_stack([d.u, np.random.default_rng(4).standard_normal(d.u.size)])
    return u2, d.z


def test_the_kernels_python_source_gives_the_compiled_results_bit_for_bit(record, monkeypatch):
    compiled = _runs(*record)
    monkeypatch.setenv("ROBUSTID_KERNELS", "interpreted")
    monkeypatch.setattr(_first_use.STATE, "compiled", False)
    listener = _Compiles()
    event.register("numba:compile", listener)
    try:
        python = _runs(*record)
    finally:
        event.unregister("numba:compile", listener)
    assert listener.names == []  # nothing compiled: every kernel ran as Python
    assert compiled.keys() == python.keys()
    for name, value in compiled.items():
        np.testing.assert_array_equal(python[name], value, err_msg=name)


def test_a_bad_mode_is_named(monkeypatch):
    monkeypatch.setenv("ROBUSTID_KERNELS", "fast")
    monkeypatch.setattr(_first_use.STATE, "compiled", False)
    with pytest.raises(ValueError, match="ROBUSTID_KERNELS: expected one of auto, compiled"):
        cholesky_lower(np.eye(2), np.zeros((2, 2)))


@pytest.fixture
def first_use(tmp_path, monkeypatch):
    """auto mode with its marker, lock and failed file in ``tmp_path``, nothing compiled."""
    monkeypatch.setenv("ROBUSTID_KERNELS", "auto")
    monkeypatch.setattr(_first_use.STATE, "compiled", False)
    monkeypatch.setattr(_first_use.STATE, "announced", True)
    monkeypatch.setattr(_first_use.STATE, "process", None)
    paths = tuple(tmp_path / f"k.{s}" for s in ("compiled", "lock", "failed"))
    monkeypatch.setattr(_first_use.STATE, "_paths", paths)
    return paths


def test_a_failed_background_compilation_makes_the_kernels_compile_here(first_use):
    first_use[2].write_text("RuntimeError: no compiler\n")
    assert not _first_use._compiling()  # nothing started: the caller compiles
    assert _first_use.STATE.process is None


@kernel()
def _total(a, b):  # never compiled: the tests below only ask whether it would be
    return a.sum() + b.sum()


def test_a_call_too_large_to_interpret_waits_for_the_compiled_kernels(first_use, monkeypatch):
    waited = []
    monkeypatch.setattr(_first_use, "_compiling", lambda: True)
    monkeypatch.setattr(_first_use, "wait", lambda: waited.append(True))
    n = _first_use.INTERPRET_LIMIT
    small = (np.zeros((n, 9)), ((np.zeros(3),),))  # at the limit
    large = (np.zeros(3), ((np.zeros((n + 1, 2)),),))
    assert not _first_use._use_compiled(_total, small) and waited == []
    assert _first_use._use_compiled(_total, large) and waited == [True]


def test_with_the_marker_there_the_compiled_kernels_run(first_use):
    first_use[0].write_text("compiled\n")
    assert _first_use._use_compiled(_total, (np.eye(2), np.zeros((2, 2))))
    assert _first_use.STATE.compiled


CHILD = r"""
import json, os, sys, time
os.nice(10)  # beside the suite (and its background compilation after it): yield to the suite
from numba.core import event
compiles = []
class L(event.Listener):
    def on_start(self, ev):
        if ev.data["dispatcher"].py_func.__module__.startswith("robustid."):
            compiles.append(ev.data["dispatcher"].py_func.__name__)
    def on_end(self, ev): pass
event.register("numba:compile", L())
from robustid import identify, _first_use
from robustid.data.simulation import simulate, thesis_plant
d = simulate(thesis_plant(), 300, epsilon=0.1, magnitude=1000.0, random_state=0)
first = identify(d.u, d.z, 3, random_state=0).params.tolist()
out = {"first": first, "first_compiles": list(compiles)}
if sys.argv[1] == "wait":
    _first_use.wait()
    out["ready"] = _first_use.STATE.paths()[0].exists()
    out["after"] = identify(d.u, d.z, 3, random_state=0).params.tolist()
    import fcntl  # the background process goes on with the fast path: wait for its end
    with open(_first_use.STATE.paths()[1]) as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
out["compiles"] = compiles
print(json.dumps(out))
"""


class _FirstUse:
    """The first process of the end-to-end test below, with an empty cache of its own. The
    test is marked ``background``: ``conftest.py`` starts this process when the test is
    collected, so that its compilation runs on the core the sequential suite leaves idle."""

    def __init__(self):
        self.cache = None
        self.process = None

    def env(self):
        return {**os.environ, "NUMBA_CACHE_DIR": self.cache.name, "ROBUSTID_KERNELS": "auto"}

    def start(self):
        if self.process is None:
            self.cache = tempfile.TemporaryDirectory()
            self.process = self.run("wait", wait=False)

    def run(self, how, wait=True):
        process = subprocess.Popen([sys.executable, "-c", textwrap.dedent(CHILD), how],
                                   env=self.env(), stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        return self.result(process) if wait else process

    @staticmethod
    def result(process):
        out, err = process.communicate(timeout=900)
        assert process.returncode == 0, err
        return json.loads(out), err


BACKGROUND = _FirstUse()


@pytest.mark.slow  # compiles the kernels once, in a background process
@pytest.mark.background
def test_a_first_use_runs_at_once_and_leaves_the_compiled_kernels_for_later():
    BACKGROUND.start()
    try:
        first, stderr = BACKGROUND.result(BACKGROUND.process)
        assert _first_use.BACKGROUND_NOTICE in stderr and _first_use.NOTICE not in stderr
        assert first["first_compiles"] == []  # the first call ran the Python source
        assert first["ready"]  # the background process left its marker
        assert first["compiles"] == []  # ... and the compiled kernels: loaded, not compiled
        assert first["after"] == first["first"]
        again, stderr = BACKGROUND.run("no-wait")  # a new process: the compiled kernels
        assert again["compiles"] == [] and "robustid:" not in stderr
        assert again["first"] == first["first"]
    finally:
        BACKGROUND.cache.cleanup()


def test_the_user_guide_quotes_the_interpret_limit():
    guide = (pathlib.Path(__file__).parents[1] / "docs" / "user_guide.rst").read_text()
    guide = " ".join(guide.split())
    limit = f"{_first_use.INTERPRET_LIMIT:,}".replace(",", " ")
    assert f"a call on a record of more than {limit} samples waits for the compiled" in guide
