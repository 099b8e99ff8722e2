"""One vocabulary: robustid's warnings share one base class and keep their standard kinds;
one name for a seed."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import warnings

import pytest
from statsmodels.tools.sm_exceptions import ConvergenceWarning as StatsmodelsConvergence

import robustid
from robustid import ConvergenceWarning, DivergenceWarning, OutlierWarning, RobustIDWarning


def _warning_classes() -> dict[str, type]:
    """Every Warning subclass defined in a robustid module (public or private)."""
    found = {}
    for info in pkgutil.walk_packages(robustid.__path__, "robustid."):
        if info.name.endswith(("cli", "simulate")):  # entry point; a callable-module shim
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (
                inspect.isclass(obj)
                and issubclass(obj, Warning)
                and obj.__module__.startswith("robustid")
            ):
                found[f"{obj.__module__}.{name}"] = obj
    return found


WARNINGS = _warning_classes()


def test_the_package_defines_its_warnings():
    assert {OutlierWarning, DivergenceWarning, ConvergenceWarning} <= set(WARNINGS.values())


@pytest.mark.parametrize("name", sorted(WARNINGS))
def test_every_warning_derives_from_the_package_base(name):
    assert issubclass(WARNINGS[name], RobustIDWarning)


def test_each_keeps_its_standard_kind():
    assert issubclass(OutlierWarning, UserWarning)
    assert issubclass(DivergenceWarning, RuntimeWarning)
    assert not issubclass(DivergenceWarning, UserWarning)
    assert issubclass(ConvergenceWarning, StatsmodelsConvergence)


def test_one_filter_catches_them_all():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("ignore")
        warnings.simplefilter("always", RobustIDWarning)
        for cls in (OutlierWarning, DivergenceWarning, ConvergenceWarning):
            warnings.warn("x", cls, stacklevel=1)
        warnings.warn("not ours", UserWarning, stacklevel=1)
    assert [w.category for w in caught] == [OutlierWarning, DivergenceWarning, ConvergenceWarning]


def test_no_public_callable_takes_rng():
    """``random_state`` is the one name of a seed (statsmodels' and scikit-learn's)."""
    import inspect as _inspect

    for name in robustid.__all__:
        obj = getattr(robustid, name)
        members = vars(obj).values() if _inspect.ismodule(obj) else [obj]
        for member in members:
            if callable(member) and getattr(member, "__module__", "").startswith("robustid"):
                try:
                    params = _inspect.signature(member).parameters
                except (TypeError, ValueError):
                    continue
                assert "rng" not in params, f"{name}: {member.__qualname__} takes rng"
