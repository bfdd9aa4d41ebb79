"""pandas and python-control bridges: named columns, time-last responses, a state-space plant
that simulates like control.input_output_response in open loop, clear errors."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from tsfault.errors import InvalidValueError, MissingDependencyError, ShapeError
from tsfault.interop.control import plant_from_statespace, to_time_response
from tsfault.sim.signals import FaultProfile, FaultTerm
from tsfault.sim.simulate import Scenario, simulate

control = pytest.importorskip("control")  # the [control] extra, installed by [test]
pd = pytest.importorskip("pandas")  # the [pandas] extra, installed by [test]

A = [[0.0, 1.0], [-2.0, -0.5]]
B = [[0.0], [1.0]]
C = [[1.0, 0.0]]
X0 = (1.0, -0.5)
FAULT = FaultProfile(1, (FaultTerm("sine", amplitude=2.0, omega=3.0, phase=0.4),))


@pytest.fixture(scope="module")
def open_loop():
    sys_ = control.ss(A, B, C, 0.0)
    plant = plant_from_statespace(sys_)
    result = simulate(plant, Scenario(x0=X0, t_final=4.0, dt=1e-3, fault=FAULT))
    return sys_, result


def test_statespace_plant_matches_input_output_response(open_loop):
    sys_, result = open_loop
    assert result.status == "ok"
    t = np.asarray(result.t)
    # u = 0 in open loop, so the plant is driven by the fault alone: v = u + μ
    v = FAULT.values(t)[:, 0]
    ref = control.input_output_response(
        sys_, t, v, X0, return_states=True, solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12}
    )
    np.testing.assert_allclose(result.x, ref.states.T, atol=1e-6)
    np.testing.assert_allclose(result.y, ref.outputs.reshape(1, -1).T, atol=1e-6)


def test_scipy_statespace_gives_the_same_plant():
    from scipy.signal import StateSpace

    a = plant_from_statespace(StateSpace(A, B, C, [[0.0]]))
    b = plant_from_statespace(control.ss(A, B, C, 0.0))
    x, u = np.array([0.3, -1.2]), np.array([0.7])
    np.testing.assert_allclose(a.rhs(x, u), np.array(A) @ x + np.array(B) @ u)
    np.testing.assert_allclose(a.rhs(x, u), b.rhs(x, u))
    assert [str(s) for s in a.states] == ["x1", "x2"]


def test_statespace_refusals():
    with pytest.raises(InvalidValueError, match="D has shape \\(1, 1\\) and nonzero"):
        plant_from_statespace(control.ss(A, B, C, 1.0))
    with pytest.raises(InvalidValueError, match="discrete-time"):
        plant_from_statespace(control.ss(A, B, C, 0.0, dt=0.1))
    with pytest.raises(ShapeError, match="expected 2"):
        plant_from_statespace(control.ss(A, B, C, 0.0), state_names=["a"])
    with pytest.raises(InvalidValueError, match="has no matrix A"):
        plant_from_statespace(object())


def test_time_response_is_time_last_and_labelled(open_loop):
    _sys, result = open_loop
    resp = to_time_response(result, title="open loop")
    n_t = result.t.size
    assert resp.time.shape == (n_t,)
    assert resp.states.shape == (2, n_t)
    np.testing.assert_array_equal(resp.states, result.x.T)
    np.testing.assert_array_equal(resp.inputs[0], result.u[:, 0] + result.mu[:, 0])
    assert resp.state_labels == ["x1", "x2"] and resp.input_labels == ["v1"]
    # every other signal is a named output: y first, then u, μ and μ̂ (no x̂: no estimator)
    assert resp.output_labels == ["y1", "u1", "mu1", "muhat1"]
    assert resp.outputs.shape == (4, n_t)
    np.testing.assert_array_equal(resp.outputs[0], result.y[:, 0])
    np.testing.assert_array_equal(resp.outputs[2], result.mu[:, 0])
    assert resp.success


def test_to_pandas_has_named_columns_indexed_by_time(open_loop):
    _sys, result = open_loop
    df = result.to_pandas()
    assert df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), result.t)
    assert list(df.columns) == ["x1", "x2", "u1", "y1", "mu1", "muhat1"]  # no estimator
    np.testing.assert_array_equal(df["x2"].to_numpy(), result.x[:, 1])
    np.testing.assert_array_equal(df["mu1"].to_numpy(), result.mu[:, 0])
    df.iloc[0, 0] = 99.0  # a copy: the result stays as it was
    assert result.x[0, 0] == X0[0]


def test_missing_extra_names_what_to_install(open_loop, monkeypatch):
    _sys, result = open_loop
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'tsfault\[pandas\]'"):
        result.to_pandas()
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(MissingDependencyError, match=r"tsfault\[control\]"):
        to_time_response(result)


def test_declared_names_are_the_columns_of_trajectory_csv_and_the_labels(tmp_path):
    from tsfault.io.trajectory import read_trajectory, write_trajectory

    sys_ = control.ss(A, B, C, 0.0)
    plant = plant_from_statespace(
        sys_, state_names=["pos", "vel"], input_names=["force"], output_names=["meas"]
    )
    result = simulate(plant, Scenario(x0=X0, t_final=0.5, dt=1e-3, fault=FAULT))
    df = result.to_pandas()
    assert list(df.columns) == ["pos", "vel", "force", "meas", "mu_force", "muhat_force"]
    cols = read_trajectory(write_trajectory(result, tmp_path / "trajectory.csv"))
    assert list(cols) == ["t", *df.columns]  # the CSV reads back under the same names
    for name in df.columns:
        np.testing.assert_allclose(cols[name], df[name].to_numpy(), rtol=1e-9, atol=1e-12)
    resp = to_time_response(result)
    assert resp.state_labels == ["pos", "vel"]
    assert resp.output_labels == ["meas", "force", "mu_force", "muhat_force"]
