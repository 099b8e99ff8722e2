"""The compiled RobustPLID recursion against the Python reference path (update/predict).

Every call of the kernel uses the same argument types, so it is compiled (or loaded from
numba's cache) once for the whole file.
"""

import tracemalloc
import warnings

import numpy as np
import pandas as pd
import pytest
from _helpers import python_loop
from _rounding import ULP, assert_within_rounding
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from statsmodels.robust.norms import HuberT, TukeyBiweight

from robustid import RobustPLID, esr, identify
from robustid.data.simulation import simulate
from robustid.robust.psi import as_kernel_spec

pytestmark = pytest.mark.slow  # compiles the numba kernels

# stable plants of orders 1..4 and 6 (poles inside the unit circle)
POLES = {1: [0.7], 2: [0.8, -0.5], 3: [0.7, 0.5, -0.4], 4: [0.7, -0.6, 0.4, 0.3]}
POLES[6] = [*POLES[4], -0.2, 0.5]
STATE = ("x", "P", "F", "K", "y", "S", "x_prior", "P_prior", "x_post", "P_post", "_PHt")
SCALARS = ("weight", "scale", "z_clean", "log_likelihood", "mahalanobis", "_nu_clean", "_z_last")
COUNTS = ("n_missing", "n_resets", "n_samples", "_n_rejected", "divergence_events", "_pending")


def _data(order, n_samples, seed, outliers=True):
    """Simulated record with outliers (robust ψ only) and a few missing samples."""
    a = np.poly(POLES[order])[1:]
    plant = esr.tf_from_ab(a, np.linspace(1.0, 0.5, order))
    eps = 0.1 if outliers else 0.0
    d = simulate(plant, n_samples, epsilon=eps, magnitude=200.0, random_state=seed)
    z = d.z.copy()
    z[np.random.default_rng(seed).choice(n_samples, 4, replace=False)] = np.nan
    return z, d.u


def _reference(f, zs, us):
    """The per-sample Python path, recording what batch_filter and run return."""
    ref = python_loop(f, zs, us, history=True)
    return list(ref.batch), ref.history


