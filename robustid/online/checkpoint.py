"""Checkpoints of the online estimators: ``to_dict()`` / ``from_dict()`` and pickle.

Every online estimator (:class:`~robustid.RobustPLID`, :class:`~robustid.PLID`,
:class:`~robustid.RLS`, :class:`~robustid.KalmanParameterEstimator`,
:class:`~robustid.RobustKalmanFilter`) derives from :class:`Checkpointable` and declares

* ``_checkpoint_config`` — constructor argument → attribute holding its value
  (a dotted path such as ``"kf.Q"`` reaches into a member object), and
* ``_checkpoint_state`` — the attributes that change while the estimator runs.

:meth:`Checkpointable.to_dict` writes both into a plain dict that ``json.dumps`` accepts
(strict JSON, ``allow_nan=False``): arrays become nested lists with their dtype and shape,
non-finite floats the strings ``"nan"``, ``"inf"``, ``"-inf"``, tuples
``{"tuple": [...]}``, and ψ functions their class name and tuning (:func:`norm_to_dict`).
Python floats survive ``json`` exactly (``repr`` is the shortest round-tripping string),
so :meth:`Checkpointable.from_dict` — constructor with the config, then the state —
restores an estimator that continues bit-identically to the uninterrupted one.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, ClassVar

import numpy as np
from statsmodels.robust import norms as sm_norms

from ..robust.psi import NORMS

__all__ = ["Checkpointable", "norm_to_dict", "norm_from_dict", "FORMAT", "VERSION"]

FORMAT = "robustid.checkpoint"
VERSION = 1


def norm_to_dict(norm) -> dict | None:
    """``{"name": class name, <tuning>: float, …}`` of a ψ (None stays None).

    Parameters
    ----------
    norm : RobustNorm or None
        A ψ of the registry :data:`robustid.robust.psi.NORMS` (robustid's and statsmodels'
        ``HuberT``, ``Hampel``, ``TukeyBiweight``, ``TrimmedMean``, ``LeastSquares``),
        written with its registered tuning fields (exact types: a subclass may change ψ).

    Raises
    ------
    TypeError
        For any other norm.

    Examples
    --------
    >>> from robustid.robust.psi import HampelTanh
    >>> norm_to_dict(HampelTanh(r=4.0, k=5.0))
    {'name': 'HampelTanh', 'r': 4.0, 'k': 5.0}
    """
    if norm is None:
        return None
    name = type(norm).__name__
    entry = NORMS.get(name)
    if entry is None or type(norm) is not entry.cls:
        raise TypeError(
            f"psi: cannot serialise a {type(norm).__module__}.{name}; checkpoints support "
            f"{sorted(NORMS)}"
        )
    return {"name": name, **{p: float(getattr(norm, p)) for p in entry.tuning}}


def norm_from_dict(d: dict | None):
    """The ψ written by :func:`norm_to_dict`.

    Examples
    --------
    >>> norm_from_dict({"name": "HuberT", "t": 1.345}).t
    1.345
    """
    if d is None:
        return None
    if not isinstance(d, dict) or d.get("name") not in NORMS:
        raise ValueError(f"psi: expected a dict with 'name' in {sorted(NORMS)}, got {d!r}")
    entry = NORMS[d["name"]]
    try:
        return entry.cls(**{p: d[p] for p in entry.tuning})
    except KeyError as err:
        raise ValueError(f"psi: {d['name']} needs the parameter {err}") from None


def _float(v: float):
    return float(v) if math.isfinite(v) else repr(float(v))


def _encode(v):
    if v is None or isinstance(v, bool | str):
        return v
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, numbers.Integral):
        return int(v)
    if isinstance(v, numbers.Real):
        return _float(v)
    if isinstance(v, np.ndarray):
        data = v.tolist() if v.dtype != float else np.vectorize(_float, otypes=[object])(v)
        data = data.tolist() if isinstance(data, np.ndarray) else data
        return {"ndarray": data, "dtype": v.dtype.str, "shape": list(v.shape)}
    if isinstance(v, tuple):
        return {"tuple": [_encode(x) for x in v]}
    if isinstance(v, list):
        return [_encode(x) for x in v]
    if isinstance(v, sm_norms.RobustNorm):
        return {"psi": norm_to_dict(v)}
    raise TypeError(f"cannot serialise a {type(v).__name__} in a checkpoint")


def _decode(v):
    if isinstance(v, str):
        return float(v) if v in ("nan", "inf", "-inf") else v
    if isinstance(v, list):
        return [_decode(x) for x in v]
    if not isinstance(v, dict):
        return v
    if "ndarray" in v:
        arr = np.array(v["ndarray"], dtype=np.dtype(v["dtype"]))
        return arr.reshape(v["shape"])
    if "tuple" in v:
        return tuple(_decode(x) for x in v["tuple"])
    if "psi" in v:
        return norm_from_dict(v["psi"])
    raise ValueError(f"unknown checkpoint entry {v!r}")


def _get(obj, path: str):
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _set(obj, path: str, value) -> None:
    *head, last = path.split(".")
    for name in head:
        obj = getattr(obj, name)
    current = getattr(obj, last, None)
    if isinstance(current, np.ndarray) and (
        not isinstance(value, np.ndarray) or value.shape != current.shape
    ):
        raise ValueError(
            f"checkpoint state {path!r}: expected an array of shape {current.shape}, "
            f"got {np.shape(value)}"
        )
    setattr(obj, last, value)


class Checkpointable:
    """Mixin: ``to_dict()`` / ``from_dict(d)`` from declared config and state attributes.

    Examples
    --------
    >>> import json
    >>> from robustid import RobustPLID
    >>> f = RobustPLID(1, psi="huber")
    >>> f.update(1.0); f.predict(0.5)
    >>> g = RobustPLID.from_dict(json.loads(json.dumps(f.to_dict())))
    >>> bool((g.x == f.x).all() and (g.P == f.P).all())
    True
    """

    _checkpoint_config: ClassVar[dict[str, str]] = {}
    _checkpoint_state: ClassVar[tuple[str, ...]] = ()
    #: config or state entries added after version 1; a checkpoint without them gets
    #: the constructor's defaults (e.g. one input, delay 1, no offset)
    _checkpoint_optional: ClassVar[tuple[str, ...]] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable checkpoint: format, version, class, config and state."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "class": type(self).__name__,
            "config": {k: _encode(_get(self, a)) for k, a in self._checkpoint_config.items()},
            "state": {a: _encode(_get(self, a)) for a in self._checkpoint_state},
        }

    @classmethod
    def from_dict(cls, d: dict):
        """Rebuild an estimator from :meth:`to_dict`'s output (after a JSON round trip too).

        Raises
        ------
        TypeError
            ``d`` is not a dict.
        ValueError
            Wrong format, version or class, or missing / mis-shaped entries.
        """
        if not isinstance(d, dict):
            raise TypeError(f"d must be a checkpoint dict, got {type(d).__name__}")
        if d.get("format") != FORMAT or d.get("version") != VERSION:
            raise ValueError(
                f"d must be a {FORMAT!r} checkpoint of version {VERSION}, got format "
                f"{d.get('format')!r}, version {d.get('version')!r}"
            )
        if d.get("class") != cls.__name__:
            raise ValueError(f"d is a checkpoint of {d.get('class')!r}, not of {cls.__name__}")
        config, state = d.get("config"), d.get("state")
        if not isinstance(config, dict) or not isinstance(state, dict):
            raise ValueError("d must hold 'config' and 'state' dicts")
        optional = set(cls._checkpoint_optional)
        missing = [a for a in cls._checkpoint_state if a not in state and a not in optional]
        required = set(cls._checkpoint_config) - optional
        if missing or not required <= set(config) <= set(cls._checkpoint_config):
            raise ValueError(f"d: incomplete checkpoint of {cls.__name__} (missing {missing})")
        obj = cls(**{k: _decode(v) for k, v in config.items()})
        for a in cls._checkpoint_state:
            if a in state:
                _set(obj, a, _decode(state[a]))
        return obj
