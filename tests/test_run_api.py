"""tsfault.run -> Run (metrics, to_pandas with units, plot(ax=), save) and read_run; the plot
functions' ax=; to_time_response's named signals; OnlineEstimator.from_config; the
notebook-style tutorial, executed."""

from __future__ import annotations

import runpy
from pathlib import Path

import matplotlib
import numpy as np
import pytest

import tsfault
from tsfault.errors import InvalidValueError, ShapeError

matplotlib.use("Agg")
pd = pytest.importorskip("pandas")
control = pytest.importorskip("control")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def robot():
    return tsfault.run("ex2-s2", t_final=0.5)


def test_run_has_metrics_and_a_frame_with_units(robot):
    assert isinstance(robot, tsfault.Run)
    assert robot.metrics["case"] == "ex2-s2" and robot.metrics["status"] == "ok"
    df = robot.to_pandas()
    assert df.index.name == "t" and df.shape[0] == robot.result.t.size
    units = df.attrs["units"]
    assert units["t"] == "s" and units["mu_tau1"] == "N·m" and units["muhat_tau2"] == "N·m"
    assert units["x3"] == "rad/s" and units["q1"] == "rad"
    np.testing.assert_array_equal(df["muhat_tau1"].to_numpy(), robot.result.muhat[:, 0])
    with pytest.raises(TypeError):
        robot.metrics["case"] = "other"  # read-only, as read_run's


def test_plot_returns_a_figure_and_draws_on_given_axes(robot):
    import matplotlib.pyplot as plt

    fig = robot.plot()
    assert len(fig.axes) == 2 and "N·m" in fig.axes[0].get_ylabel()
    own, axes = plt.subplots(2, 1)
    assert robot.plot(ax=axes) is own
    assert axes[1].lines  # drawn on the caller's axes
    with pytest.raises(ShapeError, match="expected 2 matplotlib Axes"):
        robot.plot(ax=axes[0])
    states = robot.plot(kind="states")
    assert len(states.axes) == 4 and "rad/s" in states.axes[2].get_ylabel()
    plt.close("all")


def test_save_and_read_run_give_the_same_run(robot, tmp_path):
    out = robot.save(tmp_path / "r", every=1)
    again = tsfault.read_run(out)
    assert type(again) is type(robot) and again.path == out
    assert again.metrics["fault_rmse"] == robot.metrics["fault_rmse"]  # both read-only tuples
    a, b = robot.to_pandas(), again.to_pandas()
    assert list(a.columns) == list(b.columns) and b.attrs["units"] == a.attrs["units"]
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), rtol=1e-9, atol=1e-12)
    assert again.plot() is not None


def test_unknown_override_is_named():
    with pytest.raises(InvalidValueError, match="t_finale"):
        tsfault.run("ex1-luenberger", t_finale=1.0)


def test_time_response_carries_the_estimates_as_named_signals(robot):
    from tsfault.interop.control import to_time_response

    resp = to_time_response(robot.result)
    labels = resp.output_labels
    for name in ("q1", "xhat1", "xhat4", "tau1", "mu_tau2", "muhat_tau1", "muhat_tau2"):
        assert name in labels
    np.testing.assert_array_equal(resp.outputs[labels.index("xhat3")], robot.result.xhat[:, 2])
    np.testing.assert_array_equal(
        resp.outputs[labels.index("muhat_tau2")], robot.result.muhat[:, 1]
    )
    frame = resp.to_pandas()
    assert "muhat_tau1" in frame.columns


def test_online_from_config_recovers_the_premises_from_the_outputs(robot):
    """The robot's premise states are its measured joint angles: from_config makes the file's
    premise_source = 'state' run on (u, y) alone, and gives the estimates of the whole
    recording run with the true states (estimate_from_data)."""
    from tsfault import OnlineEstimator, estimate_from_data

    online = OnlineEstimator.from_config(ROOT / "examples" / "paper_example2_s2.toml")
    assert online.premise_source == "output"
    r = robot.result
    n = 400
    got = np.array([online.step(r.u[k], r.y[k])[1] for k in range(n)])
    est = online._estimator  # the file's estimator, premises from the state
    ref = estimate_from_data(
        online._plant, est, r.t[:n], r.u[:n], r.y[:n], x=r.x[:n], xhat0=online._xhat0
    )
    np.testing.assert_allclose(got, ref.muhat, rtol=1e-9, atol=1e-9)


def test_online_from_config_names_the_way_out_when_the_outputs_do_not_measure_premises():
    path = ROOT / "examples" / "mass_spring_damper_s2.toml"
    with pytest.raises(InvalidValueError) as info:
        tsfault.OnlineEstimator.from_config(path)
    text = str(info.value)
    assert 'premise_source = "estimate"' in text and "premise_source='output'" in text
    online = tsfault.OnlineEstimator.from_config(path, premise_source="estimate")
    assert online.premise_source == "estimate"
    for _ in range(20):
        xhat, muhat = online.step(np.zeros(1), np.zeros(1))
    assert np.all(np.isfinite(xhat)) and np.all(np.isfinite(muhat))


def test_the_tutorial_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(ROOT / "docs" / "tutorials" / "python_api.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "N·m" in out and "premises from: output" in out
