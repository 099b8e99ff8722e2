"""The model: its structure and algebra, and the identified model users keep.

* :mod:`.esr` — :class:`~robustid.model.esr.Structure` (orders, delays, offset), the
  extended-state representation, θ ↔ (a, b, c) ↔ ``control.TransferFunction``;
* :mod:`.results` — :class:`~robustid.model.results.Model`, the identified model
  (statistics, simulate / predict / compare, JSON);
* :mod:`._identifiability` — the directions of θ a thin input leaves unidentified.
"""
