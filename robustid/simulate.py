"""Deprecated alias of :mod:`robustid.data.simulation` (kept for one release).

``from robustid.simulate import simulate, thesis_plant`` still works, with a
:class:`DeprecationWarning`; use ``from robustid.data.simulation import ...`` or call
``robustid.simulate(...)``. Importing this module rebinds the package attribute
``robustid.simulate`` to it, so the module itself is callable (it forwards to
:func:`robustid.data.simulation.simulate`) and ``robustid.simulate(...)`` keeps working.
"""

import sys
import types
import warnings

from .data import simulation as _simulation

_MESSAGE = (
    "robustid.simulate is the function now; the module robustid.simulate is deprecated: "
    "import from robustid.data.simulation instead"
)


def _warn() -> None:
    warnings.warn(_MESSAGE, DeprecationWarning, stacklevel=3)


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return _simulation.simulate(*args, **kwargs)

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        value = getattr(_simulation, name)  # AttributeError for an unknown name
        _warn()
        return value

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(_simulation.__all__))


__all__: list[str] = []  # nothing public: the names live in robustid.data.simulation
sys.modules[__name__].__class__ = _CallableModule
warnings.warn(_MESSAGE, DeprecationWarning, stacklevel=2)