def _close(actual, expected, tol=1e-12):
    """Agreement to ``tol`` relative to the largest entry (at least 1)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=tol * scale)


def _same_state(f, g):
    for name in STATE + SCALARS:
        _close(getattr(f, name), getattr(g, name))
    for name in COUNTS:
        assert getattr(f, name) == getattr(g, name), name
    assert np.shape(f.x) == np.shape(g.x) and np.shape(f.K) == np.shape(g.K)


def _correlated(m):
    """A symmetric positive definite (m, m) matrix with correlations 0.3."""
    return 0.7 * np.eye(m) + 0.3 * np.ones((m, m))


def _pair(order, **kwargs):
    return tuple(RobustPLID(order, R=0.05, Q=0.02, P0=10.0, **kwargs) for _ in range(2))


def _assert_matches_reference(got, make, zs, us):
    """Kernel output within 1e-12 of the reference path, or within 10x of the reference's
    own sensitivity to one ulp in ``P0`` (a rounding error at the start) or in ``R`` (a
    rounding error in every step, like the kernel's); ``make(c_P0, c_R)`` builds the
    filter with ``P0`` and ``R`` scaled by the factors."""
    run = lambda c_P0, c_R: _reference(make(c_P0, c_R), zs, us)[0]  # noqa: E731
    assert_within_rounding(got, run, [(ULP, 1.0), (1.0, ULP)])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    order=st.integers(1, 4),
    psi=st.sampled_from([None, "huber", "hampel_tanh", "reject", "imq"]),
    stochastic=st.booleans(),
    correction=st.booleans(),
    extras=st.booleans(),
    seed=st.integers(0, 10**6),
)
def test_kernel_reproduces_reference_path(order, psi, stochastic, correction, extras, seed):
    opts = {"psi": psi, "stochastic": stochastic, "open_loop_correction": correction}
    opts["Q"] = 0.02
    if extras:  # and non-diagonal noise covariances
        opts.update(fading=0.995, R_u=0.01, Q=0.02 * _correlated(order))
        opts["Q_theta"] = 1e-5 * _correlated(2 * order)
    zs, us = _data(order, 120, seed, outliers=psi is not None)
    f = RobustPLID(order, R=0.05, P0=10.0, **opts)
    got = f.batch_filter(zs, us=us)
    _assert_matches_reference(
        got, lambda c, r: RobustPLID(order, R=0.05 * r, P0=10.0 * c, **opts), zs, us
    )
    assert f.n_missing == 4


@pytest.mark.parametrize("order", [1, 2, 3, 4, 6])  # one kernel per order
def test_kernel_matches_reference_to_1e12_on_well_conditioned_records(order):
    f, g = _pair(order, psi="hampel_tanh", R_u=0.01, fading=0.999)
    zs, us = _data(order, 150, order)
    got = f.batch_filter(zs, us=us)
    expected, _ = _reference(g, zs, us)
    for a, b in zip(got, expected, strict=True):
        _close(a, b)
    _same_state(f, g)


@pytest.mark.parametrize("seed", [1, 4])
def test_ill_conditioned_case_differs_no_more_than_rounding_does(seed):
    plant = esr.tf_from_ab(np.poly([0.9, 0.6, 0.5])[1:], [1.0, 0.75, 0.5])
    d = simulate(plant, 120, epsilon=0.1, magnitude=200.0, random_state=seed)
    opts = {"psi": "hampel_tanh", "stochastic": False, "Q": 0.02}
    got = RobustPLID(3, P0=100.0, R=0.05, **opts).batch_filter(d.z, us=d.u)
    _assert_matches_reference(
        got, lambda c, r: RobustPLID(3, P0=100.0 * c, R=0.05 * r, **opts), d.z, d.u
    )


@pytest.mark.parametrize("order", [1, 4])
def test_state_after_kernel_continues_like_the_python_loop(order):
    f, g = _pair(order, psi="hampel_tanh", fading=0.99)
    zs, us = _data(order, 150, order)
    f.update(1.0)  # a pending update is overwritten by the first sample, in both paths
    g.update(1.0)
    f.batch_filter(zs[:100], us=us[:100])
    _reference(g, zs[:100], us[:100])
    _same_state(f, g)
    for z, u in zip(zs[100:], us[100:], strict=True):
        for h in (f, g):
            h.update(z)
            h.predict(u)
    _same_state(f, g)
    f.update(zs[0])  # and back to the kernel from the posterior
    g.update(zs[0])
    f.run(zs[:20], us[:20], history=False)
    _reference(g, zs[:20], us[:20])
    _same_state(f, g)


@pytest.mark.parametrize("order", [1, 3])
def test_kernel_reproduces_reference_path_with_imq(order):
    """The IMQ ψ (kernel code 4) on a record with outliers, as the hypothesis test above."""
    zs, us = _data(order, 120, 11 + order)
    f = RobustPLID(order, psi="imq", R=0.05, Q=0.02, P0=10.0)
    assert as_kernel_spec(f.norm)[0] == 4
    got = f.batch_filter(zs, us=us)
    _assert_matches_reference(
        got, lambda c, r: RobustPLID(order, psi="imq", R=0.05 * r, Q=0.02, P0=10.0 * c), zs, us
    )


def test_a_non_symmetric_P_set_by_hand_is_symmetrised_as_in_the_reference():
    f, g = _pair(3, psi="huber")
    P = f.P.copy()
    P[0, 5] += 1.0  # e.g. a P set by hand, or edited in a checkpoint
    P[7, 2] -= 0.5
    f.P, g.P = P.copy(), P.copy()
    zs, us = _data(3, 100, 2)
    got = f.batch_filter(zs, us=us)
    expected, _ = _reference(g, zs, us)
    for a, b in zip(got, expected, strict=True):
        _close(a, b)
    _same_state(f, g)


def test_chunks_continue_a_rejection_run_and_the_guard_like_the_python_loop():
    zs, us = _data(2, 300, 7)
    zs[100:160] = 1000.0 * np.random.default_rng(7).standard_normal(60)  # a burst
    f, g = _pair(2, psi="reject", max_rejections=5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for k in range(0, 300, 37):  # chunks that split rejection runs and resets
            f.run(zs[k : k + 37], us[k : k + 37], history=False)
        _reference(g, zs, us)
    assert f.n_resets >= 2 and any(r == "rejecting" for _, r in f.divergence_events)
    _same_state(f, g)


def test_run_history_matches_reference_and_keeps_nothing_without_history():
    f, g = _pair(3, psi="reject", R_u=0.01)
    zs, us = _data(3, 200, 11)
    hist = f.run(zs, us)
    _, expected = _reference(g, zs, us)
    for name in ("theta", "weight", "scale", "innovation", "z_clean"):
        _close(getattr(hist, name), getattr(expected, name))
    _same_state(f, g)
    assert np.all(hist.weight[np.isnan(zs)] == 0.0)


def test_divergence_guard_resets_counts_and_warns_once_per_call():
    zs, us = _data(2, 60, 3, outliers=False)
    zs[[20, 40]] = 1e300  # least squares takes them in full: the state overflows
    f, g = _pair(2, psi=None)
    with pytest.warns(RuntimeWarning, match="diverged 2 time") as record:
        f.batch_filter(zs, us=us)
    assert len(record) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _reference(g, zs, us)
    assert f.n_resets == g.n_resets == 2
    _same_state(f, g)


def test_only_built_in_psi_and_no_saver_use_the_kernel(monkeypatch):
    calls = []
    real = RobustPLID._run_compiled
    monkeypatch.setattr(
        RobustPLID, "_run_compiled", lambda *a, **k: calls.append(1) or real(*a, **k)
    )
    zs, us = _data(1, 30, 5)
    RobustPLID(1, psi=HuberT(t=1.345)).batch_filter(zs, us=us)
    RobustPLID(1, psi="hampel_tanh").run(zs, us)
    assert len(calls) == 2
    RobustPLID(1, psi=TukeyBiweight()).batch_filter(zs, us=us)
    RobustPLID(1, psi=TukeyBiweight()).run(zs, us, history=False)

    class Saver:
        def save(self):
            calls.append(0)

    RobustPLID(1, psi="huber").batch_filter(zs, us=us, saver=Saver())
    assert calls == [1, 1] + [0] * zs.size


def test_empty_sequences_leave_the_filter_unchanged():
    f, g = _pair(2, psi="huber")
    means, covs, means_p, covs_p = f.batch_filter([], us=[])
    assert means.shape == (0, 6, 1) and covs_p.shape == (0, 6, 6)
    assert f.run([], [], history=True).theta.shape == (0, 4)
    _same_state(f, g)


def test_run_without_history_does_not_allocate_per_sample():
    f = RobustPLID(3, psi="hampel_tanh", R=0.05, Q=0.02)
    N = 50_000
    rng = np.random.default_rng(0)
    zs, us = rng.standard_normal(N), rng.standard_normal(N)
    f.run(zs[:10], us[:10], history=False)  # compiled / loaded before measuring
    tracemalloc.start()
    f.run(zs, us, history=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2 * N  # far below one float (8 bytes) per sample


# --- the general model (spec §8): several inputs, delays, an offset

MISO = {"dim_u": 2, "delay": (1, 3), "offset": True}


def _miso_data(n_samples, seed, outliers=True):
    """A 2-input plant with delays (1, 3) and an offset, from the difference equation,
    with noise, outliers (robust ψ only) and a few missing samples."""
    st = esr.Structure(2, **MISO)
    a, b, c = np.poly([0.8, -0.5])[1:], np.array([[1.0, 0.5], [0.3, -0.8]]), 0.4
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    ur = st.regressors(u)
    y = np.zeros(n_samples)
    for k in range(2, n_samples):
        y[k] = -a @ y[k - 2 : k][::-1] + np.einsum("ji,ij->", b, ur[k - 2 : k][::-1]) + c
    z = y + 0.1 * rng.standard_normal(n_samples)
    if outliers:
        z[rng.random(n_samples) < 0.1] += 200.0
    z[rng.choice(n_samples, 4, replace=False)] = np.nan
    return z, u


@pytest.mark.parametrize("psi", [None, "huber", "hampel_tanh", "reject"])
@pytest.mark.parametrize("stochastic", [True, False])
def test_kernel_reproduces_reference_path_for_miso_delays_and_offset(psi, stochastic):
    opts = {**MISO, "psi": psi, "stochastic": stochastic, "R_u": 0.01, "fading": 0.995}
    opts.update(Q=0.02 * _correlated(2), Q_theta=1e-5 * _correlated(7))
    zs, us = _miso_data(150, 3, outliers=psi is not None)
    f = RobustPLID(2, R=0.05, P0=10.0, **opts)
    got = f.batch_filter(zs, us=us)
    assert got[0].shape == (150, 9, 1) and f.n_missing == 4
    _assert_matches_reference(
        got, lambda c, r: RobustPLID(2, R=0.05 * r, P0=10.0 * c, **opts), zs, us
    )


@pytest.mark.parametrize("opts", [MISO, {"delay": 2}, {"offset": True}, {"dim_u": 3}])
def test_miso_chunks_equal_one_run_and_the_python_loop(opts):
    m = opts.get("dim_u", 1)
    zs, u2 = _miso_data(200, 5)
    us = np.c_[u2, u2[:, :1] ** 2][:, :m] if m > 1 else u2[:, 0]
    f, g, h = (RobustPLID(2, R=0.05, Q=0.02, P0=10.0, psi="hampel_tanh", R_u=0.01, **opts)
               for _ in range(3))  # fmt: skip
    f.run(zs, us, history=False)
    for k in range(0, 200, 37):  # chunks shorter and longer than the delay buffer
        g.run(zs[k : k + 37], us[k : k + 37], history=False)
    for k in range(0, 3):  # a few samples one at a time, then the rest in one go
        h.batch_filter(zs[k : k + 1], us=us[k : k + 1])
    h.batch_filter(zs[3:], us=us[3:])
    ref = RobustPLID(2, R=0.05, Q=0.02, P0=10.0, psi="hampel_tanh", R_u=0.01, **opts)
    _reference(ref, zs, us)
    for other in (g, h):
        np.testing.assert_array_equal(other.x, f.x)
        np.testing.assert_array_equal(other.P, f.P)
        np.testing.assert_array_equal(other._u_buf, f._u_buf)
    _same_state(f, ref)
    np.testing.assert_array_equal(f._u_buf, ref._u_buf)


def test_miso_run_history_is_in_public_order():
    zs, us = _miso_data(120, 8)
    f, g = (RobustPLID(2, R=0.05, Q=0.02, P0=10.0, psi="huber", **MISO) for _ in range(2))
    hist = f.run(zs, us)
    _, expected = _reference(g, zs, us)
    assert hist.theta.shape == (120, 7)
    _close(hist.theta, expected.theta)
    np.testing.assert_array_equal(hist.theta[-1], f.theta)  # θ rows of F are the identity
    assert f.structure.names() == ["a1", "a2", "b1_1", "b1_2", "b2_1", "b2_2", "c"]


def test_robustid_import_graph_has_no_cycle():
    import ast
    import pathlib

    import robustid

    root = pathlib.Path(robustid.__file__).parent
    names = {}
    for p in root.rglob("*.py"):
        parts = p.relative_to(root.parent).with_suffix("").parts
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    graph = {}
    for name, p in names.items():
        package = name if p.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                mod = node.module or ""
                if node.level:  # relative: from the package, one level up per extra dot
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                for alias in node.names:
                    full = f"{mod}.{alias.name}"
                    deps.add(full if full in names else mod)
            elif isinstance(node, ast.Import):
                deps.update(alias.name for alias in node.names)
        graph[name] = {d for d in deps if d in names and d != name}
    state = {}

    def visit(u, path):
        state[u] = "open"
        for v in sorted(graph[u]):
            assert state.get(v) != "open", "import cycle: " + " -> ".join([*path, u, v])
            if v not in state:
                visit(v, [*path, u])
        state[u] = "done"

    for u in sorted(graph):
        if u not in state:
            visit(u, [])
    assert "robustid._plid_kernel_bridge" not in graph


# --- direct feedthrough (spec §10): nk = 0, alone and mixed with delays and an offset

FEED = [{"delay": 0}, {"dim_u": 2, "delay": (0, 2), "offset": True}, {"dim_u": 2, "delay": 0}]


def _feed_data(opts, n_samples, seed, outliers=True):
    """A plant of order 2 with the structure ``opts`` and known ``b0``, from
    :func:`robustid.validation.simulate`, with noise, outliers and missing samples."""
    from robustid.validation import simulate as free_run

    st = esr.Structure(2, **opts)
    m = st.dim_u
    b = np.array([[1.0, 0.5], [0.3, -0.8]])[:m]
    theta = st.public(st.theta_esr(np.poly([0.8, -0.5])[1:], b, 0.4, [0.7, -0.4][:m] * np.isin(
        np.arange(m), st.feedthrough)))
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, m))
    z = free_run(st, theta, u) + 0.1 * rng.standard_normal(n_samples)
    if outliers:
        z[rng.random(n_samples) < 0.1] += 200.0
    z[rng.choice(n_samples, 4, replace=False)] = np.nan
    return z, (u[:, 0] if m == 1 else u)


@pytest.mark.parametrize("opts", FEED)
@pytest.mark.parametrize("psi", [None, "hampel_tanh"])
@pytest.mark.parametrize("stochastic", [True, False])
def test_kernel_reproduces_reference_path_with_direct_feedthrough(opts, psi, stochastic):
    st = esr.Structure(2, **opts)
    kw = {**opts, "psi": psi, "stochastic": stochastic, "R_u": 0.01, "fading": 0.995}
    kw.update(Q=0.02 * _correlated(2), Q_theta=1e-5 * _correlated(st.n_theta))
    zs, us = _feed_data(opts, 150, 3, outliers=psi is not None)
    f = RobustPLID(2, R=0.05, P0=10.0, **kw)
    got = f.batch_filter(zs, us=us)
    assert got[0].shape == (150, st.dim_x, 1) and f.n_missing == 4
    _assert_matches_reference(
        got, lambda c, r: RobustPLID(2, R=0.05 * r, P0=10.0 * c, **kw), zs, us
    )
    g = RobustPLID(2, R=0.05, P0=10.0, **kw)
    _reference(g, zs, us)
    _same_state(f, g)
    np.testing.assert_allclose(f.H, g.H, rtol=0, atol=0)


@pytest.mark.parametrize("opts", FEED[1:])
def test_feedthrough_chunks_equal_one_run(opts):
    zs, us = _feed_data(opts, 200, 5)
    f, g = (RobustPLID(2, R=0.05, Q=0.02, P0=10.0, psi="hampel_tanh", **opts) for _ in range(2))
    hist = f.run(zs, us)
    for k in range(0, 200, 37):
        g.run(zs[k : k + 37], us[k : k + 37], history=False)
    np.testing.assert_array_equal(g.x, f.x)
    np.testing.assert_array_equal(g.P, f.P)
    np.testing.assert_array_equal(hist.theta[-1], f.theta)


def test_feedthrough_filter_recovers_b0_and_needs_the_current_input():
    opts = FEED[1]
    zs, us = _feed_data(opts, 3000, 11)
    f = RobustPLID(2, R=0.01, Q=0.01, psi="hampel_tanh", **opts)
    f.run(zs, us, history=False)
    assert f.structure.names()[-2:] == ["b1_0", "c"]
    np.testing.assert_allclose(f.b0, [0.7, 0.0], atol=0.03)
    np.testing.assert_allclose(f.a, np.poly([0.8, -0.5])[1:], atol=0.03)
    num = f.tf.num[0][0]
    assert num.size == 3 and abs(num[0] - 0.7) < 0.03  # proper: [b0, b1, b2]
    with pytest.raises(ValueError, match="u"):
        f.update(1.0)


def test_every_structure_runs_through_one_compiled_kernel():
    """The order, the inputs, the delays and the offset are data: a new structure, and
    each of batch_filter / run / run(history=False), reuse the one compiled kernel."""
    from robustid.online._plid_kernel import plid_kernel

    rng = np.random.default_rng(0)
    z, u = rng.standard_normal(40), rng.standard_normal((40, 3))
    RobustPLID(1, psi="hampel_tanh").batch_filter(z, us=u[:, 0])
    compiled = list(plid_kernel.signatures)
    for order, m, delay, offset in (
        (7, 1, 1, False), (4, 2, (1, 2), False), (3, 3, 2, True), (2, 2, (0, 2), True),
        (3, 1, 0, False),
    ):  # fmt: skip
        f = RobustPLID(order, dim_u=m, delay=delay, offset=offset, psi="huber")
        f.batch_filter(z, us=u[:, :m])
        f.run(z, u[:, :m])
        f.run(z, u[:, :m], history=False)
        assert f.n_samples == 3 * z.size
    # read-only data (pandas' copy-on-write arrays, np.broadcast_to) is no other type
    frozen = u[:, :2].copy()
    frozen.flags.writeable = False
    RobustPLID(2, dim_u=2, psi="huber").batch_filter(np.broadcast_to(z, z.shape), us=frozen)
    identify(pd.DataFrame({"u": u[:, 0], "y": z}), u="u", y="y", order=1)
    assert plid_kernel.signatures == compiled and len(compiled) == 1


@pytest.mark.parametrize("opts", [{}, {"max_rejections": 3, "fading": 0.99, "stochastic": False}])
def test_fast_path_gives_the_same_bits_as_the_generic_kernel(monkeypatch, opts):
    """batch_filter of order 3 with one input runs the fast path of fixed sizes; it is
    the generic kernel with constant sizes, so every record is bit for bit the same."""
    import robustid.online.plid as plid
    from robustid.online._plid_kernel import FAST_SIZES, kernel_for, plid_kernel

    assert (3, 1, 9) in FAST_SIZES and kernel_for(esr.Structure(3)) is not plid_kernel
    assert kernel_for(esr.Structure(3, delay=2)) is not plid_kernel  # sizes, not delays
    assert kernel_for(esr.Structure(4)) is plid_kernel
    z, u = _data(3, 600, 3)  # outliers and missing samples
    filters = [RobustPLID(3, psi="hampel_tanh", R=0.02, Q=0.02, P0=1e3, **opts) for _ in range(2)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fast = filters[0].batch_filter(z, us=u)
        monkeypatch.setattr(plid, "kernel_for", lambda *sizes: plid_kernel)
        generic = filters[1].batch_filter(z, us=u)
    for a, b in zip(fast, generic, strict=True):
        np.testing.assert_array_equal(a, b)
    assert filters[0].n_resets == filters[1].n_resets
    np.testing.assert_array_equal(filters[0].theta, filters[1].theta)
