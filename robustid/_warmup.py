"""Compile robustid's numba kernels ahead of their use: at build time, or in the
background process of a first use.

``pip install .`` runs :func:`compile_kernels` on the built copy of the package
(``setup.py``), so numba writes its cache (and the marker of :mod:`robustid._first_use`)
next to the sources that the wheel then installs: the first :func:`robustid.identify` of a
new installation loads the kernels instead of compiling them. numba checks a cached
kernel against the content of its source file and the machine it was compiled for, so a
cache that does not fit (another processor, another numba) is compiled again, in the
background process that a first use starts (:func:`background`).
"""

from __future__ import annotations

import os
import warnings

from . import _first_use

__all__ = ["compile_kernels", "background"]


def _first_session() -> None:
    """``identify`` of a record with outliers (the robust start, the robust PLID pass, the
    screens, the likelihood refinement), the model's validation and the rank-revealing
    starts a structure search meets on a staircase input."""
    import numpy as np

    from .data.simulation import simulate, thesis_plant
    from .identification import identify
    from .robust.offline.lts import independent_fits

    data = simulate(thesis_plant(), 600, epsilon=0.05, magnitude=1000.0, random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = identify(data.u, data.z, 3, random_state=0)
        model.compare(data.u, data.y)
    rng = np.random.default_rng(0)
    independent_fits(rng.standard_normal((20, 3)), rng.standard_normal(20), 2, rng)


def _fast_path() -> None:
    """``RobustPLID.batch_filter`` of order 3, one input: the copy of the kernel with those
    sizes compiled in (:data:`robustid.online._plid_kernel.FAST_SIZES`)."""
    from .data.simulation import simulate, thesis_plant
    from .online.plid import RobustPLID

    data = simulate(thesis_plant(), 100, random_state=0)
    RobustPLID(3, psi="hampel_tanh").batch_filter(data.z, us=data.u)


def compile_kernels() -> None:
    """The kernels of :func:`_first_session`, then the marker that tells every process
    the compiled kernels are in the cache (:mod:`robustid._first_use`), then those of
    :func:`_fast_path` (a process that needs them before they are there compiles them
    itself), every kernel compiled at its first call. ``setup.py`` and the background
    process of a first use call it."""
    _first_use.STATE.compiled = True
    _first_session()
    marker = _first_use.STATE.paths()[0]
    partial = marker.with_suffix(f".{os.getpid()}")
    partial.write_text("compiled\n")
    os.replace(partial, marker)
    _fast_path()


def background(fd: int) -> None:
    """The background process of a first use: :func:`compile_kernels` while it holds the
    lock ``fd`` it inherited; on an error, the ``failed`` file with the error (processes
    that come later compile the kernels themselves, and meet the error)."""
    try:
        compile_kernels()
    except BaseException as exc:
        _first_use.STATE.paths()[2].write_text(f"{type(exc).__name__}: {exc}\n")
        raise
    finally:
        os.close(fd)
