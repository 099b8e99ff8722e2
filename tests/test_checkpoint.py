"""Checkpoints: pickle and to_dict → JSON → from_dict continue bit-identically."""

import json
import pickle
import warnings

import numpy as np
import pytest
from statsmodels.robust import norms as sm_norms

from robustid import PLID, RLS, KalmanParameterEstimator, RobustKalmanFilter, RobustPLID
from robustid.data.simulation import simulate, thesis_plant
from robustid.online.checkpoint import norm_from_dict, norm_to_dict
from robustid.robust.psi import HampelTanh, HardRejection, Huber, psi_weight

DATA = simulate(thesis_plant(), 400, epsilon=0.1, magnitude=100.0, random_state=0)
Z, U = DATA.z.copy(), DATA.u
Z[[30, 250]] = np.nan

ESTIMATORS = {
    "robust_plid_python": lambda: RobustPLID(3, psi=sm_norms.TukeyBiweight(), R=0.02, Q=0.02),
    "robust_plid_kernel": lambda: RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02, fading=0.999),
    "plid": lambda: PLID(3, R=0.02, Q=0.02, R_u=0.01, max_rejections=None),
    "rls": lambda: RLS(3, psi="huber", forgetting=0.99, scale=0.2),
    "kpe": lambda: KalmanParameterEstimator(3, Q_theta=1e-6, R=0.1),
}


def _json_round_trip(f):
    text = json.dumps(f.to_dict(), allow_nan=False)  # strict JSON
    return type(f).from_dict(json.loads(text))


def _run(f, zs, us):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        f.batch_filter(zs, us=us)


def _state(f):
    return {a: getattr(f, a) for a in ("x", "P", "n_missing")} | {"theta": f.theta}


@pytest.mark.parametrize("name", ESTIMATORS)
def test_restored_estimator_continues_bit_identically(name):
    f = ESTIMATORS[name]()
    _run(f, Z[:200], U[:200])
    copies = [pickle.loads(pickle.dumps(f)), _json_round_trip(f)]
    for g in [f, *copies]:
        _run(g, Z[200:], U[200:])
    for g in copies:
        for key, value in _state(f).items():
            np.testing.assert_array_equal(_state(g)[key], value, err_msg=key)
        assert type(g) is type(f)


def test_divergence_events_and_counters_survive_a_checkpoint():
    f = RobustPLID(1, psi="reject", R=0.01, P0=10.0, max_rejections=5)
    rng = np.random.default_rng(0)
    u = rng.standard_normal(60)
    z = np.r_[rng.standard_normal(30), 1e3 + rng.standard_normal(30)]
    _run(f, z, u)
    assert f.divergence_events and f.divergence_events[0][1] == "rejecting"
    g = _json_round_trip(f)
    assert g.divergence_events == f.divergence_events
    assert (g.n_resets, g.n_samples, g._n_rejected) == (f.n_resets, f.n_samples, f._n_rejected)


