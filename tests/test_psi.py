"""Tests of robustid.robust.psi and the compiled ψ kernel (ALGORITHMS.md §4, T 136–138)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import statsmodels.api as sm
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, stats
from statsmodels.robust import norms

from robustid import IMQ, HampelTanh, HardRejection, Huber, as_norm
from robustid.online.checkpoint import norm_from_dict, norm_to_dict
from robustid.robust import _registry as registry
from robustid.robust import psi as psi_module
from robustid.robust._kernels import psi_weight_kernel
from robustid.robust.psi import as_kernel_spec, psi_weight

# Hampel, Rousseeuw & Ronchetti (1981), JASA 76, Table 2: (r, k) -> A, B, p, efficiency
HRR_TABLE = [
    ((3.0, 5.0), 0.680593, 0.769313, 1.470089, 0.87),
    ((4.0, 5.0), 0.857044, 0.911135, 1.803134, 0.97),
]

BUILTINS = [
    *(Huber(), Huber(b=0.7), HampelTanh(), HampelTanh(r=3.0, k=5.0), HardRejection()),
    *(IMQ(), IMQ(c=0.5), IMQ(c=4.0)),
]
STATSMODELS = [
    norms.HuberT(),
    norms.TukeyBiweight(),
    norms.Hampel(),
    norms.TrimmedMean(),
    norms.LeastSquares(),
    norms.AndrewWave(),
]
finite = st.floats(allow_nan=False, allow_infinity=False)
builtin = st.sampled_from(BUILTINS)


@pytest.mark.parametrize(("rk", "A", "B", "p", "eff"), HRR_TABLE)
def test_hampel_tanh_reproduces_published_table(rk, A, B, p, eff):
    h = HampelTanh(*rk)
    assert (h.r, h.k) == rk
    assert h.A == pytest.approx(A, abs=1e-6)
    assert h.B == pytest.approx(B, abs=1e-6)
    assert h.p == pytest.approx(p, abs=1e-6)
    assert round(h.efficiency, 2) == eff


@pytest.mark.parametrize("rk", [(3.0, 5.0), (4.0, 5.0), (6.0, 4.0), (2.5, 8.0)])
def test_hampel_tanh_constants_are_the_gaussian_moments(rk):
    h = HampelTanh(*rk)
    brk = [-h.r, -h.p, h.p, h.r]

    def expect(f):
        return integrate.quad(lambda x: f(x) * stats.norm.pdf(x), -h.r, h.r, points=brk)[0]

    assert expect(lambda x: h.psi(x) ** 2) == pytest.approx(h.A, abs=1e-10)
    assert expect(h.psi_deriv) == pytest.approx(h.B, abs=1e-10)
    # Stein's identity E[ψ'] = E[x ψ] for a continuous ψ: B includes the tanh branch
    assert expect(lambda x: x * h.psi(x)) == pytest.approx(h.B, abs=1e-10)
    # continuity at p and the defining form of the tanh branch (T 137)
    tanh_at_p = math.sqrt(h.A * (h.k - 1)) * math.tanh(
        0.5 * math.sqrt((h.k - 1) * h.B**2 / h.A) * (h.r - h.p)
    )
    assert tanh_at_p == pytest.approx(h.p, abs=1e-10)


def test_hampel_tanh_is_continuous_at_p_and_r():
    h = HampelTanh()
    eps = 1e-9
    assert h.psi(h.p - eps) == pytest.approx(h.psi(h.p), abs=1e-8)
    assert h.psi(h.p + eps) == pytest.approx(h.p, abs=1e-8)
    assert h.psi(h.r) == 0.0
    assert abs(h.psi(h.r - eps)) < 1e-8
    assert h.rho(h.r + 1.0) == h.rho(h.r) == h.max_rho()


@pytest.mark.parametrize("norm", BUILTINS, ids=repr)
def test_rho_derivative_is_psi(norm):
    x = np.array([-5.0, -2.5, -1.2, -0.3, 0.4, 1.1, 1.6, 2.2, 3.1, 3.9, 6.0])
    h = 1e-6
    # keep away from the kinks / jumps of each ψ
    kinks = [getattr(norm, name) for name in ("b", "p", "r") if hasattr(norm, name)] or [np.inf]
    x = x[np.min(np.abs(np.abs(x)[:, None] - np.array(kinks)), axis=1) > 10 * h]
    numeric = (norm.rho(x + h) - norm.rho(x - h)) / (2 * h)
    np.testing.assert_allclose(numeric, norm.psi(x), atol=1e-7)
    assert norm(x).tolist() == norm.rho(x).tolist()


@given(builtin, finite)
def test_psi_is_odd_and_weights_in_unit_interval(norm, x):
    assert norm.psi(-x) == -norm.psi(x)
    w = norm.weights(x)
    assert 0.0 <= w <= 1.0
    assert norm.weights(0.0) == 1.0


@given(st.floats(0.01, 100.0), finite)
def test_huber_is_bounded_by_b(b, x):
    assert abs(Huber(b).psi(x)) <= b


@given(st.floats(0.01, 100.0), finite)
def test_imq_is_bounded_by_c_and_monotone(c, x):
    imq = IMQ(c)
    psi = float(imq.psi(x))
    assert abs(psi) <= min(abs(x), c)
    assert 0.0 < imq.weights(x) <= 1.0 or (abs(x) > 1e300 and imq.weights(x) >= 0.0)
    assert imq.psi_deriv(x) >= 0.0
    y = x + 1.0 + abs(x) * 1e-3  # a larger argument; ψ increases up to rounding
    assert float(imq.psi(y)) >= psi - 4e-16 * c


def test_imq_formulas_and_limits():
    imq = IMQ(c=2.0)
    x = np.array([-7.0, -1.0, 0.0, 0.3, 2.0, 50.0])
    w = (1.0 + x**2 / 4.0) ** -0.5
    np.testing.assert_allclose(imq.weights(x), w, rtol=1e-15)
    np.testing.assert_allclose(imq.psi(x), x * w, rtol=1e-15)
    np.testing.assert_allclose(imq.rho(x), 4.0 * (np.sqrt(1.0 + x**2 / 4.0) - 1.0), rtol=1e-14)
    np.testing.assert_allclose(imq.psi_deriv(x), w**3, rtol=1e-15)
    assert imq.psi(np.inf) == 2.0 and imq.psi(-np.inf) == -2.0 and imq.weights(np.inf) == 0.0
    assert imq.rho(1e300) == pytest.approx(2e300) and imq.rho(np.inf) == np.inf
    assert imq.rho(1e-5) == pytest.approx(0.5e-10, rel=1e-9)  # z²/2 near 0, no cancellation
    assert math.isnan(imq.psi(np.nan))
    assert imq.max_rho() == math.inf and imq.redescending == "not"


def test_imq_asymptotic_efficiency_of_default_c():
    """The docstring's 95.7 % at the normal for c = 1.4 (Huber's b = 1.4: 95.5 %)."""
    imq = IMQ()
    A = integrate.quad(lambda x: imq.psi(x) ** 2 * stats.norm.pdf(x), -np.inf, np.inf)[0]
    B = integrate.quad(lambda x: imq.psi_deriv(x) * stats.norm.pdf(x), -np.inf, np.inf)[0]
    assert round(B**2 / A, 3) == 0.957


def test_rlm_with_imq_downweights_outliers(regression_data):
    y, X = regression_data
    fit = sm.RLM(y, X, M=IMQ()).fit()
    ols = sm.OLS(y, X).fit()
    assert np.all(np.isfinite(fit.bse))
    assert np.abs(fit.params - [1.0, 2.0]).max() < 0.4 < np.abs(ols.params - [1.0, 2.0]).max()
    assert np.all(fit.weights[::10] < 0.2)


@given(st.sampled_from([HampelTanh(), HampelTanh(3.0, 5.0), HardRejection(1.2)]), finite)
def test_redescending_psi_is_zero_beyond_rejection_point(norm, x):
    cut = norm.r if isinstance(norm, HampelTanh) else norm.b
    if abs(x) > cut:
        assert norm.psi(x) == 0.0
        assert norm.weights(x) == 0.0


@settings(max_examples=300)
@given(st.sampled_from(BUILTINS + STATSMODELS + [None]), finite)
def test_psi_weight_is_never_nan_for_finite_input(norm, x):
    psi, w = psi_weight(norm, x)
    assert math.isfinite(psi) or norm is None or isinstance(norm, norms.LeastSquares)
    assert not math.isnan(psi) and not math.isnan(w)


@pytest.mark.parametrize("norm", [*BUILTINS, *STATSMODELS, None], ids=repr)
def test_psi_weight_special_values(norm):
    assert psi_weight(norm, 0.0)[1] == 1.0
    for huge in (1e300, -1e300, 1e200):
        assert not any(math.isnan(v) for v in psi_weight(norm, huge))
    assert all(math.isnan(v) for v in psi_weight(norm, math.nan))
    if norm is not None:
        psi = float(norm.psi(1.3))
        assert psi_weight(norm, 1.3) == pytest.approx((psi, psi / 1.3), rel=1e-15)


@pytest.fixture(scope="module")
def regression_data():
    rng = np.random.default_rng(7)
    x = rng.uniform(-3, 3, 80)
    y = 1.0 + 2.0 * x + rng.standard_normal(80)
    y[::10] += 40.0  # gross outliers
    return y, sm.add_constant(x)


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [(Huber(b=1.345), norms.HuberT(t=1.345)), (HardRejection(b=2.5), norms.TrimmedMean(c=2.5))],
    ids=["Huber~HuberT", "HardRejection~TrimmedMean"],
)
def test_rlm_matches_statsmodels_equivalent(regression_data, ours, theirs):
    y, X = regression_data
    mine = sm.RLM(y, X, M=ours).fit()
    ref = sm.RLM(y, X, M=theirs).fit()
    np.testing.assert_allclose(mine.params, ref.params, rtol=1e-10)
    np.testing.assert_allclose(mine.bse, ref.bse, rtol=1e-8)


def test_rlm_with_hampel_tanh_rejects_outliers(regression_data):
    y, X = regression_data
    fit = sm.RLM(y, X, M=HampelTanh()).fit()
    ols = sm.OLS(y, X).fit()
    assert np.all(np.isfinite(fit.bse))
    assert np.abs(fit.params - [1.0, 2.0]).max() < 0.4 < np.abs(ols.params - [1.0, 2.0]).max()
    assert np.all(fit.weights[::10] == 0.0)


@pytest.mark.parametrize("t", [0.5, 1.345, 3.0])
def test_huber_equals_statsmodels_huber_t(t):
    x = np.linspace(-10, 10, 2001)
    ours, theirs = Huber(b=t), norms.HuberT(t=t)
    for method in ("rho", "psi", "weights", "psi_deriv"):
        np.testing.assert_allclose(getattr(ours, method)(x), getattr(theirs, method)(x), rtol=1e-15)
    assert as_kernel_spec(theirs) == ours.kernel_spec
    for v in x:
        assert psi_weight_kernel(*as_kernel_spec(theirs), v) == pytest.approx(
            psi_weight(theirs, v), rel=1e-15, abs=1e-300
        )


def test_as_kernel_spec():
    zeros = (0, (0.0, 0.0, 0.0, 0.0))
    assert as_kernel_spec(None) == zeros
    assert as_kernel_spec(norms.LeastSquares()) == zeros
    assert as_kernel_spec(norms.TrimmedMean(c=2.0)) == HardRejection(2.0).kernel_spec
    assert as_kernel_spec(norms.TukeyBiweight()) is None
    assert as_kernel_spec(type("MyHuber", (Huber,), {})()) is None  # a subclass may change ψ
    h = HampelTanh()
    code, (p, r, c, d) = as_kernel_spec(h)
    assert (code, p, r) == (2, h.p, h.r)
    assert c == pytest.approx(math.sqrt(h.A * (h.k - 1)), rel=1e-15)
    assert d == pytest.approx(0.5 * math.sqrt((h.k - 1) * h.B**2 / h.A), rel=1e-15)


def _assert_kernel_matches(norm, x):
    spec = as_kernel_spec(norm)
    got, want = psi_weight_kernel(*spec, x), psi_weight(norm, x)
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("norm", [*BUILTINS, None], ids=repr)
def test_kernel_equals_python_on_grid(norm):
    grid = np.concatenate([np.linspace(-8, 8, 3201), [0.0, -0.0, 1e300, -1e300, 5e-324]])
    kinks = [getattr(norm, name, None) for name in ("b", "p", "r")]
    grid = np.concatenate([grid, [k for k in kinks if k is not None]])
    for x in grid:
        _assert_kernel_matches(norm, float(x))
    assert math.isnan(psi_weight_kernel(*as_kernel_spec(norm), math.nan)[0])


@settings(deadline=None)
@given(st.sampled_from([*BUILTINS, None]), finite)
def test_kernel_equals_python_property(norm, x):
    _assert_kernel_matches(norm, x)


def test_kernel_rejects_unknown_code():
    with pytest.raises(ValueError, match="unknown psi code"):
        psi_weight_kernel(7, (0.0, 0.0, 0.0, 0.0), 1.0)


@pytest.mark.parametrize("name", [None, "ls", "none", "Identity", "LS"])
def test_as_norm_least_squares(name):
    assert as_norm(name) is None


@pytest.mark.parametrize(
    ("name", "cls"),
    [("huber", Huber), ("HAMPEL_Tanh", HampelTanh), ("Reject", HardRejection), ("imq", IMQ)],
)
def test_as_norm_names(name, cls):
    norm = as_norm(name)
    assert type(norm) is cls
    assert repr(norm) == repr(cls())


def test_as_norm_passes_instances_and_rejects_bad_input():
    for norm in [*STATSMODELS, *BUILTINS]:
        assert as_norm(norm) is norm
    with pytest.raises(TypeError, match=r"instance.*HuberT\(\)"):
        as_norm(norms.HuberT)
    with pytest.raises(ValueError, match="psi.*'hampel_tanh'.*'huber'.*'imq'.*'reject'"):
        as_norm("tukey")
    with pytest.raises(TypeError, match="psi"):
        as_norm(1.4)


def test_repr():
    assert repr(HampelTanh(r=4.0, k=5.0)) == "HampelTanh(r=4.0, k=5.0)"
    assert repr(Huber()) == "Huber(b=1.4)"
    assert repr(HardRejection(b=2)) == "HardRejection(b=2.0)"
    assert repr(IMQ()) == "IMQ(c=1.4)"


@pytest.mark.parametrize(
    ("make", "match", "error"),
    [
        (lambda: Huber(b=0.0), "b", ValueError),
        (lambda: Huber(b=math.inf), "b", ValueError),
        (lambda: HardRejection(b=math.nan), "b", ValueError),
        (lambda: IMQ(c=0.0), "c", ValueError),
        (lambda: IMQ(c=math.inf), "c", ValueError),
        (lambda: Huber(b="1.4"), "b", TypeError),
        (lambda: HampelTanh(r=-1.0), "r", ValueError),
        (lambda: HampelTanh(k=1.0), "k", ValueError),
        (lambda: HampelTanh(k=0.5), "k", ValueError),
        (lambda: HampelTanh(r=4.0, k=2.0), "k", ValueError),  # below k_min(4) ≈ 2.33
    ],
)
def test_tuning_constants_are_validated(make, match, error):
    with pytest.raises(error, match=match):
        make()


# --- the registry: one declaration per ψ ---


@pytest.fixture
def scratch_registry():
    """The registry as it is, restored after the test (which may register a ψ)."""
    saved = (dict(registry._REGISTRY), dict(registry._NAMES), dict(registry._ALIASES))
    yield
    live = (registry._REGISTRY, registry._NAMES, registry._ALIASES)
    for now, copy in zip(live, saved, strict=True):
        now.clear()
        now.update(copy)


def test_one_registration_gives_name_checkpoint_and_python_path(scratch_registry):
    @psi_module.register(name="Welsch", tuning=("c",))
    class Welsch(norms.RobustNorm):
        def __init__(self, c=2.9846):
            self.c = c

        def rho(self, z):
            return 0.5 * self.c**2 * (1.0 - np.exp(-((np.asarray(z) / self.c) ** 2)))

        def psi(self, z):
            z = np.asarray(z, dtype=float)
            return z * np.exp(-((z / self.c) ** 2))

        def weights(self, z):
            return np.exp(-((np.asarray(z, dtype=float) / self.c) ** 2))

        def psi_deriv(self, z):
            u = (np.asarray(z, dtype=float) / self.c) ** 2
            return (1.0 - 2.0 * u) * np.exp(-u)

    norm = as_norm("WELSCH")
    assert type(norm) is Welsch and norm.c == 2.9846
    back = norm_from_dict(json.loads(json.dumps(norm_to_dict(Welsch(c=2.0)))))
    assert type(back) is Welsch and back.c == 2.0
    assert as_kernel_spec(norm) is None  # no kernel code: the Python reference path
    w = math.exp(-4.0 / 2.9846**2)
    assert psi_weight(norm, 2.0) == pytest.approx((2.0 * w, w), rel=1e-15)


def test_registry_covers_every_builtin_and_rejects_duplicates(scratch_registry):
    for norm in BUILTINS:
        entry = psi_module.NORMS[type(norm).__name__]
        assert entry.cls is type(norm)
        assert as_kernel_spec(norm)[0] in range(1, 5)  # every built-in ψ runs compiled
        assert set(entry.tuning) <= set(vars(norm))
    named = {name: cls for name, cls in registry._NAMES.items() if cls is not None}
    assert named == {"huber": Huber, "hampel_tanh": HampelTanh, "reject": HardRejection, "imq": IMQ}
    with pytest.raises(ValueError, match="registered already"):
        psi_module.register(type("Huber", (norms.RobustNorm,), {}))
    with pytest.raises(ValueError, match="registered already"):
        psi_module.register(type("Other", (norms.RobustNorm,), {}), name="huber")
    with pytest.raises(TypeError, match="RobustNorm subclass"):
        psi_module.register(dict)
    with pytest.raises(TypeError, match="_kernel_params"):
        psi_module.register(type("NoParams", (norms.RobustNorm,), {}), code=1)
    with pytest.raises(ValueError, match="code or spec"):
        psi_module.register(type("Both", (norms.RobustNorm,), {}), code=1, spec=lambda n: None)


def test_hampel_is_a_warning_alias_of_hampel_tanh_not_statsmodels_hampel():
    assert type(as_norm("hampel_tanh")) is HampelTanh
    with pytest.warns(FutureWarning, match="statsmodels.robust.norms.Hampel.*'hampel_tanh'") as rec:
        norm = as_norm("Hampel")
    assert rec[0].filename == __file__  # points at the caller, not at robustid
    assert type(norm) is HampelTanh and repr(norm) == repr(HampelTanh())
    assert "hampel" not in psi_module.psi_names() and "hampel_tanh" in psi_module.psi_names()
    # statsmodels' three-part Hampel stays reachable as an instance, on the Python path
    three_part = norms.Hampel()
    assert as_norm(three_part) is three_part and as_kernel_spec(three_part) is None
    assert psi_weight(three_part, 5.0) != psi_weight(HampelTanh(), 5.0)


def test_aliases_are_declared_once_by_register(scratch_registry):
    @psi_module.register(name="welsch", aliases={"welsh": ""})
    class Welsch(norms.RobustNorm):
        def rho(self, z):
            return z

        def psi(self, z):
            return z

    with pytest.warns(FutureWarning, match="psi='welsh' is Welsch; write psi='welsch'"):
        assert type(as_norm("welsh")) is Welsch
    with pytest.raises(ValueError, match="registered already"):
        other = type("Other", (norms.RobustNorm,), {})
        psi_module.register(other, name="x", aliases={"hampel": ""})
    with pytest.raises(ValueError, match="aliases need a name"):
        psi_module.register(type("Other", (norms.RobustNorm,), {}), aliases={"y": ""})
