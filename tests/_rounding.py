"""Compare a compiled path with its Python reference up to what rounding alone explains."""

import numpy as np

ULP = 1.0 + 2**-52


def assert_within_rounding(got, reference, nudges, tol=1e-12, factor=10.0):
    """``got`` within ``tol`` of the reference (relative to its largest entry, at least 1),
    or, where the recursion itself amplifies rounding (slow poles, outliers, least squares
    on gross errors), within ``factor`` times the reference's own change when one input is
    moved by one ulp.

    ``reference(*c)`` returns the reference's arrays for inputs scaled by the factors
    ``c``; ``reference(1, …, 1)`` is the comparison, each tuple of ``nudges`` one nudged
    run. NaN entries (e.g. a missing last sample) must be NaN in both.
    """
    expected = reference(*(1.0,) * len(nudges[0]))
    nudged = [reference(*c) for c in nudges]
    for a, b, *c in zip(got, expected, *nudged, strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        assert a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b))
        a, b, c = np.nan_to_num(a), np.nan_to_num(b), [np.nan_to_num(ci) for ci in c]
        spread = max(np.abs(ci - b).max(initial=0.0) for ci in c)
        bound = max(tol * max(1.0, np.abs(b).max(initial=0.0)), factor * spread)
        assert np.abs(a - b).max(initial=0.0) <= bound
