"""Robust statistics: the ψ family, robust regression and the robust scales.

* :mod:`.psi` — the influence functions ψ (a registry: a norm declares its kernel code
  and tuning once);
* :mod:`._kernels` — the compiled ψ weights shared by the online recursions;
* :mod:`._scale` — the robust scale (MAD) and the σ cutoffs, each defined once;
* :mod:`._tanh_constants` — the constants of the hyperbolic-tangent ψ;
* :mod:`.offline` — LTS / LMS / MM regression, the outlier screens and the robust
  offline start of the pipeline.
"""
