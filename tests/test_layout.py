"""The package layout: the developer page's code map names exactly the package's folders
and modules, and the old paths of the modules moved in 0.2 still import, as the same
module, and nothing in the repository uses them."""

import ast
import importlib
import pathlib
import re
import sys
import warnings

import pytest

import robustid
from robustid._moved import MOVED, old_name

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "robustid"


def code_map() -> list[str]:
    """The paths the code map of docs/developer.rst lists, in order."""
    text = (ROOT / "docs" / "developer.rst").read_text(encoding="utf-8")
    section = text.split("Code map\n--------\n", 1)[1].split("\n-----", 1)[0]
    return re.findall(r"^\* ``(robustid/[\w/.]*)``", section, flags=re.M)


def package_entries() -> set[str]:
    """Each folder (``robustid/x/``) and each module other than an ``__init__.py``."""
    entries = set()
    for p in PACKAGE.rglob("*.py"):
        rel = p.relative_to(ROOT).as_posix()
        entries.add(rel.rsplit("/", 1)[0] + "/" if p.name == "__init__.py" else rel)
    return entries


def test_code_map_lists_every_folder_and_module_once():
    listed = code_map()
    assert len(listed) == len(set(listed)), "a path is listed twice"
    entries = package_entries()
    assert set(listed) - entries == set(), "listed but not in the package"
    assert entries - set(listed) == set(), "in the package but not in docs/developer.rst"


def test_code_map_parser_reads_folders_and_modules():
    # the comparison above is against the files: a module without a line is reported
    assert "robustid/online/plid.py" in package_entries()
    assert "robustid/model/" in code_map() and "robustid/" in code_map()


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_path_imports_the_moved_module_itself(old):
    new = importlib.import_module(MOVED[old])
    saved = sys.modules.pop(old, None)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(old)
        assert module is new
        assert module.__name__ == MOVED[old] and module.__spec__.name == MOVED[old]
        assert [w.category for w in caught] == [DeprecationWarning]
        assert MOVED[old] in str(caught[0].message)
    finally:
        if saved is not None:
            sys.modules[old] = saved


def test_submodule_of_a_moved_package_is_the_same_object():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        old = importlib.import_module("robustid.offline.lts")
    assert old is importlib.import_module("robustid.robust.offline.lts")
    assert old.LTS is robustid.LTS


def test_pickle_naming_an_old_path_loads(tmp_path):
    import pickle

    # a 0.1 pickle names the class by its module then: robustid.esr.Structure
    structure = robustid.esr.Structure(2)
    data = pickle.dumps(structure, protocol=2).replace(
        b"robustid.model.esr", b"robustid.esr")
    assert b"robustid.esr" in data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert pickle.loads(data) == structure


def test_package_level_names_are_unchanged():
    for name in robustid.__all__:
        assert getattr(robustid, name) is not None
    assert robustid.esr is importlib.import_module("robustid.model.esr")
    assert robustid.divergence is importlib.import_module("robustid.online.divergence")


def _imported_modules(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield node.lineno, [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # from robustid import esr is robustid's attribute (robustid.__all__), not a path
            names = [f"{node.module}.{a.name}" for a in node.names
                     if not (node.module == "robustid" and a.name in robustid.__all__)]
            yield node.lineno, [node.module, *names]


def test_nothing_in_the_repository_imports_an_old_path():
    used = []
    for folder in ("robustid", "tests", "examples", "benchmarks", "docs"):
        for p in (ROOT / folder).rglob("*.py"):
            if "_build" in p.parts or "auto_examples" in p.parts:
                continue
            for line, names in _imported_modules(ast.parse(p.read_text(encoding="utf-8"))):
                used += [f"{p.relative_to(ROOT)}:{line} {n}" for n in names
                         if n.startswith("robustid") and old_name(n)]
    assert used == []


def test_old_paths_are_not_files():
    # a file at an old path would stop git following the move as a rename
    for old in MOVED:
        path = ROOT.joinpath(*old.split("."))
        assert not path.with_suffix(".py").exists(), old
        assert not (path / "__init__.py").exists(), old
