"""Shared test configuration: one deterministic hypothesis profile, the ``slow`` marker.

Every hypothesis test runs with ``derandomize=True`` and no example database, so a run
of the suite depends only on the code under test (a fresh clone, CI and a developer's
checkout see the same examples). ``HYPOTHESIS_PROFILE=explore`` switches to random
exploration with the database, for hunting new counterexamples by hand.

The kernels compile at their first call (``ROBUSTID_KERNELS=compiled``, numba's own
behaviour), so that every test of a compiled path runs it compiled; set
``ROBUSTID_KERNELS=interpreted`` to run a test file on the kernels' Python source instead
(``tests/test_first_use.py`` checks the default, ``auto``).
"""

import os

import pytest

os.environ.setdefault("ROBUSTID_KERNELS", "compiled")

from hypothesis import HealthCheck, settings

settings.register_profile(
    "deterministic",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "slow: compiles kernels or starts subprocesses (deselect: -m 'not slow')"
    )
    config.addinivalue_line(
        "markers", "background: its module's BACKGROUND.start() runs when it is collected"
    )


@pytest.hookimpl(trylast=True)  # after -m / -k have deselected
def pytest_collection_modifyitems(config, items):
    """Start the subprocess of a test marked ``background`` once the tests are collected,
    and run the test last: the process runs on the core the sequential suite leaves idle,
    and the test collects its result (``tests/test_first_use.py``: a first use that
    compiles in the background)."""
    background = [item for item in items if item.get_closest_marker("background")]
    for item in background:
        item.module.BACKGROUND.start()
    # last, so that their processes have had the whole suite's time to finish
    items[:] = [item for item in items if item not in background] + background
