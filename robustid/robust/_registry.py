"""The ψ registry (:func:`register`) and the resolution of the ``psi`` argument.

Each ψ is declared once, by :func:`register`: its ``psi=`` name (:func:`psi_name`,
:func:`psi_names`, :func:`as_norm`), its tuning fields (``repr``, checkpoints:
:data:`NORMS`) and its compiled-kernel code (:func:`as_kernel_spec`). The norms register
themselves in :mod:`robustid.robust.psi`, which re-exports every name here: import them
from there (the registry is filled when that module is imported).
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from statsmodels.robust.norms import RobustNorm

from . import _kernels

__all__ = [
    "KernelSpec",
    "NormEntry",
    "NORMS",
    "register",
    "psi_name",
    "psi_names",
    "as_norm",
    "as_kernel_spec",
]

KernelSpec = tuple[int, tuple[float, float, float, float]]
_IDENTITY_SPEC: KernelSpec = (_kernels.PSI_IDENTITY, (0.0, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class NormEntry:
    """One registered ψ: its class, tuning fields and kernel spec (see :func:`register`).

    Attributes
    ----------
    cls : type
        The exact :class:`~statsmodels.robust.norms.RobustNorm` subclass (a subclass of it
        is not this ψ: it may change ψ).
    tuning : tuple of str
        The constructor parameters that define an instance (also its attribute names).
    spec : callable or None
        ``norm -> (code, 4 floats)`` for the compiled kernel, None for the Python path.
    """

    cls: type
    tuning: tuple[str, ...]
    spec: Callable[[RobustNorm], KernelSpec] | None


_REGISTRY: dict[str, NormEntry] = {}
#: Every registered ψ by class name (read-only view of the registry).
NORMS = MappingProxyType(_REGISTRY)
#: ``psi=`` names: the least-squares aliases and each registered name.
_NAMES: dict[str, type | None] = {"ls": None, "none": None, "identity": None}
#: Names kept for one release: alias -> (its ``_NAMES`` name, a note for the FutureWarning).
_ALIASES: dict[str, tuple[str, str]] = {}


def register(
    cls: type | None = None,
    *,
    name: str | None = None,
    tuning: tuple[str, ...] = (),
    code: int | None = None,
    spec: Callable[[RobustNorm], KernelSpec] | None = None,
    aliases: Mapping[str, str] = MappingProxyType({}),
):
    """Declare a ψ once: its ``psi=`` name, tuning fields and compiled-kernel code.

    Parameters
    ----------
    cls : type, optional
        The :class:`~statsmodels.robust.norms.RobustNorm` subclass; omitted, ``register``
        returns a class decorator.
    name : str, optional
        The lower-case name :func:`as_norm` accepts (its default-tuned instance); None:
        no name (only instances are accepted).
    tuning : tuple of str
        Constructor parameters that define an instance (checkpoints, ``repr``).
    code : int, optional
        The :func:`robustid.robust._kernels.psi_weight_kernel` code of a norm of
        :mod:`robustid.robust.psi`; its parameters come from the instance's ``_kernel_params()``.
    spec : callable, optional
        ``norm -> KernelSpec`` instead of ``code`` (e.g. statsmodels' ``HuberT`` as
        :class:`Huber`).
    aliases : mapping of str to str
        Former names of ``name`` with a note each, accepted by :func:`psi_name` for one
        release with a FutureWarning that gives ``name`` and the note.

    Returns
    -------
    type
        ``cls`` (or the decorator).

    Raises
    ------
    TypeError
        ``cls`` is not a RobustNorm subclass, or has no ``_kernel_params`` for a ``code``.
    ValueError
        If the class name, ``name`` or an alias is registered already, both ``code`` and
        ``spec`` are given, or ``aliases`` without a ``name``.

    Examples
    --------
    >>> from robustid.robust.psi import NORMS, Huber, as_kernel_spec
    >>> NORMS["Huber"].tuning, as_kernel_spec(Huber(b=2.0))
    (('b',), (1, (2.0, 0.0, 0.0, 0.0)))
    """
    if cls is None:
        return lambda c: register(
            c, name=name, tuning=tuning, code=code, spec=spec, aliases=aliases
        )
    if not (isinstance(cls, type) and issubclass(cls, RobustNorm)):
        raise TypeError(f"register: cls must be a RobustNorm subclass, got {cls!r}")
    if code is not None and spec is not None:
        raise ValueError("register: give code or spec, not both")
    if code is not None and not hasattr(cls, "_kernel_params"):
        raise TypeError(f"register: {cls.__name__} has a kernel code but no _kernel_params()")
    if aliases and name is None:
        raise ValueError("register: aliases need a name")
    name = None if name is None else name.lower()
    aliases = {a.lower(): note for a, note in aliases.items()}
    key = cls.__name__
    taken = [n for n in (name, *aliases) if n is not None and (n in _NAMES or n in _ALIASES)]
    if key in _REGISTRY or taken:
        raise ValueError(f"register: {key!r} / {[name, *aliases]!r} is registered already")
    if code is not None:
        spec = lambda norm: (code, norm._kernel_params())  # noqa: E731
    _REGISTRY[key] = NormEntry(cls, tuple(tuning), spec)
    if name is not None:
        _NAMES[name] = cls
    _ALIASES.update({a: (name, note) for a, note in aliases.items()})
    return cls


def psi_names() -> list[str]:
    """The ``psi=`` names, sorted (the least-squares ones and each registered ``name``;
    not the aliases kept for one release).

    Examples
    --------
    >>> from robustid.robust.psi import psi_names
    >>> psi_names()
    ['hampel_tanh', 'huber', 'identity', 'imq', 'ls', 'none', 'reject']
    """
    return sorted(_NAMES)


def _outside_robustid() -> int:
    """The ``stacklevel`` of the first caller outside the robustid package."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(root):
        frame, level = frame.f_back, level + 1
    return level


