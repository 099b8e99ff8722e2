"""Fuzz: garbage into the public API raises ValueError/TypeError (or works), never NaN state."""

import warnings

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import robustid
from robustid import (
    LMS,
    LTS,
    PLID,
    RLS,
    KalmanParameterEstimator,
    RobustKalmanFilter,
    RobustPLID,
    arx_regressors,
    screen_outliers,
)
from robustid.robust.offline import fit_robust

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
ABSURD = [np.nan, np.inf, -np.inf, 1e300, -1e300, 1e-300, 0.0, -0.0]

scalars = st.one_of(
    st.none(),
    st.text(max_size=3),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(ABSURD),
    st.complex_numbers(),
    st.just(object()),
    st.just({}),
    st.just({"a": 1}),
)
garbage = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=12),
    st.builds(
        lambda shape, v: np.full(shape, v),
        st.sampled_from([(0,), (3,), (2, 2), (1, 5), (3, 1, 1)]),
        st.sampled_from(ABSURD + [1.0]),
    ),
)


def _finite_state(f):
    assert np.isfinite(np.asarray(f.x, dtype=float)).all()
    assert np.isfinite(np.asarray(f.P, dtype=float)).all()


def _call(fn, *args, **kwargs):
    """Call ``fn``: success, or a ValueError/TypeError naming what was wrong."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return fn(*args, **kwargs)
        except (ValueError, TypeError) as err:
            assert str(err)
            return err


CONSTRUCTOR_ARGS = {
    RobustPLID: ["order", "psi", "R", "Q", "Q_theta", "R_u", "x0", "P0", "dt", "fading"],
    PLID: ["order", "R", "Q", "x0", "P0", "stochastic", "max_rejections"],
    RLS: ["order", "forgetting", "P0", "theta0", "psi", "dt", "scale"],
    KalmanParameterEstimator: ["order", "Q_theta", "R", "P0", "theta0", "dt"],
    RobustKalmanFilter: ["dim_x", "dim_z", "dim_u", "psi"],
}
DEFAULTS = {RobustKalmanFilter: {"dim_x": 2, "dim_z": 1}}


@FUZZ
@given(
    cls=st.sampled_from(list(CONSTRUCTOR_ARGS)),
    data=st.data(),
    value=garbage,
)
def test_constructors_reject_garbage_cleanly(cls, data, value):
    name = data.draw(st.sampled_from(CONSTRUCTOR_ARGS[cls]))
    kwargs = {**DEFAULTS.get(cls, {"order": 2}), name: value}
    out = _call(cls, **kwargs)
    if isinstance(out, Exception):
        return
    _finite_state(out)


ONLINE = [
    lambda: RobustPLID(2, psi="hampel_tanh", R=0.1),
    lambda: RobustPLID(2, psi="huber", R=0.1, stochastic=False),
    lambda: PLID(1),
    lambda: RLS(2, psi="huber"),
    lambda: KalmanParameterEstimator(2),
]


@FUZZ
@given(make=st.sampled_from(ONLINE), steps=st.lists(st.tuples(garbage, garbage), max_size=12))
def test_update_predict_take_garbage_and_keep_a_finite_state(make, steps):
    f = make()
    for z, u in steps:
        _call(f.update, z)
        _call(f.predict, u)
        _finite_state(f)


@FUZZ
@given(make=st.sampled_from(ONLINE), zs=garbage, us=garbage, history=st.booleans())
def test_sequence_methods_take_garbage(make, zs, us, history):
    f = make()
    _call(f.batch_filter, zs, us=us)
    _finite_state(f)
    if isinstance(f, RobustPLID):
        _call(f.run, zs, us, history=history)
        _finite_state(f)
    _call(type(f).from_dict, zs)


@FUZZ
@given(
    z=garbage,
    R=garbage,
    H=st.one_of(st.none(), garbage),
    psi=st.sampled_from([None, "huber", "imq"]),
)
def test_robust_kalman_filter_update_takes_garbage(z, R, H, psi):
    kf = RobustKalmanFilter(dim_x=2, dim_z=1, psi=psi)
    _call(kf.update, z, R=R, H=H)
    _call(kf.get_update, z)
    assert np.isfinite(kf.x).all() and np.isfinite(kf.P).all()


OFFLINE = [
    lambda a, b: LTS(a, b).fit(n_starts=10, random_state=0),
    lambda a, b: LMS(a, b).fit(n_starts=10, random_state=0),
    lambda a, b: fit_robust(a, b, "huber"),
    lambda a, b: arx_regressors(a, b, 1),
    lambda a, b: screen_outliers(a, window=b),
]


@FUZZ
@given(fn=st.sampled_from(OFFLINE), a=garbage, b=garbage)
def test_offline_estimators_reject_garbage_cleanly(fn, a, b):
    _call(fn, a, b)


_U = np.sign(np.sin(0.21 * np.arange(200)))
_Y = np.convolve(_U, np.r_[0.0, 0.5 ** np.arange(29)])[:200] + 0.01 * np.cos(np.arange(200))


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    name=st.sampled_from(["identify", "initial_guess", "identify_many"]),
    u=garbage,
    y=garbage,
    order=garbage,
)
@example(name="identify", u=_U, y=_Y, order=1)  # valid data: the success branch is checked
@example(name="identify_many", u=_U, y=_Y, order=1)
def test_identify_entry_points_reject_garbage_cleanly(name, u, y, order):
    fn = getattr(robustid, name)
    if name == "identify_many":
        out = _call(fn, [u], [y], order, progress=False)
    else:
        out = _call(fn, u, y, order)
    if not isinstance(out, Exception):  # it worked: then the estimate is finite
        for result in out if name == "identify_many" else [out]:
            assert np.isfinite(result.params).all()
