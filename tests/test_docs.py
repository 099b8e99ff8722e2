"""The documentation covers the public API and its snippets run (no Sphinx build).

Every name exported by :mod:`robustid` and by its public submodules appears in the API
reference (``docs/api.rst``), and every public class and function has an ``Examples``
section in its docstring. Gallery scripts parse and have a title docstring. Every Python
snippet of README.md and docs/*.rst runs and prints what its page shows.
"""

from __future__ import annotations

import ast
import doctest
import importlib
import importlib.util
import inspect
import io
import json
import pathlib
import re
import sys
import textwrap
import types
import warnings

import matplotlib
import pytest
from _daisy import DAISY, has_record

import robustid

ROOT = pathlib.Path(__file__).resolve().parents[1]
API = (ROOT / "docs" / "api.rst").read_text(encoding="utf-8")
EXAMPLES = sorted((ROOT / "examples").glob("plot_*.py"))


def _public() -> list[tuple[str, object]]:
    """(qualified name, object) of every public class/function, top level and submodules."""
    found: dict[str, object] = {}
    for name in robustid.__all__:
        obj = getattr(robustid, name)
        if isinstance(obj, types.ModuleType):
            for sub in getattr(obj, "__all__", []):
                found.setdefault(f"{obj.__name__}.{sub}", getattr(obj, sub))
        else:
            found[f"robustid.{name}"] = obj
    for module in ("offline", "baselines", "study"):
        mod = importlib.import_module(f"robustid.{module}")
        for sub in getattr(mod, "__all__", []):
            obj = getattr(mod, sub)
            if not any(obj is seen for seen in found.values()):
                found[f"robustid.{module}.{sub}"] = obj
    return [(k, v) for k, v in found.items() if inspect.isclass(v) or inspect.isroutine(v)]


PUBLIC = _public()


@pytest.mark.parametrize("name", [n for n, _ in PUBLIC])
def test_public_name_in_api_reference(name):
    short = name.rsplit(".", 1)[1]
    assert f"\n   {short}\n" in API, f"{name} has no entry in docs/api.rst"


@pytest.mark.parametrize("name, obj", PUBLIC)
def test_public_name_has_example(name, obj):
    doc = inspect.getdoc(obj) or ""
    assert "Examples\n--------" in doc, f"{name}: no Examples section in its docstring"


