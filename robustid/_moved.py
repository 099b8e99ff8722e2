"""The modules that moved into concept folders in 0.2, importable at their old paths.

:data:`MOVED` maps each old public path (``robustid.esr``, ``robustid.plid``, ...) to the
module's place today. :func:`install` (run by ``import robustid``) puts an import hook in
front of :data:`sys.meta_path`: importing an old path, or a submodule of an old package
path (``robustid.offline.arx``), gives the module at the new path itself — the same object,
so private names, monkeypatching and pickles that name the old path keep working — with a
:class:`DeprecationWarning` the first time. There is no file at the old paths (git follows
each move as a rename). The old paths are kept for one release; nothing in the package, its
tests, docs or examples uses them (``tests/test_layout.py``).

Examples
--------
>>> import importlib
>>> old_name("robustid.offline.arx")
'robustid.robust.offline.arx'
>>> importlib.import_module("robustid.model.esr").__name__
'robustid.model.esr'
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings

__all__ = ["MOVED", "install", "old_name"]

#: old public module path -> its module today
MOVED = {
    "robustid.esr": "robustid.model.esr",
    "robustid.results": "robustid.identification.results",
    "robustid.psi": "robustid.robust.psi",
    "robustid.offline": "robustid.robust.offline",
    "robustid.plid": "robustid.online.plid",
    "robustid.history": "robustid.online.history",
    "robustid.divergence": "robustid.online.divergence",
    "robustid.checkpoint": "robustid.online.checkpoint",
    "robustid.baselines.rls": "robustid.online.rls",
    "robustid.baselines.kalman": "robustid.online.kalman",
    "robustid.baselines.robust_kf": "robustid.filters.robust_kf",
    "robustid.selection": "robustid.identification.selection",
    "robustid.streams": "robustid.identification.streams",
    "robustid.simulation": "robustid.data.simulation",
    "robustid.datasets": "robustid.data.datasets",
}


def old_name(name: str) -> str | None:
    """The module today of an old path ``name`` (or a submodule of one); None otherwise."""
    for old, new in MOVED.items():
        if name == old or name.startswith(old + "."):
            return new + name[len(old):]
    return None


class _OldPath:
    """The import hook (a meta-path finder and its loader): an old path loads as the module
    at its new path."""

    def find_spec(self, name, path=None, target=None):
        new = old_name(name)
        return None if new is None else importlib.util.spec_from_loader(name, self)

    def create_module(self, spec):
        new = old_name(spec.name)
        module = importlib.import_module(new)
        # stacklevel 2: the importing line (the import machinery's frames are skipped)
        warnings.warn(f"{spec.name} moved to {new}; the old path is kept for one release",
                      DeprecationWarning, stacklevel=2)
        self._spec = module.__spec__  # the import system overwrites it with the old path's
        return module

    def exec_module(self, module):
        module.__spec__ = self._spec


def install() -> None:
    """Put the old-path hook first on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _OldPath) for f in sys.meta_path):
        sys.meta_path.insert(0, _OldPath())
