"""The command line, run in-process on short horizons."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tsfault.cli import main
from tsfault.io.trajectory import read_trajectory

FIELDS = {
    "case",
    "estimator",
    "dt",
    "steps",
    "t_final",
    "eval_window",
    "fault_rmse",
    "fault_bias",
    "fault_max_abs_error",
    "state_rmse",
    "diverged",
    "wall_time_s",
}


def test_cases_lists_the_builtin_cases(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    assert "ex1-luenberger" in out and "ex2-luenberger" in out


def test_simulate_writes_metrics_and_trajectory(tmp_path, capsys):
    out = tmp_path / "ex2"
    code = main(
        ["simulate", "ex2-luenberger", "--out", str(out), "--t-final", "0.5", "--dt", "1e-3"]
    )
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert FIELDS <= set(metrics)
    assert metrics["case"] == "ex2-luenberger" and metrics["steps"] == 500
    assert metrics["fault_rmse"] is None  # a Luenberger observer gives no fault estimate
    traj = read_trajectory(out / "trajectory.csv")
    cols = list(traj)
    assert cols[:5] == ["t", "x1", "x2", "x3", "x4"]
    # the declared names: inputs tau1, tau2, outputs q1, q2
    assert {"xhat4", "tau2", "q2", "mu_tau2", "muhat_tau2"} <= set(cols)
    assert traj["t"].shape == (501,)
    np.testing.assert_allclose(traj["q1"], traj["x1"], atol=1e-9)  # y = (q1, q2), no noise
    assert "status      ok" in capsys.readouterr().out


def test_unknown_case_is_a_clear_error(capsys):
    assert main(["simulate", "no-such-case"]) == 2
    err = capsys.readouterr().err
    assert "unknown case 'no-such-case'" in err and "ex1-luenberger" not in err  # no dump
    assert main(["simulate", "ex2-s3"]) == 2
    assert "did you mean 'ex2-s2'" in capsys.readouterr().err


def test_bad_step_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "ex1-luenberger", "--dt", "0"])
    assert "--dt" in capsys.readouterr().err


def test_reproduce_selected_cases(tmp_path):
    code = main(
        [
            "reproduce",
            "--out",
            str(tmp_path),
            "--case",
            "ex1-luenberger",
            "--case",
            "ex2-luenberger",
        ]
    )
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [m["case"] for m in summary] == ["ex1-luenberger", "ex2-luenberger"]
    for m in summary:
        assert FIELDS <= set(m)
        assert (tmp_path / m["case"] / "trajectory.csv").exists()


def test_sweep_prints_the_grid_and_writes_json(tmp_path, capsys):
    code = main(
        [
            "sweep",
            "ex1-constant-s2",
            "--noise-power",
            "0",
            "--tau",
            "0.002,0.02",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    rows = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["tau"] for r in rows] == [0.002, 0.02]
    # noise-free, a longer filter time constant lags the derivative more: larger error
    assert rows[0]["fault_rmse"][0] < rows[1]["fault_rmse"][0]
    assert "noise power" in capsys.readouterr().out


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples"


def test_run_check_and_design_a_toml_file(tmp_path, capsys):
    cfg = str(EXAMPLES / "mass_spring_damper_s2.toml")
    assert main(["check", cfg]) == 0
    assert "sector nonlinearity" in capsys.readouterr().out
    assert main(["run", cfg, "--out", str(tmp_path), "--t-final", "5"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert FIELDS <= set(metrics) and metrics["status"] == "ok"
    assert main(["design", cfg]) == 0
    assert "certified" in capsys.readouterr().out


def test_broken_toml_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nstats = ['x1']\n")
    assert main(["check", str(bad)]) == 1  # an error, not a usage error
    err = capsys.readouterr().err
    assert "bad.toml" in err and "stats" in err


def test_parallel_reproduction_gives_the_same_numbers(tmp_path):
    from tsfault.report.reproduction import reproduce

    cases = ["ex1-constant-s1", "ex1-constant-s2", "ex1-timevarying-s2"]
    one = reproduce(tmp_path / "one", cases=cases, jobs=1).summary
    two = reproduce(tmp_path / "two", cases=cases, jobs=2).summary
    keys = ("case", "fault_rmse", "fault_bias", "state_rmse", "status")
    assert [[m[k] for k in keys] for m in one] == [[m[k] for k in keys] for m in two]


def test_a_shorter_horizon_moves_the_evaluation_window(tmp_path):
    from tsfault.app.cases import fit_window

    assert fit_window((4.0, 10.0), 7.0) == (4.0, 7.0)
    assert fit_window((4.0, 10.0), 3.0) == (1.5, 3.0)
    assert main(["simulate", "ex1-constant-s2", "--t-final", "3", "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["eval_window"] == [1.5, 3.0] and m["eval_samples"] > 1000


def test_estimate_replays_a_recording(tmp_path, capsys):
    rec = tmp_path / "rec"
    assert (
        main(
            [
                "simulate",
                "ex1-constant-s2",
                "--t-final",
                "6",
                "--method",
                "euler",
                "--every",
                "1",  # every sample: the replay is exact only on the full record
                "--out",
                str(rec),
            ]
        )
        == 0
    )
    original = json.loads((rec / "metrics.json").read_text())
    out = tmp_path / "est"
    assert (
        main(
            [
                "estimate",
                "ex1-constant-s2",
                "--data",
                str(rec / "trajectory.csv"),
                "--method",
                "euler",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    replay = json.loads((out / "metrics.json").read_text())
    # the CSV keeps 10 significant digits: the replay matches the closed loop closely
    assert abs(replay["fault_rmse"][0] - original["fault_rmse"][0]) < 1e-4
    bad = tmp_path / "bad.csv"
    bad.write_text("t,u1\n0,0\n0.1,0\n")
    assert main(["estimate", "ex1-constant-s2", "--data", str(bad)]) == 1
    assert "no column for y channel(s) y" in capsys.readouterr().err
    # the log as a positional argument, the metrics as JSON: stdout is the JSON alone
    log = str(rec / "trajectory.csv")
    assert main(["estimate", "ex1-constant-s2", log, "--method", "euler", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["fault_rmse"] == replay["fault_rmse"] and printed["case"] == replay["case"]
    assert main(["estimate", "ex1-constant-s2"]) == 2
    assert "estimate needs a log" in capsys.readouterr().err
    assert main(["estimate", "ex1-constant-s2", log, "--data", str(bad)]) == 2
    assert "two logs given" in capsys.readouterr().err


def test_simulate_records_at_most_10000_rows_and_prints_json(tmp_path, capsys):
    from tsfault.io.trajectory import MAX_ROWS, read_trajectory

    out = tmp_path / "r"
    assert main(["simulate", "ex1-constant-s2", "--t-final", "2", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    metrics = json.loads(captured.out)  # stdout is the JSON alone
    assert metrics == json.loads((out / "metrics.json").read_text())
    samples = metrics["steps"] + 1  # 20001 at dt = 1e-4
    cols = read_trajectory(out / "trajectory.csv")
    assert len(cols["t"]) <= MAX_ROWS < samples
    stride = -(-samples // MAX_ROWS)
    np.testing.assert_allclose(np.diff(cols["t"]), stride * metrics["dt"], rtol=1e-9)
    assert f"one sample in {stride} of {samples}" in captured.err
    assert main(["simulate", "ex1-constant-s2", "--t-final", "2", "--out", str(out),
                 "--every", "1"]) == 0  # fmt: skip
    assert len(read_trajectory(out / "trajectory.csv")["t"]) == samples


def test_help_has_examples_and_units(capsys):
    for command in ("simulate", "run", "reproduce", "bench", "montecarlo"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        first = "simulate" if command == "run" else command  # run is simulate's other name
        assert "examples:\n  tsfault " + first in text, command
        assert f"tsfault {command} " in text, command
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = capsys.readouterr().out
    assert "fixed step [s]" in text and "horizon [s]" in text and "constant [s]" in text


def test_every_command_has_examples_that_parse():
    """Each command module's ``--help`` examples name a registered command and are accepted by
    the parser (a renamed option would leave a stale example)."""
    import shlex

    from tsfault.cli import build_parser
    from tsfault.cli.app import EXAMPLES

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(EXAMPLES) == set(commands)
    for command, lines in EXAMPLES.items():
        for line in lines:
            argv = shlex.split(line.split("|")[0])[1:]
            assert argv[0] == command, line
            args = parser.parse_args(argv)
            assert callable(args.fn), line


def test_json_is_utf8_whatever_the_locale():
    """``--json`` prints "x̂" itself in UTF-8, not the escape ``x\\u0302``, even when Python's
    stdout encoding is ASCII."""
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    cmd = [sys.executable, "-m", "tsfault", "simulate", "ex2-luenberger-xhat", "--t-final", "0.2"]
    out = subprocess.run([*cmd, "--json"], capture_output=True, env=env, check=True).stdout
    assert b"\\u0302" not in out
    assert "backstepping on x̂".encode() in out
    assert json.loads(out.decode("utf-8"))["controller"] == "backstepping on x̂"
