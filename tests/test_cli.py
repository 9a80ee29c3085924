"""The command line: contract files, exit codes, one-line errors, nothing half-written."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from ridelab.cli import main
from ridelab.simulation import CSV_COLUMNS

CONTRACT_KEYS = {"rms", "peak", "suspension", "actuator", "theta_hat", "sim"}
BODY_KEYS = {"z", "theta", "phi", "z_acc", "theta_acc", "phi_acc"}


def test_simulate_passive_bump_writes_contract_files(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "passive", "--road", "bump", "--t-end", "5",
                 "--out", str(out)]) == 0  # fmt: skip
    frame = pd.read_csv(out / "timeseries.csv")
    assert tuple(frame.columns) == CSV_COLUMNS
    np.testing.assert_allclose(frame["t"], np.linspace(0, 5, 5001), atol=1e-12)
    assert np.all(frame[["f1", "fa1", "u1", "theta_hat"]].to_numpy() == 0)
    metrics = json.loads((out / "metrics.json").read_text())
    assert CONTRACT_KEYS <= set(metrics)
    assert set(metrics["rms"]) == set(metrics["peak"]) == BODY_KEYS
    assert len(metrics["suspension"]["peak"]) == 4 and metrics["suspension"]["limit"] == 0.1
    assert metrics["sim"]["method"] == "fast" and metrics["sim"]["n_steps"] == 5000
    # the CSV holds the same numbers the metrics were computed from
    assert np.max(np.abs(frame["z"])) == pytest.approx(metrics["peak"]["z"], rel=1e-9)
    assert "wrote" in capsys.readouterr().out


def test_simulate_json_prints_metrics(capsys):
    assert main(["simulate", "--controller", "arc", "--t-end", "2", "--json",
                 "--plant-set", "vehicle.M=1300"]) == 0  # fmt: skip
    metrics = json.loads(capsys.readouterr().out)
    assert CONTRACT_KEYS <= set(metrics)
    assert metrics["theta_hat"]["initial"] == pytest.approx(1.675e12)


def test_design_json_contract(capsys):
    assert main(["design", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("status", "certified", "gamma", "closed_loop_hinf", "max_real_eig",
                "force_limit", "disturbance", "solver", "solve_time_s", "H", "P"):  # fmt: skip
        assert key in data
    assert data["certified"] is True and np.array(data["H"]).shape == (4, 14)
    assert data["closed_loop_hinf"] <= data["gamma"]


def _exit_code(argv) -> int:
    """main()'s return value, or argparse's SystemExit code for usage errors."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["simulate", "--set", "vehicle.mass=3"], "unknown key vehicle.mass"),
        (["simulate", "--set", "vehicle.M=abc"], "vehicle.M must be a number"),
        (["simulate", "--set", "vehicle.M=-5"], "vehicle.M must be > 0 (kg), got -5"),
        (["simulate", "--set", "vehicle.M=nan"], "vehicle.M must be finite"),
        (["simulate", "--set", "vehicle.k_t=[1, 2, 3]"], "must have 4 entries"),
        (["simulate", "--plant-set", "vehicle.Iy=inf"], "vehicle.Iy must be finite"),
        (["simulate", "--config", "sun2031"], "unknown preset 'sun2031'"),
        (["simulate", "--t-end", "-1"], "t_end must be a finite number > 0"),
        (
            ["simulate", "--controller", "nosuch"],
            "unknown controller 'nosuch'; known controllers: passive",
        ),
        (["simulate", "--road", "cobbles"], "unknown road 'cobbles'"),
        (["simulate", "--controller", "arc", "--output-dt", "0.01", "--t-end", "1"], "needs dt <="),
        (["simulate", "--set", "broken"], "SECTION.KEY=VALUE"),
        (["bogus"], "invalid choice: 'bogus'"),
    ],
)
def test_bad_input_exit_code_2_one_line(argv, fragment, capsys):
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_unreadable_toml_and_nothing_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\n")
    out = tmp_path / "never"
    assert main(["simulate", "--config", str(bad), "--out", str(out)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert not out.exists()


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["simulate", "--t-end", "1", "--out", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err
    assert f.read_text() == "x"


def test_console_script_exit_code_and_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "ridelab.cli", "simulate", "--set", "vehicle.M=0"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip() == "ridelab: error: vehicle.M must be > 0 (kg), got 0"


def test_design_paper_problem_refused_then_flagged(capsys):
    # the paper's unbounded LMIs: refused by default, one line, exit 2 ...
    assert main(["design", "--force-limit", "none"]) == 2
    err = capsys.readouterr().err
    assert "not certified" in err and "--allow-uncertified" in err
    assert len(err.strip().splitlines()) == 1
    # ... and returned flagged when asked for, never as a silent success
    assert main(["design", "--force-limit", "none", "--allow-uncertified", "--json"]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["certified"] is False
    assert "NOT certified" in out.err


def test_freq_writes_plot_and_csv(tmp_path, capsys):
    out = tmp_path / "freq"
    assert main(["freq", "--out", str(out), "--controllers", "passive", "ideal"]) == 0
    assert (out / "frequency_response.png").stat().st_size > 0
    frame = pd.read_csv(out / "frequency_response.csv")
    assert len(frame) > 0 and np.all(np.isfinite(frame.select_dtypes("number").to_numpy()))


def test_sweep_bad_study_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "study.toml"
    bad.write_text('controllers = ["arc"]\n[grid]\n"vehicle.mass" = [1.0]\n')
    out = tmp_path / "never"
    assert _exit_code(["sweep", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "vehicle.mass" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_reproduce_bad_override_exit_2(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["reproduce", "--quick", "--out", str(out), "--set", "vehicle.M=-1"]) == 2
    assert "vehicle.M must be > 0" in capsys.readouterr().err
    assert not out.exists()


def test_a_command_runs_with_one_blas_thread_unless_told_otherwise():
    """A ridelab command's process (numpy not loaded yet) gets one BLAS thread where the
    caller chose none; a number the caller chose stays; a process that loaded numpy first
    (a notebook calling main) is left alone."""
    import os

    env = {
        k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    }
    env["MKL_NUM_THREADS"] = "3"
    show = "print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('MKL_NUM_THREADS'))"
    fresh = f"import os, ridelab.cli as c; c._single_threaded_blas(); {show}"
    loaded = f"import os, numpy, ridelab.cli as c; c._single_threaded_blas(); {show}"
    for code, expected in ((fresh, "1 3"), (loaded, "None 3")):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True).stdout.strip()  # fmt: skip
        assert out == expected, (code, out)
