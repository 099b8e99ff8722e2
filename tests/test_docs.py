"""The documentation covers the public API and its snippets run (no Sphinx build).

Every name exported by :mod:`robustid` and by its public submodules appears in the API
reference (``docs/api.rst``), and every public class and function has an ``Examples``
section in its docstring. Gallery scripts parse and have a title docstring. Every code
snippet of README.md and docs/*.rst (Python and shell) runs and prints what its page
shows, or is listed with the reason it cannot run in a test.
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
import typing
import warnings

import _docs_shell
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
    for module in ("robust.offline", "baselines", "study"):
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
    modules += [importlib.import_module(f"robustid.{m}")
                for m in ("robust.offline", "baselines", "study")]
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
# Every code block of a page runs, in order, in one namespace per page (a page is read
# top to bottom: later snippets use the names and the files of earlier ones), in a
# temporary directory (snippets may write files). A ``python`` / ``pycon`` block with
# ``>>>`` prompts is a doctest: what it prints must be what the page shows. No snippet
# may warn with one of robustid's warnings (OutlierWarning, ConvergenceWarning, ...)
# that the page does not mention. A shell block (``bash``, ``console``, ...) runs its
# ``robustid`` commands and checks what the page says they print; the commands that
# cannot run in a test are listed with the reason (tests/_docs_shell.py). A block in any
# other language, or a bare reST literal block (``::``), fails: say what it is.

DOC_PAGES = [
    ROOT / "README.md",
    *sorted(p for p in (ROOT / "docs").glob("*.rst") if p.name != "sg_execution_times.rst"),
]  # (sphinx-gallery writes sg_execution_times.rst into docs/ when the docs are built)
# Pages whose snippets need something a checkout does not have: page -> (reason, ready).
NEEDS = {"real_data.rst": (f"the DaISy records (in {DAISY})", has_record("dryer"))}
PYTHON = {"python", "pycon"}
_RST_BLOCK = re.compile(r"^( *)\.\. code-block:: *(\S*)\s*$")
_RST_LITERAL = re.compile(r"^( *)(?!\.\. )\S.*::\s*$")  # a paragraph ending in "::"
_MD_BLOCK = re.compile(r"^```(\S*)\s*$")


class Block(typing.NamedTuple):
    """A code block of a page: its first line (1-based), language, code and the page's
    text around it (from the previous block to the next)."""

    line: int
    language: str
    code: str
    context: str = ""


def blocks(path: pathlib.Path) -> list[Block]:
    """The code blocks of a reST or Markdown page, in order (a bare ``::`` literal
    block has language ``"::"``)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found = []  # (line, language, code, first and last line index)
    i = 0
    while i < len(lines):
        if path.suffix == ".md" and (m := _MD_BLOCK.match(lines[i])):
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            found.append((i + 2, m.group(1), "\n".join(lines[i + 1 : end]), i, end))
            i = end
        elif path.suffix == ".rst" and (
            (m := _RST_BLOCK.match(lines[i])) or (m := _RST_LITERAL.match(lines[i]))
        ):
            language = m.group(2) if m.re is _RST_BLOCK else "::"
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
            code = textwrap.dedent("\n".join(body)).strip("\n")
            if code:  # a "::" that introduces nothing is not a block
                found.append((i + 1, language, code, i, j - 1))
            i = j - 1
        i += 1
    edges = [0, *(x for *_, first, last in found for x in (first, last)), len(lines)]
    return [  # the text from the end of the previous block to the start of the next one
        Block(line, language, code, "\n".join(lines[edges[2 * k] : edges[2 * k + 3]]))
        for k, (line, language, code, _, _) in enumerate(found)
    ]