def test_robust_kalman_filter_checkpoint_continues_bit_identically():
    kf = RobustKalmanFilter(dim_x=2, dim_z=1, dim_u=1, psi="huber")
    kf.F = np.array([[1.0, 1.0], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.B = np.array([[0.5], [1.0]])
    kf.Q *= 1e-3
    kf.alpha = 1.01
    zs = [1.0, 2.0, np.nan, 3.0, 500.0, 5.0, 6.0, 7.0]
    for z in zs[:4]:
        kf.predict(u=0.1)
        kf.update(z)
    copies = [pickle.loads(pickle.dumps(kf)), _json_round_trip(kf)]
    for g in [kf, *copies]:
        for z in zs[4:]:
            g.predict(u=0.1)
            g.update(z)
    for g in copies:
        np.testing.assert_array_equal(g.x, kf.x)
        np.testing.assert_array_equal(g.P, kf.P)
        assert g.log_likelihood == kf.log_likelihood and g.n_missing == kf.n_missing == 1


NORMS = [
    None,
    Huber(1.2),
    HampelTanh(3.0, 5.0),
    HardRejection(2.0),
    sm_norms.HuberT(t=1.5),
    sm_norms.Hampel(a=1.5, b=3.0, c=7.0),
    sm_norms.TukeyBiweight(c=4.0),
    sm_norms.TrimmedMean(c=2.5),
    sm_norms.LeastSquares(),
]


@pytest.mark.parametrize("norm", NORMS, ids=lambda n: type(n).__name__)
def test_norms_round_trip_through_json(norm):
    back = norm_from_dict(json.loads(json.dumps(norm_to_dict(norm))))
    assert type(back) is type(norm)
    for r in (-7.3, -1.1, 0.0, 0.4, 2.9, 1e6):
        assert psi_weight(back, r) == psi_weight(norm, r)


def test_unsupported_norm_and_bad_checkpoints_raise():
    class MyHuber(sm_norms.HuberT):
        pass

    with pytest.raises(TypeError, match="psi: cannot serialise"):
        RobustPLID(1, psi=MyHuber()).to_dict()
    with pytest.raises(TypeError, match="psi: cannot serialise"):
        norm_to_dict(sm_norms.AndrewWave())
    d = RobustPLID(1).to_dict()
    with pytest.raises(ValueError, match="not of PLID"):
        PLID.from_dict(d)
    with pytest.raises(ValueError, match="version"):
        RobustPLID.from_dict({**d, "version": 99})
    with pytest.raises(TypeError, match="d must be"):
        RobustPLID.from_dict("{}")
    bad = json.loads(json.dumps(d))
    bad["state"]["P"]["shape"] = [1, 9]
    bad["state"]["P"]["ndarray"] = [[0.0] * 9]
    with pytest.raises(ValueError, match="'P'"):
        RobustPLID.from_dict(bad)
    del bad["state"]["x"]
    with pytest.raises(ValueError, match="missing"):
        RobustPLID.from_dict(bad)
    with pytest.raises(ValueError, match="psi"):
        norm_from_dict({"name": "Nope"})


def test_checkpoint_is_plain_json_with_class_and_version():
    d = RLS(2).to_dict()  # the empty regressor holds NaN: written as strings
    text = json.dumps(d, allow_nan=False)
    assert '"nan"' in text
    assert d["class"] == "RLS" and d["version"] == 1 and d["format"] == "robustid.checkpoint"
    assert np.isnan(RLS.from_dict(json.loads(text))._y_past).all()


GENERAL = {
    "plid_miso_kernel": lambda: RobustPLID(
        2, dim_u=2, delay=(1, 3), offset=True, psi="hampel_tanh", R=0.02, Q=0.02
    ),
    "plid_miso_python": lambda: RobustPLID(
        2, dim_u=2, delay=(1, 3), offset=True, psi=sm_norms.TukeyBiweight(), R=0.02
    ),
    "rls_miso": lambda: RLS(2, dim_u=2, delay=(2, 1), psi="huber", scale=0.2),
    "kpe_delay": lambda: KalmanParameterEstimator(2, delay=3, R=0.1),
}


@pytest.mark.parametrize("name", GENERAL)
def test_general_model_checkpoint_carries_config_and_input_buffer(name):
    f = GENERAL[name]()
    m = f.structure.dim_u
    us = np.c_[U, np.cos(np.arange(U.size))][:, :m] if m > 1 else U
    _run(f, Z[:201], us[:201])  # stop inside the delay buffer's history
    copies = [pickle.loads(pickle.dumps(f)), _json_round_trip(f)]
    for g in copies:
        assert g.structure == f.structure and np.array_equal(g._u_buf, f._u_buf)
    for g in [f, *copies]:
        _run(g, Z[201:], us[201:])
    for g in copies:
        for key, value in _state(f).items():
            np.testing.assert_array_equal(_state(g)[key], value, err_msg=key)


def test_checkpoint_of_a_filter_built_with_the_hampel_alias_loads_as_hampel_tanh():
    with pytest.warns(FutureWarning, match="hampel_tanh"):
        f = RobustPLID(3, psi="hampel", R=0.02, Q=0.02)
    _run(f, Z[:200], U[:200])
    text = json.dumps(f.to_dict())
    assert '"hampel"' not in text  # the norm is stored by class and tuning, not by name
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)
        g = RobustPLID.from_dict(json.loads(text))
    assert type(g.norm) is HampelTanh and repr(g.norm) == repr(f.norm)
    ref = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
    _run(ref, Z[:200], U[:200])
    for h in (g, ref):
        _run(h, Z[200:], U[200:])
    np.testing.assert_array_equal(g.x, ref.x)


def test_checkpoint_without_the_general_model_entries_still_loads():
    f = RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02)
    _run(f, Z[:200], U[:200])
    d = json.loads(json.dumps(f.to_dict()))
    for key in ("dim_u", "delay", "offset"):
        del d["config"][key]
    del d["state"]["_u_buf"]
    g = RobustPLID.from_dict(d)
    for h in (f, g):
        _run(h, Z[200:], U[200:])
    np.testing.assert_array_equal(g.x, f.x)
