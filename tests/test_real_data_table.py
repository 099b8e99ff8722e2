"""The committed Real data table is what ``benchmarks/real_data.py`` computes today.

The docs page includes ``docs/_static/real_data_table.rst``, converted from the
benchmark's output ``docs/_static/real_data.md`` (both committed: the docs build without
the DaISy records). One row is regenerated here through the benchmark's own code path
(:func:`real_data.row`, which its ``table`` calls for every row) and compared cell by cell,
at the printed precision, with the committed table: the cheapest fully determined row,
the dryer at order 2, delay 3, clean (five seeds of ``identify`` on 667 samples; the
clean row's LS ARX is deterministic), and the same at 5 % spikes.
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import pytest
from _daisy import DAISY, has_record

ROOT = pathlib.Path(__file__).resolve().parents[1]
STATIC = ROOT / "docs" / "_static"


def _benchmark(name: str):
    """``benchmarks/<name>.py`` as a module."""
    path = ROOT / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # real_data_figure imports real_data by name
    spec.loader.exec_module(module)
    return module


def rst_rows(text: str) -> list[list[str]]:
    """The rows (header first) of the first RST list-table of ``text``."""
    rows: list[list[str]] = []
    for line in text.splitlines():
        if line.startswith("   * - "):
            rows.append([line[len("   * - ") :]])
        elif line.startswith("     - ") and rows:
            rows[-1].append(line[len("     - ") :])
    return rows


def md_rows(text: str) -> list[list[str]]:
    """The rows (header first) of the first markdown table of ``text``."""
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in lines if "---" not in ln]


def test_page_table_is_the_benchmark_output_converted():
    md = (STATIC / "real_data.md").read_text(encoding="utf-8")
    rst = (STATIC / "real_data_table.rst").read_text(encoding="utf-8")
    figure = _benchmark("real_data_figure")
    assert rst == figure.markdown_to_rst(md)
    assert rst_rows(rst) == md_rows(md) and len(md_rows(md)) == 17  # header + 16 rows


def test_parsers_read_one_table():
    md = "text\n\n| a | b |\n|---|---|\n| 1 | 2 [1, 3] |\n"
    rst = ".. list-table::\n\n   * - a\n     - b\n   * - 1\n     - 2 [1, 3]\n"
    assert md_rows(md) == rst_rows(rst) == [["a", "b"], ["1", "2 [1, 3]"]]


@pytest.mark.skipif(not has_record("dryer"), reason=f"the DaISy records are not in {DAISY}")
@pytest.mark.parametrize("level", [0, 5])
def test_one_row_of_the_table_is_regenerated(level):
    real_data = _benchmark("real_data")
    records = {"dryer": real_data.load_one(DAISY, "dryer")}
    failures: list[str] = []
    cells = real_data.row(records, "dryer", 2, 3, level, True, failures)
    rows = rst_rows((STATIC / "real_data_table.rst").read_text(encoding="utf-8"))
    committed = next(r for r in rows[1:] if r[:4] == ["dryer", "2", "3", str(level)])
    assert not failures
    assert dict(zip(rows[0], cells, strict=True)) == dict(zip(rows[0], committed, strict=True))


def test_full_sweep_counts_what_it_ran(monkeypatch):
    """``--full-sweep`` on one record and order (both families, delays 0 and 1, clean):
    its count of runs is the product of its axes, and none fails."""
    if not has_record("thermic_res_wall"):
        pytest.skip(f"DaISy thermic_res_wall is not in {DAISY}")
    real_data = _benchmark("real_data")
    monkeypatch.setattr(real_data, "FULL_ORDERS", range(2, 3))
    lines, failures = real_data.full_sweep(DAISY, ["thermic wall"], levels=(0,))
    assert failures == 0
    assert lines[0].startswith("Full sweep: 4 identify runs (thermic wall;")
    assert "exceptions 0, refused with a clear ValueError 0" in lines[0]


@pytest.mark.skipif(not has_record("dryer"), reason=f"the DaISy records are not in {DAISY}")
def test_one_auto_choice_of_the_auto_table_is_regenerated():
    """The structure ``identify("auto", delay="auto")`` chooses on the clean dryer, and its
    validation fit, are the committed ``--auto`` table's (``docs/_static/real_data_auto.md``,
    shown on the Real data page), through the benchmark's own calls."""
    real_data = _benchmark("real_data")
    label, file, columns, _ = next(r for r in real_data.auto_records() if r[0] == "dryer")
    est, val = real_data.robustid.load_daisy(DAISY / f"{file}.dat", columns=columns).split(2 / 3)
    model, structure = real_data._auto_fit(est.u, est.y, "auto", "auto", 0)
    chosen = f"({structure.order}, {real_data._delay_label(structure.delay)})"
    fit = f"{real_data.score(model, val.u, val.y):.1f}"
    rows = md_rows((STATIC / "real_data_auto.md").read_text(encoding="utf-8"))
    committed = next(r for r in rows[1:] if r[:2] == [label, "0"])
    assert [chosen, fit] == committed[2:4]


@pytest.mark.skipif(not has_record("CD_player_arm"),
                    reason=f"DaISy CD_player_arm is not in {DAISY}")
def test_the_clean_state_space_cell_of_the_corpus_table_is_regenerated():
    """The CD-player arm's two-output row of the corpus table (``real_data.md`` of the
    further records, ``--corpus``): its clean cell, ``identify(model="ss")`` at the row's
    order and delay scored per output, is the committed one."""
    real_data = _benchmark("real_data")
    label, file, columns, orders, delays, _ = real_data.CORPUS[-1]
    est, val = real_data.robustid.load_daisy(DAISY / f"{file}.dat", columns=columns).split(2 / 3)
    model = real_data.robustid.identify(est.u, est.y, orders[0], delay=delays[0], model="ss")
    cell = " / ".join(f"{v:.1f}" for v in real_data.score_ss(model, val.u, val.y))
    rows = md_rows((STATIC / "real_data_corpus.md").read_text(encoding="utf-8"))
    committed = next(r for r in rows[1:] if r[0] == label)
    assert committed[1:3] == [str(orders[0]), str(delays[0])]
    assert cell == committed[4]