def test_public_submodules_in_api_reference():
    modules = [getattr(robustid, n) for n in robustid.__all__]
    modules += [importlib.import_module(f"robustid.{m}") for m in ("offline", "baselines", "study")]
    for mod in modules:
        if isinstance(mod, types.ModuleType):
            assert f".. automodule:: {mod.__name__}" in API


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_gallery_script_has_title(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    doc = ast.get_docstring(tree)
    assert doc, f"{path.name}: sphinx-gallery needs a docstring with a title"
    title, underline = doc.splitlines()[:2]
    assert title and set(underline) == {"="} and len(underline) >= len(title)


def test_gallery_has_enough_examples():
    assert len(EXAMPLES) >= 6


# --- the code snippets of README.md and docs/*.rst run ---------------------------------
#
# Every ``python`` / ``pycon`` block of a page runs, in order, in one namespace per page
# (a page is read top to bottom: later snippets use the names of earlier ones), in a
# temporary directory (snippets may write files). A block with ``>>>`` prompts is a
# doctest: what it prints must be what the page shows. No snippet may warn with one of
# robustid's warnings (OutlierWarning, ConvergenceWarning, ...) that the page does not
# mention. Shell blocks (``bash``) are not run.

DOC_PAGES = [
    ROOT / "README.md",
    *sorted(p for p in (ROOT / "docs").glob("*.rst") if p.name != "sg_execution_times.rst"),
]  # (sphinx-gallery writes sg_execution_times.rst into docs/ when the docs are built)
# Pages whose snippets need something a checkout does not have: page -> (reason, ready).
NEEDS = {"real_data.rst": (f"the DaISy records (in {DAISY})", has_record("dryer"))}
_RST_BLOCK = re.compile(r"^( *)\.\. code-block:: (python|pycon)\s*$")
_MD_BLOCK = re.compile(r"^```(python|pycon)\s*$")


def snippets(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line number, code) of the Python blocks of a reST or Markdown page."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found = []
    i = 0
    while i < len(lines):
        if path.suffix == ".md" and _MD_BLOCK.match(lines[i]):
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            found.append((i + 2, "\n".join(lines[i + 1 : end])))
            i = end
        elif path.suffix == ".rst" and (m := _RST_BLOCK.match(lines[i])):
            indent = len(m.group(1))
            j = i + 1
            while j < len(lines) and lines[j].strip().startswith(":"):  # directive options
                j += 1
            body = []
            while j < len(lines) and (
                not lines[j].strip() or len(lines[j]) - len(lines[j].lstrip()) > indent
            ):
                body.append(lines[j])
                j += 1
            while body and not body[-1].strip():
                body.pop()
            found.append((i + 1, textwrap.dedent("\n".join(body)).strip("\n")))
            i = j - 1
        i += 1
    return found


PAGES_WITH_SNIPPETS = [p for p in DOC_PAGES if snippets(p)]


def _robustid_warnings(caught) -> list[str]:
    return [
        f"{w.category.__name__}: {w.message}"
        for w in caught
        if w.category.__module__.startswith("robustid")
    ]


def _run_page(path: pathlib.Path) -> None:
    import matplotlib.pyplot as plt

    namespace: dict = {"__name__": "__main__"}
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    parser = doctest.DocTestParser()
    try:
        for line, code in snippets(path):
            where = f"{path.name}:{line}"
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if ">>>" in code:
                    test = parser.get_doctest(code, namespace, where, str(path), line)
                    out = io.StringIO()
                    result = runner.run(test, out=out.write, clear_globs=False)
                    assert not result.failed, (
                        f"{where}: the page shows other output\n{out.getvalue()}"
                    )
                else:
                    exec(compile(code, where, "exec"), namespace)
            unexpected = _robustid_warnings(caught)
            assert not unexpected, f"{where} warns: {unexpected}"
    finally:
        plt.close("all")
        for value in namespace.values():  # a dask Client started by a snippet
            if type(value).__name__ == "Client" and hasattr(value, "close"):
                value.close()


@pytest.mark.parametrize("path", PAGES_WITH_SNIPPETS, ids=lambda p: p.name)
def test_page_snippets_run(path, tmp_path, monkeypatch):
    reason, ready = NEEDS.get(path.name, ("", True))
    if not ready:
        pytest.skip(f"{path.name} needs {reason}")
    monkeypatch.chdir(tmp_path)
    if has_record("dryer"):  # fetch_daisy finds the records cached: no download
        monkeypatch.setenv("ROBUSTID_DATA", str(DAISY))
    matplotlib.use("Agg")
    _run_page(path)


def test_snippets_are_found():
    # the extraction itself: every page's blocks, none empty, README's three
    counts = {p.name: len(snippets(p)) for p in DOC_PAGES}
    assert counts["README.md"] == 3 and counts["user_guide.rst"] >= 6
    assert all(code.strip() for p in DOC_PAGES for _, code in snippets(p))
    assert "pd.read_csv" in "".join(code for _, code in snippets(ROOT / "README.md"))


def test_identify_example_does_not_warn():
    # the identify docstring's example must not raise an OutlierWarning of its own
    test = doctest.DocTestFinder().find(robustid.identify, "identify")[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error", robustid.OutlierWarning)
        result = doctest.DocTestRunner().run(test, out=lambda s: None)
    assert result.attempted and not result.failed


def _check_rendered():
    spec = importlib.util.spec_from_file_location(
        "check_rendered", ROOT / "docs" / "check_rendered.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["check_rendered"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_check_rendered_reports_overflow(tmp_path):
    cr = _check_rendered()
    page = tmp_path / "page.html"
    page.write_text("<html><body><p>text</p></body></html>", encoding="utf-8")
    copy = cr.with_probe(page)
    assert copy.parent == page.parent and cr.PROBE_ID in copy.read_text(encoding="utf-8")
    # what the probe writes into the page, as Chromium dumps it
    report = {
        "width": 1280,
        "page": 1400,
        "height": 3000,
        "items": [
            {"el": "table.real-data-table", "where": "results", "text": "data set",
             "kind": "table wider than its box", "need": 693, "have": 624},
        ],
    }  # fmt: skip
    dom = cr.parse(
        f'<body><script type="application/json" id="{cr.PROBE_ID}">'
        f"{json.dumps(report)}</script></body>"
    )
    problems = cr.layout_problems(cr.probe_report(dom))
    assert len(problems) == 2
    assert "scrolls sideways at 1280 px: 1400 px wide" in problems[0]
    assert "table wider than its box" in problems[1] and "#results" in problems[1]
    assert cr.layout_problems(cr.probe_report(cr.parse("<body></body>"))) == [
        "the layout probe did not run (no width measurements)"
    ]
    assert not cr.layout_problems({**report, "page": 1280, "items": []})
