"""The model structure and its algebra.

* :mod:`.esr` — :class:`~robustid.model.esr.Structure` (orders, delays, offset), the
  extended-state representation, θ ↔ (a, b, c) ↔ ``control.TransferFunction``;
* :mod:`._identifiability` — the directions of θ a thin input leaves unidentified.
"""
