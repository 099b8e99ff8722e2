"""The real DaISy records, read through :func:`robustid.load_daisy` from one location.

The location is ``$ROBUSTID_DATA`` (robustid's own data home variable, see
:func:`robustid.data.datasets.get_data_home`) when that holds the records, else
``../shared/data/daisy`` beside the repository or beside a folder above it (a git
worktree). Tests that need a record skip cleanly where it is absent (a user's clone).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from robustid.data.datasets import RECORDS, DaisyRecord, load_daisy

_ROOT = Path(__file__).resolve().parents[1]


def daisy_home() -> Path:
    """The folder the tests read DaISy records from (it may not exist)."""
    env = os.environ.get("ROBUSTID_DATA")
    if env and (Path(env) / RECORDS["dryer"].file).is_file():
        return Path(env)
    shared = (p / "shared" / "data" / "daisy" for p in _ROOT.parents)
    return next((p for p in shared if p.is_dir()), _ROOT.parent / "shared" / "data" / "daisy")


DAISY = daisy_home()


def has_record(name: str) -> bool:
    return (DAISY / RECORDS[name].file).is_file()


def daisy(name: str) -> DaisyRecord:
    """The whole record ``name`` of :data:`robustid.data.datasets.RECORDS`; skips if absent."""
    if not has_record(name):
        pytest.skip(f"DaISy record {name!r} is not in {DAISY}")
    return load_daisy(name, data_home=DAISY)
