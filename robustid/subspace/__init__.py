"""The state-space family (spec §10): a robust subspace start and the maximum-likelihood
refinement in innovations form, several inputs and outputs.

* :func:`identify_ss` — the entry point (:mod:`._identify`);
* :class:`StateSpaceModel` — the result (:mod:`._model`);
* :func:`n4sid` — the plain N4SID (:mod:`._n4sid`); :func:`robust_start`,
  :func:`refine_ss` — the two stages (:mod:`._fit`), whose internal forms take the
  structure whole (``SSStructure``, :mod:`._structure`).
"""

from ._fit import refine_ss, robust_start
from ._identify import identify_ss
from ._model import SSCompareResult, StateSpaceModel
from ._n4sid import n4sid

__all__ = ["SSCompareResult", "StateSpaceModel", "identify_ss", "n4sid", "refine_ss",
           "robust_start"]