def psi_name(psi: str) -> str:
    """The ``psi=`` name ``psi`` stands for: lower-cased, a former alias replaced.

    Parameters
    ----------
    psi : str
        A name of :func:`psi_names` (any case) or an alias of :func:`register`.

    Returns
    -------
    str
        The name, in :func:`psi_names`.

    Raises
    ------
    ValueError
        For an unknown name.

    Warns
    -----
    FutureWarning
        For an alias (``"hampel"``: :class:`HampelTanh`, written ``"hampel_tanh"``, not
        statsmodels' three-part :class:`~statsmodels.robust.norms.Hampel`).

    Examples
    --------
    >>> from robustid.robust.psi import psi_name
    >>> psi_name("Hampel_Tanh")
    'hampel_tanh'
    """
    key = psi.lower()
    if key in _ALIASES:
        new, note = _ALIASES[key]
        warnings.warn(
            f"psi={psi!r} is {_NAMES[new].__name__}{note}; write psi={new!r} (the alias ends "
            f"in 0.3)",
            FutureWarning,
            stacklevel=_outside_robustid(),
        )
        return new
    if key not in _NAMES:
        raise ValueError(f"psi must be one of {psi_names()} or a RobustNorm, got {psi!r}")
    return key


def _entry(cls: type) -> NormEntry | None:
    """The registry entry of exactly ``cls`` (not of a subclass of a registered class)."""
    entry = _REGISTRY.get(cls.__name__)
    return entry if entry is not None and entry.cls is cls else None


def as_norm(psi) -> RobustNorm | None:
    """Resolve the ``psi`` argument used throughout robustid.

    Parameters
    ----------
    psi : None, str or RobustNorm instance
        ``None``, ``"ls"``, ``"none"``, ``"identity"``: least squares (returns None);
        ``"huber"``, ``"hampel_tanh"``, ``"reject"``, ``"imq"``: :class:`Huber`,
        :class:`HampelTanh`, :class:`HardRejection` with the thesis' tuning and
        :class:`IMQ` with ``c = 1.4`` (case-insensitive); any
        :class:`statsmodels.robust.norms.RobustNorm` instance is returned as is.

    Returns
    -------
    RobustNorm or None

    Raises
    ------
    TypeError
        For a RobustNorm class (pass an instance) or any other type.
    ValueError
        For an unknown name.

    Examples
    --------
    >>> from robustid.robust.psi import as_norm
    >>> as_norm("Huber")
    Huber(b=1.4)
    >>> as_norm("ls") is None
    True
    """
    if psi is None or isinstance(psi, RobustNorm):
        return psi
    if isinstance(psi, str):
        factory = _NAMES[psi_name(psi)]
        return None if factory is None else factory()
    if isinstance(psi, type) and issubclass(psi, RobustNorm):
        raise TypeError(f"psi must be a RobustNorm instance, not the class: pass {psi.__name__}()")
    raise TypeError(f"psi must be None, a name or a RobustNorm instance, got {type(psi).__name__}")


def as_kernel_spec(norm: RobustNorm | None) -> KernelSpec | None:
    """The ``(code, params)`` of ``norm`` for the compiled kernel, or None if it has none.

    The spec is the registered one (:func:`register`): codes 0 identity (None,
    ``LeastSquares``), 1 Huber (also ``HuberT(t)``), 2 HampelTanh, 3 hard rejection (also
    ``TrimmedMean(c)``), 4 IMQ.  Only the exact registered types are mapped (a subclass may
    change ψ); any other norm returns None and uses :func:`psi_weight`.

    Parameters
    ----------
    norm : RobustNorm or None

    Returns
    -------
    tuple (int, tuple of 4 floats) or None

    Examples
    --------
    >>> from statsmodels.robust.norms import HuberT
    >>> from robustid.robust.psi import as_kernel_spec
    >>> as_kernel_spec(HuberT(t=1.345))
    (1, (1.345, 0.0, 0.0, 0.0))
    """
    if norm is None:
        return _IDENTITY_SPEC
    entry = _entry(type(norm))
    return None if entry is None or entry.spec is None else entry.spec(norm)
