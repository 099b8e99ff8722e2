"""A whole :class:`~robustid.model.esr.Structure` in place of the order (issue 26, part 3).

Every public entry point that takes ``order`` and ``delay=`` / ``offset=`` / ``dim_u=``
also takes the structure whole; the two spellings give the same result, and a keyword
that disagrees with the structure is a ValueError naming it.
"""

from __future__ import annotations

import numpy as np
import pytest

from robustid import PLID, RLS, KalmanParameterEstimator, RobustPLID, identify
from robustid.data.simulation import simulate, thesis_plant
from robustid.model import esr
from robustid.model.esr import Structure, as_structure
from robustid.robust.offline import arx_regressors, initial_guess
from robustid.robust.offline.arx import check_excitation, excitation_ranks, unidentified_count


@pytest.fixture(scope="module")
def record():
    """A third-order plant with a delay of 2, an operating point and 5 % outliers."""
    st = Structure(3, delay=2, offset=True)
    rng = np.random.default_rng(7)
    u = np.sign(rng.normal(size=800))
    theta = st.public(st.theta_esr([-1.8, 1.3, -0.4], [1.0, 0.5, 0.25], 0.3))
    from robustid import validation

    y = validation.simulate(st, theta, u) + 0.05 * rng.normal(size=u.size)
    y[rng.choice(u.size, 40, replace=False)] += 30.0
    return st, u, y


def test_as_structure_keeps_the_given_structure_and_its_defaults():
    s = Structure(2, dim_u=2, delay=[1, 3], offset=True)
    defaults = {"dim_u": 1, "delay": 1, "offset": False}
    assert as_structure(s, 1, 1, False, defaults=defaults) is s
    assert as_structure(s, 2, [1, 3], True, defaults=defaults) is s  # given and agreeing
    assert as_structure(2, 2, [1, 3], True, defaults=defaults) == s
    for name, kwargs in (("dim_u", dict(dim_u=3)), ("delay", dict(delay=[3, 1])),
                         ("offset", dict(offset=True))):
        base = dict(dim_u=1, delay=1, offset=False) | kwargs
        with pytest.raises(ValueError, match=f"^{name}=.*disagrees with the structure"):
            as_structure(Structure(2), base["dim_u"], base["delay"], base["offset"],
                         defaults=defaults)


def test_identify_takes_the_structure_whole(record):
    st, u, y = record
    parts = identify(u, y, 3, delay=2, offset=True, random_state=0)
    whole = identify(u, y, st, random_state=0)
    assert whole.structure == parts.structure == st
    np.testing.assert_array_equal(whole.params, parts.params)
    np.testing.assert_array_equal(whole.outliers, parts.outliers)
    # identify's default offset=True is not a disagreement: the structure's (False) holds
    assert identify(u, y, Structure(3, delay=2), random_state=0).structure.offset is False
    with pytest.raises(ValueError, match="delay=3 disagrees"):
        identify(u, y, st, delay=3)
    with pytest.raises(ValueError, match="offset=False disagrees"):
        identify(u, y, Structure(3, delay=2, offset=True), offset=False, delay=[2])
    with pytest.raises(ValueError, match="dim_u=2 inputs, u has 1"):
        identify(u, y, Structure(3, dim_u=2))


def test_initial_guess_and_arx_regressors_take_the_structure_whole(record):
    st, u, y = record
    parts = initial_guess(u, y, 3, delay=2, offset=True, random_state=0)
    whole = initial_guess(u, y, st, random_state=0)
    assert whole.structure == st
    np.testing.assert_array_equal(whole.x0, parts.x0)
    np.testing.assert_array_equal(whole.P0, parts.P0)
    with pytest.raises(ValueError, match="offset=True disagrees"):
        initial_guess(u, y, Structure(3, delay=2), offset=True)
    with pytest.raises(ValueError, match="dim_u=1 disagrees"):
        initial_guess(u, y, Structure(3, dim_u=2))
    for a, b in zip(arx_regressors(u, y, 3, delay=2, intercept=True),
                    arx_regressors(u, y, st), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match=r"delay=\(1,\) disagrees"):
        arx_regressors(u, y, st, delay=(1,))


def test_excitation_checks_take_the_structure_whole():
    t = np.arange(300)
    u = np.sin(0.2 * t) + np.sin(0.7 * t)  # 2 lines: rank 4 (+1 with an offset)
    st = Structure(4, offset=True)
    assert excitation_ranks(u, st).tolist() == excitation_ranks(u, 4, offset=True).tolist() == [5]
    assert unidentified_count(u, st) == unidentified_count(u, 4, offset=True) == 4
    with pytest.warns(UserWarning, match="not persistently exciting"):
        assert check_excitation(u, st) == 4
    with pytest.raises(ValueError, match="offset=True disagrees"):
        unidentified_count(u, Structure(4), offset=True)


def _run(filt, u, z):
    for uk, zk in zip(u, z, strict=True):
        filt.update(zk)
        filt.predict(uk)
    return filt.theta


@pytest.mark.parametrize("cls, kwargs", [
    (RobustPLID, dict(psi="huber", R=0.05, Q=0.01)),
    (PLID, dict(R=0.05)),
    (RLS, dict(forgetting=0.99)),
    (KalmanParameterEstimator, dict(R=0.05)),
])
def test_online_filters_take_the_structure_whole(cls, kwargs):
    data = simulate(thesis_plant(), 300, epsilon=0.05, random_state=3)
    offset = cls in (RobustPLID, PLID)
    u2 = np.column_stack([data.u, np.roll(data.u, 5)])
    st = Structure(3, dim_u=2, delay=[1, 2], offset=offset)
    parts = cls(3, dim_u=2, delay=[1, 2], **({"offset": True} if offset else {}), **kwargs)
    whole = cls(st, **kwargs)
    assert whole._structure == parts._structure == st
    np.testing.assert_array_equal(_run(whole, u2, data.z), _run(parts, u2, data.z))
    with pytest.raises(ValueError, match="delay=3 disagrees"):
        cls(st, delay=3, **kwargs)


def test_arx_filters_refuse_a_structure_with_an_offset():
    for cls in (RLS, KalmanParameterEstimator):
        with pytest.raises(ValueError, match="fits no offset"):
            cls(esr.Structure(2, offset=True))


def test_the_selected_structure_goes_to_identify_whole(record):
    from robustid import select_structure

    _, u, y = record
    sel = select_structure(u, y, orders=[2, 3], delays=[1, 2], random_state=0)
    assert sel.structure == Structure(sel.order, delay=sel.delay, offset=True)
    whole = identify(u, y, sel.structure, random_state=0)
    parts = identify(u, y, sel.order, delay=sel.delay, random_state=0)
    np.testing.assert_array_equal(whole.params, parts.params)
