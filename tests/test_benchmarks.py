"""Every benchmark script imports (its module-level names resolve against the package as it
is now), so that a refactor that breaks one fails here and not the next time someone runs
it; running them is for ``benchmarks/`` itself (minutes each)."""

import importlib
import pathlib
import sys

import pytest

BENCHMARKS = pathlib.Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p.stem for p in BENCHMARKS.glob("*.py") if not p.stem.startswith("_"))


@pytest.mark.parametrize("name", SCRIPTS)
def test_benchmark_imports(name, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    module = importlib.import_module(name)
    assert callable(getattr(module, "main", None)), f"benchmarks/{name}.py has no main()"
    sys.modules.pop(name, None)


def test_bench_identify_times_every_stage(monkeypatch, capsys):
    """The stage split of ``bench_identify.py`` wraps functions identify still calls (a
    renamed stage would print 0 ms; the split raises then)."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    bench = importlib.import_module("bench_identify")
    from robustid.data.simulation import simulate, thesis_plant

    data = simulate(thesis_plant(), 600, epsilon=0.15, magnitude=1000.0, random_state=0)
    bench.stage_split(data, 1)
    out = capsys.readouterr().out.splitlines()
    rows = [line for line in out if " ms " in line and "calls)" in line]
    assert len(rows) == len(bench.STAGES)
    assert all("(0.0 calls)" not in line for line in rows)
    sys.modules.pop("bench_identify", None)
