"""The console script."""

import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from robustid.cli import main


def test_demo_prints_true_and_both_estimates_with_errors(capsys):
    assert main(["demo", "--samples", "1500"]) == 0
    out = capsys.readouterr().out
    assert "true plant" in out and "non-robust PLID" in out and "robust PLID (Hampel)" in out
    assert "identify()" in out
    errors = [float(e) for e in re.findall(r"log10 error ([+-]\d+\.\d+)", out)]
    assert len(errors) == 3
    non_robust, robust, identified = errors
    assert non_robust > 0.0 > -1.0 > robust
    assert identified < -1.3


@pytest.mark.slow  # a subprocess
def test_console_script_entry_point_runs():
    proc = subprocess.run(
        [sys.executable, "-m", "robustid.cli", "demo", "--samples", "300"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "true plant" in proc.stdout


@pytest.mark.slow  # a subprocess
def test_help_runs_without_the_heavy_dependencies():
    code = (
        "import sys, contextlib, io\n"
        "from robustid.cli import main\n"
        "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['--help'])\n"
        "import robustid\n"
        "heavy = {'numpy', 'numba', 'scipy', 'statsmodels', 'control', 'pandas', 'matplotlib'}\n"
        "print(sorted(heavy & set(sys.modules)))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"



def test_bad_argument_gives_one_line_and_nonzero_exit(capsys):
    assert main(["demo", "--epsilon", "2.0"]) == 2
    err = capsys.readouterr().err
    assert "epsilon" in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------- validate: offset=, checks
def _model_json(tmp_path, theta=(-1.5, 0.7, 1.0, 0.5, 0.3), dt=1.0, dim_u=1):
    from robustid import Model, esr

    s = esr.Structure(2, dim_u, delay=[2] * dim_u, offset=True)
    theta = list(theta) if dim_u == 1 else [-1.5, 0.7, 1.0, 0.5, 0.2, 0.1, 0.3]
    path = tmp_path / "model.json"
    path.write_text(json.dumps(Model(s, theta, dt, u_names=None).to_dict()))
    return path


def _record_csv(tmp_path, name="val.csv", sign=1.0, dt=1.0, du=2.0, dy=5.0, seed=4):
    """The model's record at other levels (u + du, y + dy), ``sign`` flips the plant."""
    from robustid import esr, validation

    u = np.random.default_rng(seed).normal(size=300)
    y = sign * validation.simulate(esr.Structure(2, delay=2), [-1.5, 0.7, 1.0, 0.5], u + du)
    frame = pd.DataFrame({"t": dt * np.arange(300), "u": u, "y": y + dy})
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def _fit(out: str) -> float:
    return float(out.rsplit(":", 1)[1].strip(" %\n"))


def test_validate_fits_the_files_operating_point_by_default(tmp_path, capsys):
    model, val = _model_json(tmp_path), _record_csv(tmp_path)
    assert main(["validate", str(model), str(val)]) == 0
    captured = capsys.readouterr()
    assert _fit(captured.out) == pytest.approx(100.0, abs=1e-6) and captured.err == ""
    assert main(["validate", str(model), str(val), "--offset", "model"]) == 0
    assert _fit(capsys.readouterr().out) < 50.0
    assert main(["validate", str(model), str(val), "--offset", "none"]) == 0
    assert _fit(capsys.readouterr().out) < 99.0
    with pytest.raises(SystemExit):  # argparse lists the choices
        main(["validate", str(model), str(val), "--offset", "mean"])
    assert "'estimate', 'model', 'none'" in capsys.readouterr().err


def test_offset_choices_of_the_cli_are_the_models():
    from robustid.cli import OFFSETS
    from robustid.validation._model import OFFSETS as MODEL_OFFSETS

    assert sorted(OFFSETS) == sorted(MODEL_OFFSETS)


def test_psi_choices_of_the_cli_are_the_registry_names(capsys):
    from robustid.cli import PSI_NAMES
    from robustid.robust.psi import psi_names

    assert list(PSI_NAMES) == psi_names()
    with pytest.raises(SystemExit):
        main(["identify", "x.csv", "--order", "2", "--psi", "tukey"])
    assert "'hampel_tanh', 'huber'" in capsys.readouterr().err


def test_validate_warns_on_a_negative_fit(tmp_path, capsys):
    model, val = _model_json(tmp_path), _record_csv(tmp_path, sign=-1.0)
    assert main(["validate", str(model), str(val)]) == 0
    captured = capsys.readouterr()
    assert _fit(captured.out) < 0
    assert "warning" in captured.err and "negative" in captured.err and str(val) in captured.err


def test_validate_names_both_input_counts_and_both_sample_times(tmp_path, capsys):
    two, val = _model_json(tmp_path, dim_u=2), _record_csv(tmp_path)
    assert main(["validate", str(two), str(val), "--time-column", "t"]) == 2
    err = capsys.readouterr().err
    assert "the model has 2 input(s) ['u1', 'u2']" in err
    assert "1 input column(s) ['u'] beside the output 'y'" in err
    assert main(["validate", str(two), str(val), "--u", "u"]) == 2
    assert "--u names 1: ['u']" in capsys.readouterr().err
    slow = _model_json(tmp_path, dt=2.0)
    assert main(["validate", str(slow), str(val), "--time-column", "t"]) == 0
    err = capsys.readouterr().err
    assert "robustid validate: warning:" in err and "every 1 s, the model every 2 s" in err


def test_identify_validate_takes_the_offset_and_warns(tmp_path, capsys):
    est = _record_csv(tmp_path, "est.csv", du=0.0, dy=0.0, seed=5)
    argv = ["identify", str(est), "--order", "2", "--delay", "2", "--validate"]
    val = _record_csv(tmp_path, "val.csv")  # other levels of u and y
    assert main([*argv, str(val)]) == 0
    assert _fit(capsys.readouterr().out) > 99.0
    assert main([*argv, str(val), "--validate-offset", "model"]) == 0
    assert _fit(capsys.readouterr().out) < 50.0
    flipped = _record_csv(tmp_path, "flipped.csv", sign=-1.0)
    assert main([*argv, str(flipped)]) == 0
    captured = capsys.readouterr()
    assert _fit(captured.out) < 0 and "robustid identify: warning" in captured.err
