"""An estimator on a plain log: columns, premises without recorded states, resampling and a
window counted from the log's start."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tsfault.app.recording import estimate_log
from tsfault.app.resolve import resolve
from tsfault.app.runner import run_setup
from tsfault.cli import main
from tsfault.config.data import DataSpec
from tsfault.errors import DataColumnError, DataTimeError, InvalidValueError
from tsfault.metrics import fault_errors
from tsfault.sim.premise_check import output_states

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _write(path: Path, cols: dict[str, np.ndarray], *, delim: str = ",") -> Path:
    names = list(cols)
    rows = np.column_stack([cols[n] for n in names])
    lines = [delim.join(names)] + [delim.join(f"{v:.12g}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def robot():
    """ex2-s2 on 3 s at dt = 1 ms: the closed loop and its plain t, u, y."""
    setup = resolve("ex2-s2").setup(t_final=3.0, dt=1e-3, method="euler")
    result, metrics = run_setup(setup, case="ex2-s2")
    return setup, result, metrics


def test_robot_premises_come_from_its_outputs_exactly_as_from_its_states(robot, tmp_path):
    setup, res, _ = robot
    assert output_states(setup.plant, setup.estimator.model.premise.variables) == {
        0: (0, 1.0, 0.0),
        1: (1, 1.0, 0.0),
    }
    base = {"t": res.t, "tau1": res.u[:, 0], "tau2": res.u[:, 1], "q1": res.y[:, 0]}
    plain = _write(tmp_path / "plain.csv", {**base, "q2": res.y[:, 1]})
    full = _write(tmp_path / "full.csv", {**base, "q2": res.y[:, 1], **{
        f"x{j + 1}": res.x[:, j] for j in range(4)}})  # fmt: skip
    a = estimate_log(setup, plain, method="euler")
    b = estimate_log(setup, full, method="euler")
    assert (a.premise_source, b.premise_source) == ("output", "state") and not a.warnings
    np.testing.assert_allclose(a.result.muhat, b.result.muhat, rtol=1e-9, atol=1e-9)
    assert np.all(np.isnan(a.result.x))  # no recorded states are invented
    # the replay of the closed loop: the fault estimate of the run itself
    err = np.abs(a.result.muhat - res.muhat)[res.t >= 1.0]
    assert err.max() < 1e-4 * np.abs(res.muhat).max()


def test_columns_mapping_an_offset_log_and_the_window_from_its_start(robot, tmp_path):
    setup, res, metrics = robot
    cols = {"time": res.t + 100.0, "a": res.u[:, 0], "b": res.u[:, 1], "c": res.y[:, 0],
            "d": res.y[:, 1], "mu1": res.mu[:, 0], "mu2": res.mu[:, 1]}  # fmt: skip
    path = _write(tmp_path / "offset.csv", cols, delim=";")
    spec = DataSpec(columns={"t": "time", "tau1": "a", "u2": "b", "q1": "c", "y2": "d"})
    rec = estimate_log(setup, path, spec=spec, method="euler")
    lo, hi = setup.eval_window
    assert rec.window == pytest.approx((100 + lo, 100 + hi))
    got = fault_errors(rec.result, rec.window)["fault_rmse"]
    np.testing.assert_allclose(got, metrics["fault_rmse"], rtol=1e-3)
    with pytest.raises(DataColumnError, match="'speed' is not a channel"):
        estimate_log(setup, path, spec=DataSpec(columns={"speed": "a"}))
    with pytest.raises(DataTimeError, match="starts after the log ends"):
        estimate_log(setup, path, spec=replace(spec, eval_window=(5.0, 6.0)))


def test_a_window_cut_by_less_than_one_sample_step_is_not_warned_about(robot, tmp_path):
    setup, res, _ = robot
    hi = setup.eval_window[1]
    assert hi == pytest.approx(res.t[-1])  # the window ends with the run

    def log(keep):
        cols = {"t": res.t[keep], "u1": res.u[keep, 0], "u2": res.u[keep, 1],
                "y1": res.y[keep, 0], "y2": res.y[keep, 1]}  # fmt: skip
        return _write(tmp_path / "log.csv", cols)

    # one sample in 7 (the stride trajectory.csv uses by default): ends 4 ms before hi
    strided = estimate_log(setup, log(slice(None, None, 7)), method="euler")
    assert res.t[::7][-1] < hi and strided.window[1] == pytest.approx(res.t[::7][-1])
    assert not [w for w in strided.warnings if "window" in w]
    # ... but its step is 7 dt, and the estimate is not the closed loop's: said once
    assert [w for w in strided.warnings if "times the case's dt" in w] == [
        "the log's step 0.007 s is 7 times the case's dt 0.001 s: the estimator integrates at "
        "the log's step, so its estimate differs from a run at dt (a tsfault run written with "
        "--every 1 replays at its own step)"
    ]
    # a log that stops half a second early: the window is cut, with a warning
    short = estimate_log(setup, log(res.t <= hi - 0.5), method="euler")
    assert short.window[1] == pytest.approx(hi - 0.5)
    assert any("window is cut" in w for w in short.warnings)


def test_an_irregular_log_needs_resample_and_then_estimates_as_well(robot, tmp_path):
    setup, res, metrics = robot
    keep = np.sort(np.r_[0, np.random.default_rng(1).choice(res.t.size - 2, 2000, False) + 1,
                         res.t.size - 1])  # fmt: skip
    cols = {"t": res.t[keep], "u1": res.u[keep, 0], "u2": res.u[keep, 1],
            "y1": res.y[keep, 0], "y2": res.y[keep, 1], "mu1": res.mu[keep, 0],
            "mu2": res.mu[keep, 1]}  # fmt: skip
    path = _write(tmp_path / "gappy.csv", cols)
    with pytest.raises(DataTimeError, match="--resample"):
        estimate_log(setup, path)
    rec = estimate_log(setup, path, spec=DataSpec(resample=1e-3), method="euler")
    got = fault_errors(rec.result, rec.window)["fault_rmse"]
    assert np.all(np.asarray(got) < 1.1 * np.asarray(metrics["fault_rmse"]) + 0.05)


def test_premises_not_from_outputs_fall_back_to_the_estimate_with_a_warning(tmp_path, capsys):
    target = resolve(str(EXAMPLES / "mass_spring_damper_s2.toml"))
    setup = target.setup(t_final=6.0, dt=1e-3)
    res, metrics = run_setup(setup, case="msd")
    path = _write(tmp_path / "msd.csv", {"t": res.t, "u": res.u[:, 0], "y": res.y[:, 0],
                                         "mu": res.mu[:, 0]})  # fmt: skip
    rec = estimate_log(setup, path)
    assert rec.premise_source == "estimate" and "x̂" in rec.warnings[0]
    got = fault_errors(rec.result, rec.window)["fault_rmse"][0]
    assert abs(got - metrics["fault_rmse"][0]) < 0.1 * metrics["fault_rmse"][0]
    with pytest.raises(InvalidValueError, match="not an affine function of one output"):
        estimate_log(setup, path, spec=DataSpec(premise_source="output"))
    with pytest.raises(DataColumnError, match="needs the recorded states"):
        estimate_log(setup, path, spec=DataSpec(premise_source="state"))
    # the command line: the same run, its warning on stderr
    args = ["estimate", str(EXAMPLES / "mass_spring_damper_s2.toml"), "--data", str(path)]
    assert main([*args, "--eval-window", "4,6"]) == 0
    captured = capsys.readouterr()
    assert "tsfault: warning: the log has no states" in captured.err
    assert main([*args, "--columns", "u=nope"]) == 1  # an error in the data (status 1)
    assert "names a column the log does not have" in capsys.readouterr().err


def test_a_data_table_in_the_configuration(tmp_path):
    from tsfault.config import load_config
    from tsfault.errors import ConfigError

    text = (EXAMPLES / "mass_spring_damper_s2.toml").read_text()
    good = tmp_path / "good.toml"
    good.write_text(text + '\n[data]\ncolumns = { u = "force" }\nresample = 0.01\n'
                    'premise_source = "estimate"\neval_window = [1, 2]\n')  # fmt: skip
    spec = load_config(good).data
    assert dict(spec.columns) == {"u": "force"} and spec.resample == 0.01
    assert spec.premise_source == "estimate" and spec.eval_window == (1.0, 2.0)
    merged = spec.merged(DataSpec(columns={"y": "pos"}, premise_source="auto"))
    assert dict(merged.columns) == {"u": "force", "y": "pos"}
    assert merged.premise_source == "estimate"
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\n[data]\npremise = "output"\n')
    with pytest.raises(ConfigError, match="unknown key 'premise' in \\[data\\]"):
        load_config(bad)
