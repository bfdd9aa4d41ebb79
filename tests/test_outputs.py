"""Every output speaks units and machines (issue 24 item 5): --json on every command and each
output parses; progress without a terminal at most every 10 s and 10 %; units in the CLI
summary, the leaderboard and the JSON; montecarlo and sweep figures, and tsfault plot of their
folders."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tsfault.cli import build_parser, main
from tsfault.cli.output import PROGRESS_FRACTION, PROGRESS_S, progress

ROOT = Path(__file__).resolve().parents[1]


def _leaves(parser: argparse.ArgumentParser, path=()):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for action in subs:
        seen = set()
        for name, child in action.choices.items():
            if id(child) not in seen:
                seen.add(id(child))
                yield from _leaves(child, (*path, name))


def test_every_command_has_json():
    leaves = list(_leaves(build_parser()))
    assert len(leaves) >= 15
    missing = [" ".join(p) for p, parser in leaves if "--json" not in parser._option_string_actions]
    assert missing == []


def _json(capsys, argv) -> dict:
    status = main([*argv, "--json"])
    out = capsys.readouterr().out
    record = json.loads(out)  # stdout is the JSON alone
    return status, record


@pytest.mark.parametrize(
    "argv",
    [
        ["cases"],
        ["examples"],
        ["schema"],
        ["cache", "info"],
        ["simulate", "ex1-luenberger", "--t-final", "0.05"],
        ["run", "ex1-luenberger", "--t-final", "0.05"],
    ],
    ids=lambda a: a[0],
)
def test_each_command_prints_parseable_json(capsys, argv):
    status, record = _json(capsys, argv)
    assert status == 0 and isinstance(record, dict | list) and record


def test_a_command_with_a_result_gives_it_and_its_status(capsys):
    _status, record = _json(capsys, ["cases"])
    assert record["exit_status"] == 0
    assert any(c["name"] == "ex2-s2" for c in record["cases"])


def test_progress_without_a_terminal_is_rate_limited(capsys, monkeypatch):
    monkeypatch.delenv("TSFAULT_PROGRESS", raising=False)
    clock = iter(float(t) for t in range(0, 100_000, 1))  # one second per item
    items = list(progress("study", "runs", clock=lambda: next(clock))(list(range(1000))))
    assert items == list(range(1000))
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1] == "study: 1000/1000 runs"
    # 10 % (100 items, 100 s) is rarer than 10 s here: one line per 100 items
    assert len(lines) == 10
    clock = iter(float(t) for t in range(0, 100_000, 30))  # 30 s per item: 10 s is the rarer
    list(progress("study", "runs", clock=lambda: next(clock))(list(range(20))))
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) <= 1 / PROGRESS_FRACTION + 1 and PROGRESS_S == 10.0


@pytest.fixture(scope="module")
def montecarlo(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "mc"
    env = {**os.environ, "CI": "true"}
    env.pop("TSFAULT_PROGRESS", None)
    cmd = [sys.executable, "-m", "tsfault", "montecarlo", "ex1-constant-s2-noise", "--runs",
           "200", "--jobs", "2", "--out", str(out), "--json"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, env=env)
    return out, done


def test_a_200_run_montecarlo_prints_few_progress_lines_and_json(montecarlo):
    out, done = montecarlo
    assert done.returncode in (0, 3), done.stderr
    ticks = [ln for ln in done.stderr.splitlines() if ln.startswith("montecarlo:")]
    assert 1 <= len(ticks) <= 15 and ticks[-1] == "montecarlo: 200/200 runs"
    record = json.loads(done.stdout)
    assert record["statistics"]["runs"] == 200 and record["exit_status"] == done.returncode
    assert (out / "montecarlo.png").stat().st_size > 0
    assert "[–]" not in done.stdout  # units are said in the text and figures, not in JSON keys


def test_plot_draws_a_study_folder(montecarlo, tmp_path, capsys):
    out, _ = montecarlo
    status, record = _json(capsys, ["plot", str(out), "--out", str(tmp_path)])
    assert status == 0 and record["wrote"] == [str(tmp_path / "montecarlo.png")]
    assert (tmp_path / "montecarlo.png").stat().st_size > 0


def test_sweep_draws_its_map_and_plot_redraws_it(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "ex1-constant-s2", "--noise-power", "0,1e-5", "--tau", "0.01,0.05"]
    status, record = _json(capsys, [*argv, "--out", str(out)])
    assert status == 0 and len(record["cells"]) == 4
    assert {c["tau"] for c in record["cells"]} == {0.01, 0.05}
    assert (out / "sweep.png").stat().st_size > 0
    (out / "sweep.png").unlink()
    status, record = _json(capsys, ["plot", str(out), "--force"])
    assert (out / "sweep.png").is_file()


def test_units_in_the_cli_summary_robot_and_toml(capsys):
    assert main(["simulate", "ex2-s2", "--t-final", "0.2"]) == 0
    text = capsys.readouterr().out
    assert "N·m" in text.split("fault rmse")[1].splitlines()[0]
    assert "rad/s" in text.split("state rmse")[1].splitlines()[0]
    _status, record = _json(capsys, ["simulate", "ex2-s2", "--t-final", "0.2"])
    assert record["units"]["tau1"] == "N·m"


def test_units_in_the_leaderboard():
    from tsfault.bench.cases import fault_unit, resolve_case
    from tsfault.bench.leaderboard import _table

    assert resolve_case("ex2-s2").fault_unit == "N·m"
    assert resolve_case(str(ROOT / "examples" / "dc_motor_s2.toml")).fault_unit == "V"
    assert fault_unit(("a", "b"), {"a": "N", "b": "V"}) == "N/V"
    assert fault_unit(("a",), {}) == ""
    head = _table([], unit="N·m")
    assert "fault RMSE max [N·m]" in head and "bias [N·m]" in head


def test_report_times_say_what_they_are():
    """The report's times: the reproduction's own wall time, and the loops' run and compile
    times summed over the cases, said to be summed over the processes when there are several
    (the sum of two workers' run times can exceed the wall time)."""
    from tsfault.report.reproduction import headline

    summary = [
        {"case": "a", "status": "ok", "wall_time_s": 1.5, "compile_time_s": 20.0},
        {"case": "b", "status": "ok", "wall_time_s": 2.5, "compile_time_s": 0.25},
    ]
    rows = dict(headline(summary, elapsed_s=12.0, jobs=2))
    assert rows["Wall time of this reproduction"] == "12.0 s (2 process(es))"
    assert rows["Simulation loops' run time, all cases (summed over the processes)"] == "4.0 s"
    assert rows["Compiling or loading the loops, all cases (summed over the processes)"] == "20.2 s"
    assert not any("Simulated wall time" in k for k in rows)


def test_a_run_reports_its_compile_time_apart(capsys):
    _status, record = _json(capsys, ["simulate", "ex1-luenberger", "--t-final", "0.05"])
    assert record["compile_time_s"] >= 0.0 and record["wall_time_s"] >= 0.0


def test_detect_warns_when_a_noise_free_threshold_is_above_the_fault():
    from types import SimpleNamespace

    import numpy as np

    from tsfault.bench.detect import threshold_warnings

    thresholds = {"abs": {"values": [0.75, 0.1]}, "cusum": {"values": [9.0, 9.0]}}
    record = {"settings": {"residual": "fault"}, "thresholds": thresholds}
    faulty = SimpleNamespace(mu=np.array([[0.0, 0.0], [0.5, 0.5]]))
    quiet = SimpleNamespace(process_noise=None, measurement_noise=None)
    (text,) = threshold_warnings(record, faulty, ("u1", "u2"), quiet)
    assert "u1 (0.75) is above the fault itself (max |μ| = 0.5)" in text
    noisy = SimpleNamespace(process_noise=SimpleNamespace(power=1e-5), measurement_noise=None)
    assert threshold_warnings(record, faulty, ("u1", "u2"), noisy) == []


def test_a_pd_controller_kind_is_shown_the_expression_law(tmp_path):
    from tsfault.config import load_config
    from tsfault.errors import ConfigError

    source = Path(__file__).resolve().parents[1] / "examples" / "pendulum_affine_s2ts.toml"
    text = source.read_text(encoding="utf-8").replace('kind = "expression"', 'kind = "pd"')
    path = tmp_path / "pd.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=r'PD law is written as kind = "expression"'):
        load_config(path)