def snippets(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line number, code) of the Python blocks of a reST or Markdown page."""
    return [(b.line, b.code) for b in blocks(path) if b.language in PYTHON]


PAGES_WITH_BLOCKS = [p for p in DOC_PAGES if blocks(p)]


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
        for line, language, code, context in blocks(path):
            where = f"{path.name}:{line}"
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if language in _docs_shell.SHELL:
                    _docs_shell.run_block(code, where, context)
                elif ">>>" in code:
                    test = parser.get_doctest(code, namespace, where, str(path), line)
                    out = io.StringIO()
                    result = runner.run(test, out=out.write, clear_globs=False)
                    assert not result.failed, (
                        f"{where}: the page shows other output\n{out.getvalue()}"
                    )
                else:
                    assert language in PYTHON, f"{where}: a {language!r} block (which?)"
                    exec(compile(code, where, "exec"), namespace)
            unexpected = _robustid_warnings(caught)
            assert not unexpected, f"{where} warns: {unexpected}"
    finally:
        plt.close("all")
        for value in namespace.values():  # a dask Client started by a snippet
            if type(value).__name__ == "Client" and hasattr(value, "close"):
                value.close()


@pytest.mark.parametrize("path", PAGES_WITH_BLOCKS, ids=lambda p: p.name)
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


def _shell_commands() -> list[tuple[str, str]]:
    """(page:line, command) of every shell block of every page."""
    return [
        (f"{p.name}:{b.line}", command)
        for p in DOC_PAGES
        for b in blocks(p)
        if b.language in _docs_shell.SHELL
        for command in _docs_shell.commands(b.code)
    ]


def test_every_block_is_python_or_shell():
    found = {f"{p.name}:{b.line}": b.language for p in DOC_PAGES for b in blocks(p)}
    assert set(found.values()) <= PYTHON | _docs_shell.SHELL, found
    # the Real data page's benchmark commands are a bash block
    assert any(k.startswith("real_data.rst:") and v == "bash" for k, v in found.items())


def test_every_shell_command_runs_or_is_listed():
    # also for the pages whose run is skipped here (real_data.rst without the records)
    kinds = {command: _docs_shell.classify(command) for _, command in _shell_commands()}
    assert "robustid demo" in kinds and kinds["robustid demo"] == "run"
    listed = _docs_shell.NOT_RUN.keys() | _docs_shell.PARSED_ONLY.keys()
    assert listed <= kinds.keys(), f"listed, no longer on any page: {listed - kinds.keys()}"
    with pytest.raises(AssertionError, match="neither runs"):
        _docs_shell.classify("python benchmarks/speed.py")


def test_shell_commands_are_split_as_a_shell_does():
    code = (
        'pip install ".[test]" && pytest\n'
        "robustid identify a.csv --u u1,u2 \\\n    --json m.json   # a comment\n"
        "# a comment line\n$ robustid validate m.json a.csv\n"
    )
    assert _docs_shell.commands(code) == [
        'pip install ".[test]"', "pytest", "robustid identify a.csv --u u1,u2 --json m.json",
        "robustid validate m.json a.csv",
    ]


def test_ci_runs_the_commands_the_pages_leave_to_it():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert 'pip install ".[test]" && pytest' in ci  # the README's test command, as it is
    ci_commands = [c for line in ci for c in _docs_shell.commands(line)]
    positions = [ci_commands.index(c) for c in _docs_shell.CI]  # each one, in this order
    assert positions == sorted(positions)
    assert set(_docs_shell.CI) <= _docs_shell.NOT_RUN.keys() & {c for _, c in _shell_commands()}


def test_parsed_only_commands_parse():
    for command in _docs_shell.PARSED_ONLY:
        args = _docs_shell.cli._parser().parse_args(command.split()[1:])
        assert args.func is not None


def test_demo_check_reads_the_page():
    out = "10 % one-sided outliers of magnitude 1000\n" + "".join(
        f"  x   log10 error {e:+.2f}   (0.1 s)\n" for e in (0.38, -1.48, -1.77)
    )
    page = "through 10 % one-sided outliers of\nmagnitude 1000 (around :math:`+0.4`), {} {}"
    _docs_shell._check_demo(out, page.format("(around :math:`-1.5`)", "(around :math:`-1.8`)"))
    with pytest.raises(AssertionError):
        _docs_shell._check_demo(out, page.format("(around :math:`-1.5`)", "(around :math:`-1.7`)"))
    with pytest.raises(AssertionError):
        _docs_shell._check_demo(out, "through 5 % one-sided outliers of magnitude 1000")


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
