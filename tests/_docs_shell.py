"""The shell blocks of README.md and docs/*.rst: every command runs, or is listed here.

A shell block (``bash``, ``console``, ``shell``, ``sh``) is split into commands
(backslash continuations joined, ``# comments`` and ``$`` prompts dropped, ``&&``
separating). :func:`run_block` runs each ``robustid ...`` command in-process
(:func:`robustid.cli.main`) in the page's directory, after the page's earlier Python
snippets, which write the files it names: it must exit with 0 and warn about nothing,
and what the page says it prints is checked (:data:`CHECKS`). A command that cannot run
in a test is listed in :data:`NOT_RUN` with the reason, or in :data:`PARSED_ONLY`
(its options are parsed by the console script's own parser, it is not run). A command
of a page that is in neither fails: a new snippet is run or listed explicitly.
"""

from __future__ import annotations

import contextlib
import io
import pathlib
import re
import shlex
import warnings
from collections.abc import Callable

from robustid import cli

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHELL = {"bash", "console", "shell", "sh"}

_TESTS = "CI runs it (.ci/run), and the tests run from that install"
#: command -> why it does not run in a test.
NOT_RUN = {
    "pip install .": "installs the package into the environment; " + _TESTS,
    'pip install ".[test]"': "installs the package with its test extra; " + _TESTS,
    "pytest": "the test suite this test is part of; .ci/run runs it",
    'pip install ".[docs]"': "installs the docs extra; .ci/run runs it before the build",
    "bash docs/build.sh --clean": "the whole Sphinx build (minutes, MathJax via npm, "
    "the gallery run); .ci/run runs it and checks the pages in headless Chromium",
    "python benchmarks/real_data.py --out docs/_static/real_data.md": "the whole Real "
    "data table (80 identify runs, the DaISy records); tests/test_real_data_table.py "
    "regenerates its dryer rows through the same code and compares them with the page",
    "python benchmarks/real_data.py --corpus --out docs/_static/real_data_corpus.md":
    "minutes on the further DaISy records (ballbeam, CD arm, thermic wall), which the "
    "tests' data folder need not hold",
    "python benchmarks/real_data_figure.py": "redraws the committed figure from the "
    "DaISy records (a dozen identify runs); its table conversion is tested in "
    "tests/test_real_data_table.py",
}
#: the commands of NOT_RUN that .ci/run runs, in the order the pages give them.
CI = [
    'pip install ".[test]"', "pytest", 'pip install ".[docs]"', "bash docs/build.sh --clean"
]
_STUDY = (
    "the full study at 50 seeds takes about a minute on 2 cores (the figure of the Thesis "
    "page); tests/test_study.py runs the experiments and the command at small sizes"
)
#: command -> why it is only parsed (its subcommand and options exist), not run.
PARSED_ONLY = {
    "robustid study all --seeds 50 --out study/": _STUDY,
    "robustid study all --seeds 50": _STUDY,
}


def commands(code: str) -> list[str]:
    """The commands of a shell block, whitespace normalised, in order."""
    found = []
    for line in code.replace("\\\n", " ").splitlines():
        line = re.sub(r"^\$\s+", "", re.sub(r"(^|\s)#.*", "", line).strip())
        found += [" ".join(c.split()) for c in line.split("&&") if c.strip()]
    return found


def classify(command: str) -> str:
    """``"run"``, ``"parsed"`` or ``"not run"``; a command in none raises AssertionError."""
    if command in NOT_RUN:
        return "not run"
    if command in PARSED_ONLY:
        return "parsed"
    assert command.startswith("robustid "), (
        f"{command!r} neither runs in tests/test_docs.py nor is listed in "
        "tests/_docs_shell.py (NOT_RUN / PARSED_ONLY) with the reason"
    )
    return "run"


# --- what the pages say the commands print ----------------------------------------------


def _check_demo(out: str, page: str) -> None:
    """The outliers the page names, and the log10 errors it quotes ("around +0.4")."""
    for share, size in re.findall(r"(\d+) % one-sided outliers of\s+magnitude (\d+)", page):
        assert f"{share} % one-sided outliers of magnitude {size}" in out
    errors = [float(e) for e in re.findall(r"log10 error ([+-]\d+\.\d+)", out)]
    quoted = [float(q) for q in re.findall(r"around :math:`([+-]?\d+\.\d+)`", page)]
    assert len(errors) == 3 and quoted in ([], [round(e, 1) for e in errors]), (out, quoted)


def _check_identify(out: str, page: str) -> None:
    assert re.search(r"identified order \d+, delay \[[\d, ]+\], \d+ of \d+ samples", out)


def _check_fit(out: str, page: str) -> None:
    fits = [float(f) for f in re.findall(r"fit .*: (-?\d+\.\d+) %", out)]
    assert fits and min(fits) > 50.0, out  # the pages' records: a model of their plant


#: subcommand -> check of (its stdout, the page's text).
CHECKS: dict[str, Callable[[str, str], None]] = {
    "demo": _check_demo,
    "identify": _check_identify,
    "validate": _check_fit,
}
#: subcommands whose output depends on their arguments only (no file read): run once.
_PURE = {"demo"}
_cache: dict[tuple[str, ...], str] = {}


def run_block(code: str, where: str, page: str) -> None:
    """Run (or parse) the commands of one shell block in the current directory."""
    for command in commands(code):
        kind = classify(command)
        argv = shlex.split(command)[1:]
        if kind == "parsed":
            cli._parser().parse_args(argv)
        elif kind == "run":
            out = _run(argv, f"{where}: {command}")
            if argv[0] in CHECKS:
                CHECKS[argv[0]](out, page)
            if "--validate" in argv:
                _check_fit(out, page)


def _run(argv: list[str], where: str) -> str:
    key = tuple(argv)
    if key in _cache:
        return _cache[key]
    stdout, stderr = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(record=True) as caught,
        contextlib.redirect_stdout(stdout),
        contextlib.redirect_stderr(stderr),
    ):
        warnings.simplefilter("always")
        status = cli.main(argv)
    ours = [f"{w.category.__name__}: {w.message}" for w in caught
            if w.category.__module__.startswith("robustid")]
    err = stderr.getvalue()
    assert status == 0, f"{where}: exit status {status}\n{err}"
    assert not ours and "warning" not in err.lower(), f"{where} warns: {ours}\n{err}"
    if argv[0] in _PURE:
        _cache[key] = stdout.getvalue()
    return stdout.getvalue()
