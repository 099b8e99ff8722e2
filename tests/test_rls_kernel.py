"""The compiled RLS.batch_filter against the Python update/predict loop (same results)."""

import warnings

import numpy as np
import pytest
from _helpers import python_loop
from _rounding import ULP, assert_within_rounding
from statsmodels.robust.norms import TukeyBiweight

from robustid import RLS
from robustid.data.simulation import simulate, thesis_plant

pytestmark = pytest.mark.slow  # compiles the numba kernels

STATE = ("x", "P", "K", "_y_past", "_u_past", "_z", "weight", "y")
COUNTS = ("n_missing", "n_rows", "n_skipped")


def _python_loop(rls, zs, us):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return python_loop(rls, zs, us).batch


def _started(options, c_P0=1.0):
    """RLS(3) with a started regressor and a pending update."""
    rls = RLS(3, P0=1e3 * c_P0, **options)
    rls.update(0.3)
    rls.predict(0.1)
    rls.update(0.2)
    return rls


OPTIONS = [
    {},
    {"psi": "huber"},
    {"psi": "hampel_tanh", "scale": 0.3},
    {"psi": "reject", "forgetting": 0.98},
]


@pytest.mark.parametrize("gross", [False, True])
@pytest.mark.parametrize("options", OPTIONS)
def test_compiled_batch_filter_equals_python_loop_up_to_rounding(options, gross):
    """The kernel (plain loops) and the Python path (BLAS) sum in different orders; least
    squares from P0 = 1e3, and more so through 20 % outliers of 1000, amplifies that."""
    eps = 0.2 if gross else 0.0
    data = simulate(thesis_plant(), 600, epsilon=eps, magnitude=1000.0, random_state=3)
    z = data.z.copy()
    z[::37] = np.nan  # missing samples
    if gross:
        z[100], z[300] = np.inf, 1e300  # missing; an overflowing least-squares row (skipped)
    fast = _started(options)
    got = [*fast.batch_filter(z, us=data.u), *(getattr(fast, name) for name in STATE)]
    slow = {}

    def reference(c_P0, c_z):  # the records, then the state left on the estimator
        slow[c_P0, c_z] = _started(options, c_P0)
        out = _python_loop(slow[c_P0, c_z], z * c_z, data.u)
        return [*out, *(getattr(slow[c_P0, c_z], name) for name in STATE)]

    assert_within_rounding(got, reference, [(ULP, 1.0), (1.0, ULP)])
    assert [getattr(fast, c) for c in COUNTS] == [getattr(slow[1.0, 1.0], c) for c in COUNTS]
    assert fast.n_missing >= 17 + gross  # the NaN (and the inf)
    assert fast.n_skipped >= (gross and "psi" not in options)  # LS cannot bound 1e300


def test_norm_without_kernel_uses_the_python_loop():
    data = simulate(thesis_plant(), 200, random_state=0)
    fast, slow = RLS(3, psi=TukeyBiweight()), RLS(3, psi=TukeyBiweight())
    got, want = fast.batch_filter(data.z, us=data.u), _python_loop(slow, data.z, data.u)
    np.testing.assert_array_equal(got[0], want[0])


def test_incomplete_regressor_is_a_full_weight_non_step_in_both_paths():
    fast, slow = RLS(3, psi="hampel_tanh"), RLS(3, psi="hampel_tanh")
    z, u = np.array([1.0, 2.0]), np.array([0.5, -0.5])
    fast.batch_filter(z, us=u)
    _python_loop(slow, z, u)
    assert fast.weight == slow.weight == 1.0
    assert fast.n_rows == slow.n_rows == 0
    np.testing.assert_array_equal(fast.x, slow.x)


@pytest.mark.parametrize("options", OPTIONS[:3])
def test_compiled_batch_filter_equals_python_loop_for_miso_with_delays(options):
    data = simulate(thesis_plant(), 300, epsilon=0.1, magnitude=100.0, random_state=4)
    z = data.z.copy()
    z[::41] = np.nan
    us = np.c_[data.u, np.sin(0.3 * np.arange(300))]
    make = lambda c: RLS(3, dim_u=2, delay=(1, 3), P0=1e3 * c, **options)  # noqa: E731
    fast = make(1.0)
    got = [*fast.batch_filter(z, us=us), *(getattr(fast, name) for name in STATE)]

    def reference(c_P0, c_z):
        slow = make(c_P0)
        return [*_python_loop(slow, z * c_z, us), *(getattr(slow, name) for name in STATE)]

    assert_within_rounding(got, reference, [(ULP, 1.0), (1.0, ULP)])
    chunked = make(1.0)  # chunks continue the delay buffer
    for k in range(0, 300, 70):
        chunked.batch_filter(z[k : k + 70], us=us[k : k + 70])
    np.testing.assert_allclose(chunked.x, fast.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(chunked._u_buf, fast._u_buf)
