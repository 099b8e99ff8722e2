"""The thesis' qualitative findings, checked in the study's own tables (spec §7, issue 5)."""

import concurrent.futures

import numpy as np
import pandas as pd
import pytest

from robustid import study
from robustid.cli import main


def _median(result, condition, estimator, column="final_error"):
    t = result.table
    return float(t[(t.condition == condition) & (t.estimator == estimator)][column].median())


@pytest.fixture(scope="module")
def one_sided():
    return study.contamination(
        seeds=3, n_samples=2000, epsilons=(0.0, 0.01, 0.05, 0.15), noises=("one-sided",)
    )


def test_non_robust_plid_breaks_down_at_one_percent(one_sided):
    assert _median(one_sided, "one-sided 0 %", "non-robust PLID") < -1.5
    assert _median(one_sided, "one-sided 1 %", "non-robust PLID") > -0.3
    assert _median(one_sided, "one-sided 15 %", "non-robust PLID") > 0.0


def test_robust_psi_near_or_below_minus_one_up_to_15_percent(one_sided):
    for eps in ("0 %", "1 %", "5 %", "15 %"):
        assert _median(one_sided, f"one-sided {eps}", "Hampel PLID") < -1.0
    for eps in ("0 %", "1 %"):  # Huber: fragile beyond a few percent (documented)
        assert _median(one_sided, f"one-sided {eps}", "Huber PLID") < -1.0


def test_table_is_tidy_and_figure_has_a_panel_per_condition(one_sided):
    t = one_sided.table
    assert len(t) == 4 * 4 * 3
    assert {"final_error", "final_state_error", "final_log_trace_theta", "final_gain_theta"} <= set(
        t.columns
    )
    assert len([ax for ax in one_sided.figure.axes if ax.get_visible()]) == 4
    assert one_sided.curves[("one-sided 5 %", "Hampel PLID")].shape == (3, 2000)


@pytest.fixture(scope="module")
def burst():
    return study.burst(seeds=3, n_samples=800)


def test_robust_plids_recover_from_burst_non_robust_does_not(burst):
    cond = burst.table.condition[0]
    never = 800 - 200
    # Hampel keeps its pre-burst error through the burst and goes on improving after it
    assert _median(burst, cond, "Hampel PLID", "recovery_steps") < 50
    # Huber's error rises during the burst, then falls back once the data are clean
    for name in ("Huber PLID", "Hampel PLID"):
        assert _median(burst, cond, name) < -1.0
        assert _median(burst, cond, name) < _median(burst, cond, name, "burst_end_error") - 0.3
    assert _median(burst, cond, "non-robust PLID", "recovery_steps") == never
    assert _median(burst, cond, "non-robust PLID") > -0.7


def test_robust_start_recovers_from_burst_at_least_as_fast_as_thesis_hampel(burst):
    cond = burst.table.condition[0]
    ours = _median(burst, cond, "robustid identify", "recovery_steps")
    assert ours <= _median(burst, cond, "Hampel PLID", "recovery_steps")
    assert _median(burst, cond, "robustid identify") <= _median(burst, cond, "Hampel PLID") + 0.1


def test_non_robust_bias_grows_with_outlier_size_robust_barely():
    r = study.magnitude(seeds=3, n_samples=1000)
    big, small = "outliers of 1000", "outliers of 10"
    assert _median(r, big, "non-robust PLID") > _median(r, small, "non-robust PLID") + 0.2
    for name in ("Huber PLID", "Hampel PLID"):
        assert abs(_median(r, big, name) - _median(r, small, name)) < 0.5


def test_robust_start_with_open_loop_correction_converges_at_40_percent():
    r = study.breakdown(seeds=3, n_samples=2000, epsilons=(0.4,))
    assert _median(r, "one-sided 40 %", "robustid identify") < -1.3
    assert _median(r, "one-sided 40 %", "Hampel PLID") > -1.0  # the thesis' PLID does not


def test_same_seeds_same_table_on_any_executor():
    serial = study.magnitude(seeds=2, n_samples=300)
    with concurrent.futures.ProcessPoolExecutor(2) as ex:
        parallel = study.magnitude(seeds=2, n_samples=300, executor=ex)
    cols = [c for c in serial.table.columns if c != "us_per_sample"]
    pd.testing.assert_frame_equal(serial.table[cols], parallel.table[cols])
    for key, curve in serial.curves.items():
        np.testing.assert_array_equal(curve, parallel.curves[key])


def test_study_cli_writes_figure_and_tables(tmp_path, capsys):
    assert (
        main(
            [
                "study",
                "rls_intro",
                "--seeds",
                "2",
                "--samples",
                "300",
                "--out",
                str(tmp_path),
                "--workers",
                "1",
            ]
        )
        == 0
    )
    assert {p.name for p in tmp_path.iterdir()} == {
        "rls_intro.png",
        "rls_intro.csv",
        "rls_intro_summary.csv",
    }
    table = pd.read_csv(tmp_path / "rls_intro.csv")
    assert set(table.estimator) == {"RLS", "robust RLS (Hampel)"}
    assert main(["study", "--list"]) == 0
    assert "breakdown" in capsys.readouterr().out
    assert main(["study", "nothing"]) == 2


def test_rls_intro_gaussian_converges_outliers_destroy_rls():
    r = study.rls_intro(seeds=3, n_samples=600)
    assert _median(r, "Gaussian noise", "RLS") < -1.5
    assert _median(r, "20 % outliers of 1000", "RLS") > 0.0  # destroyed: error > 100 %
    assert _median(r, "20 % outliers of 1000", "robust RLS (Hampel)") < -1.5


@pytest.mark.parametrize("kwargs", [{"seeds": 0}, {"n_samples": 5}])
def test_validation(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        study.magnitude(**kwargs)


def test_initial_conditions_close_start_low_sensitivity_is_best_robust_start_matches():
    r = study.initial_conditions(seeds=3, n_samples=1500)
    cond = "one-sided 15 %, no state noise"
    close = _median(r, cond, "Hampel, s(0) off by 0.1, P(0)=10")
    assert close < -1.5
    assert _median(r, cond, "Huber, s(0)=10, P(0)=1e3") > close + 0.5  # Huber from afar: slow
    assert _median(r, cond, "robustid identify") < -1.5


@pytest.mark.parametrize("n_samples", [150, 200])
def test_burst_refuses_a_record_that_ends_before_the_recovery(n_samples):
    with pytest.raises(ValueError, match="n_samples must exceed 200"):
        study.burst(seeds=1, n_samples=n_samples)
