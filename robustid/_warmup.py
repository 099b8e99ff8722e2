"""Compile robustid's numba kernels ahead of their first use (run at build time).

``pip install .`` runs :func:`warm_up` on the built copy of the package (``setup.py``), so
numba writes its cache next to the sources that the wheel then installs: the first
:func:`robustid.identify` of a new installation loads the kernels instead of compiling
them for half a minute. numba checks a cached kernel against the content of its source
file and the machine it was compiled for, so a cache that does not fit (another
processor, another numba) is simply compiled again on first use.
"""

from __future__ import annotations

import warnings

__all__ = ["warm_up"]


def warm_up() -> None:
    """Run the calls a first session makes: ``identify`` of a record with outliers
    (the robust start, the robust PLID pass, the screens, the likelihood refinement), the
    model's validation and ``RobustPLID.batch_filter`` of the thesis plant (its fast path,
    :data:`robustid.online._plid_kernel.FAST_SIZES`). ``setup.py`` calls it; it takes about half
    a minute when nothing is cached yet."""
    from .data.simulation import simulate, thesis_plant
    from .identification import identify
    from .online.plid import RobustPLID

    data = simulate(thesis_plant(), 600, epsilon=0.05, magnitude=1000.0, random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = identify(data.u, data.z, 3, random_state=0)
        model.compare(data.u, data.y)
        RobustPLID(3, psi="hampel_tanh").batch_filter(data.z, us=data.u)
