"""``batch_filter`` with filterpy's keywords (:meth:`filterpy.kalman.KalmanFilter.batch_filter`)."""

import inspect
import warnings

import numpy as np
import pytest
from filterpy.common import Saver
from filterpy.kalman import KalmanFilter
from statsmodels.robust.norms import AndrewWave

from robustid import PLID, RLS, KalmanParameterEstimator, RobustKalmanFilter, RobustPLID
from robustid.data.simulation import simulate, thesis_plant

FILTERPY_KEYWORDS = ["zs", "Fs", "Qs", "Hs", "Rs", "Bs", "us", "update_first", "saver"]

ESTIMATORS = {
    "robust-plid-compiled": lambda: RobustPLID(3, psi="hampel_tanh", P0=100.0),
    "robust-plid-loop": lambda: RobustPLID(3, psi=AndrewWave(), P0=100.0),  # no kernel
    "plid": lambda: PLID(3, P0=100.0),
    "rls-compiled": lambda: RLS(3, psi="huber"),
    "kalman": lambda: KalmanParameterEstimator(3, Q_theta=1e-6, R=0.05),
}


@pytest.fixture(scope="module")
def data():
    return simulate(thesis_plant(), 300, epsilon=0.05, random_state=3)


def _loop(f, zs, us, update_first):
    """filterpy's two loops, spelled out with ``update`` / ``predict``."""
    out = [[], [], [], []]
    for z, u in zip(zs, us, strict=True):
        if not update_first:
            f.predict(u)
            out[2].append(f.x.copy()), out[3].append(f.P.copy())
        f.update(z)
        out[0].append(f.x.copy()), out[1].append(f.P.copy())
        if update_first:
            f.predict(u)
            out[2].append(f.x.copy()), out[3].append(f.P.copy())
    return [np.array(a) for a in out]


def test_signature_is_filterpys():
    for cls in (RobustPLID, PLID, RLS, KalmanParameterEstimator):
        assert list(inspect.signature(cls.batch_filter).parameters)[1:] == FILTERPY_KEYWORDS
    # the robust Kalman filter is a filterpy drop-in: its batch_filter is filterpy's own
    assert RobustKalmanFilter.batch_filter is KalmanFilter.batch_filter


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_keywords_equal_the_positional_call_bit_for_bit(name, data):
    make = ESTIMATORS[name]
    f_kw, f_first, f_old = make(), make(), make()
    out_kw = f_kw.batch_filter(data.z, us=data.u)
    out_first = f_first.batch_filter(data.z, us=data.u, update_first=True, saver=None)
    with pytest.warns(FutureWarning, match="us="):
        out_old = f_old.batch_filter(data.z, data.u)
    for a, b, c in zip(out_kw, out_first, out_old, strict=True):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    assert np.array_equal(f_kw.x, f_old.x) and np.array_equal(f_kw.P, f_old.P)


@pytest.mark.parametrize("name", ["robust-plid-loop", "kalman"])
def test_update_first_is_the_update_then_predict_loop(name, data):
    """The Python path is ``update(z[k])`` then ``predict(u[k])`` exactly (the compiled
    kernels against it: tests/test_kernels.py, tests/test_rls_kernel.py)."""
    got = ESTIMATORS[name]().batch_filter(data.z, us=data.u, update_first=True)
    want = _loop(ESTIMATORS[name](), data.z, data.u, update_first=True)
    for a, b in zip(got, want, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_predict_first_is_filterpys_order(name, data):
    """``update_first=False`` is ``predict(u[k])`` then ``update(z[k])``, which equals the
    default order on the sequences shifted by one sample: a missing measurement first."""
    make = ESTIMATORS[name]
    got = make().batch_filter(data.z, us=data.u, update_first=False)
    for a, b in zip(got, _loop(make(), data.z, data.u, update_first=False), strict=True):
        assert np.array_equal(a, b)
    zs = np.concatenate([[np.nan], data.z])
    us = np.concatenate([data.u, [0.0]])
    means, covs, means_p, covs_p = _loop(make(), zs, us, update_first=True)
    for a, b in zip(got, (means[1:], covs[1:], means_p[:-1], covs_p[:-1]), strict=True):
        assert np.array_equal(a, b)


def test_saver_by_keyword_saves_every_step(data):
    f = RobustPLID(3, psi="huber")
    saver = Saver(f)
    f.batch_filter(data.z[:50], us=data.u[:50], saver=saver)
    assert len(saver.x) == 50


@pytest.mark.parametrize("name", ["Qs", "Hs", "Rs", "Bs"])
def test_per_step_matrices_are_refused_by_name(name, data):
    with pytest.raises(TypeError, match=f"does not take {name}"):
        RobustPLID(3).batch_filter(data.z, us=data.u, **{name: [np.eye(1)] * data.z.size})


def test_bad_filterpy_arguments(data):
    f = RobustPLID(3)
    Fs = [np.eye(f.dim_x)] * data.z.size  # filterpy's Fs: (N, dim_x, dim_x), never inputs
    with pytest.raises(TypeError, match="does not take Fs"):
        f.batch_filter(data.z, Fs)
    with pytest.raises(TypeError, match="does not take Fs"):
        f.batch_filter(data.z, data.u, us=data.u)  # inputs twice
    with pytest.raises(TypeError, match="needs the inputs"):
        f.batch_filter(data.z)
    with pytest.raises(TypeError, match="saver= by keyword"), warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        f.batch_filter(data.z, data.u, Saver(f))  # 0.1's positional saver is now Qs
    with pytest.raises(ValueError, match="update_first=False.*feedthrough"):
        RobustPLID(3, delay=0).batch_filter(data.z, us=data.u, update_first=False)
    assert np.array_equal(f.x, RobustPLID(3).x) and np.array_equal(f.P, RobustPLID(3).P)
