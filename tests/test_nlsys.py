"""A plant from a control.NonlinearIOSystem: numerical Jacobians, a python-control log and the
estimate from it, against the symbolic TOML plant of the same pendulum."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from tsfault.config import load_config
from tsfault.errors import (
    InvalidValueError,
    MissingDependencyError,
    NotApplicableError,
    ShapeError,
)
from tsfault.estimators.inverse_observer import (
    NonlinearInverseObserver,
    TSInverseObserver,
    design_56,
)
from tsfault.interop.nlsys import (
    REL_STEP,
    central_jacobian,
    estimate_nlsys,
    simulate_nlsys,
    ts_model_from_nlsys,
)
from tsfault.model.membership import triangular_partition
from tsfault.model.premise import Premise
from tsfault.sim.estimate import estimate_from_data
from tsfault.sim.signals import FaultProfile, FaultTerm

control = pytest.importorskip("control")  # the [control] extra, installed by [test]

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pendulum_affine_s2ts.toml"
PARAMS = {"g_l": 9.81, "d": 0.5}  # the example's parameters
OPTIONS = {"alpha": 2.0, "margin": 1e-3, "cond_weight": 1e-3}  # its [estimator] design
FAULT = FaultProfile(
    1,
    (
        FaultTerm("constant", amplitude=1.0, t_on=3.0),
        FaultTerm("sine", amplitude=0.5, omega=2.0, t_on=6.0, t_ref=6.0),
    ),
)


def _f(t, x, u, params):
    return [x[1], -params["g_l"] * np.sin(x[0]) - params["d"] * x[1] + u[0]]


def _h(t, x, u, params):
    return [x[0]]


def _pendulum(**kw):
    return control.nlsys(_f, _h, states=["theta", "omega"], inputs=["u"], outputs=["angle"],
                         params=PARAMS, name="pendulum", **kw)  # fmt: skip


@pytest.fixture(scope="module")
def both():
    cfg = load_config(EXAMPLE)
    nm = ts_model_from_nlsys(_pendulum(), cfg.model.premise, cfg.ts.linearisation.operating_points)
    return cfg, nm


def test_central_differences_of_a_cubic_are_exact_to_rounding():
    """f = z^3: the central difference is 3 z^2 + h^2, with h = REL_STEP max(|z|, 1)."""
    for z in (0.3, 40.0):
        got = central_jacobian(lambda v: v**3, np.array([z]), [1.0])[0, 0]
        h = REL_STEP * max(z, 1.0)
        assert abs(got - (3 * z**2 + h**2)) < 1e-9 * 3 * z**2


def test_numerical_jacobians_match_the_symbolic_plant(both):
    cfg, nm = both
    for key in ("A", "B", "C", "affine"):  # measured: 3e-10, 2e-11, 0, 7e-10
        np.testing.assert_allclose(getattr(nm.model, key), getattr(cfg.model, key), atol=1e-6)
    assert nm.model.is_affine and nm.linearisation.kept
    assert nm.model.state_names == ("theta", "omega") and nm.model.output_names == ("angle",)


def test_the_log_and_the_estimate_match_the_symbolic_path(both):
    cfg, nm = both
    t = np.arange(0.0, 8.0 + 5e-4, 1e-3)
    u = 9.81 * np.sin(0.9) + np.sin(0.7 * t)  # open loop, about theta = 0.9 rad
    log = simulate_nlsys(nm.system, t, u, x0=[0.9, 0.0], fault=FAULT)
    k = 4000  # the log obeys the symbolic plant: x' = f(x, u + mu) by central differences
    dx = (log.x[k + 1] - log.x[k - 1]) / (t[k + 1] - t[k - 1])
    np.testing.assert_allclose(dx, cfg.plant.rhs(log.x[k], log.u[k] + log.mu[k]), atol=1e-4)
    ours = TSInverseObserver(nm.model, design_56(nm.model, OPTIONS, "nlsys").gains)
    theirs = TSInverseObserver(cfg.model, design_56(cfg.model, OPTIONS, "toml").gains)
    a = estimate_nlsys(nm, ours, log)
    b = estimate_from_data(cfg.plant, theirs, log.t, log.u, log.y, x=log.x, mu=log.mu)
    assert a.status == "ok" and b.status == "ok"
    np.testing.assert_allclose(a.muhat, b.muhat, atol=1e-6)  # measured 2e-10
    late = t >= 4.0
    rmse = float(np.sqrt(np.mean((a.muhat[late] - log.mu[late]) ** 2)))
    assert rmse < 0.2  # faults of 1 and 0.5; measured 0.119 (the 7-rule model's error)


def test_refusals_name_what_is_wrong(both):
    cfg, nm = both
    premise, pts = cfg.model.premise, cfg.ts.linearisation.operating_points
    with pytest.raises(InvalidValueError, match="ts_model_from_statespace"):
        ts_model_from_nlsys(control.ss([[-1.0]], [[1.0]], [[1.0]], 0), premise, pts)
    with pytest.raises(InvalidValueError, match=r"expected a control\.NonlinearIOSystem"):
        ts_model_from_nlsys(object(), premise, pts)
    static = control.nlsys(None, lambda t, x, u, p: u, inputs=1, outputs=1, name="gain")
    with pytest.raises(InvalidValueError, match="gain: has no states"):
        ts_model_from_nlsys(static, premise, pts)
    with pytest.raises(ShapeError, match=r"operating_points has shape \(7, 3\); expected \(7, 2\)"):
        ts_model_from_nlsys(_pendulum(), premise, np.zeros((7, 3)))
    short = control.nlsys(lambda t, x, u, p: [x[1]], _h, states=2, inputs=1, outputs=1, name="s")
    with pytest.raises(ShapeError, match=r"dynamics\(t, x, u\) returned shape \(1,\); expected"):
        ts_model_from_nlsys(short, premise, pts)
    feed = control.nlsys(_f, lambda t, x, u, p: [x[0] + u[0]], states=2, inputs=1, outputs=1,
                         params=PARAMS, name="feed")  # fmt: skip
    with pytest.raises(NotApplicableError, match="no feed-through"):
        ts_model_from_nlsys(feed, premise, pts)
    offset = control.nlsys(_f, lambda t, x, u, p: [np.sin(x[0])], states=2, inputs=1, outputs=1,
                           params=PARAMS, name="offset")  # fmt: skip
    with pytest.raises(NotApplicableError, match=r"offset h\(x_i\) - C_i x_i"):
        ts_model_from_nlsys(offset, premise, pts)
    other = Premise.grid(("phi",), (triangular_partition("phi", [0.0, 1.0]),))
    with pytest.raises(InvalidValueError, match="expressions in the state names"):
        ts_model_from_nlsys(_pendulum(), other, np.zeros((2, 2)))
    s2 = NonlinearInverseObserver(cfg.plant, cfg.model, design_56(cfg.model, OPTIONS, "t").gains)
    log = simulate_nlsys(nm.system, [0.0, 1e-3, 2e-3], np.zeros(3), x0=[0.9, 0.0])
    with pytest.raises(InvalidValueError, match="runs the plant's symbolic f"):
        estimate_nlsys(nm, s2, log)


def test_without_python_control_the_error_names_the_extra(both, monkeypatch):
    cfg, nm = both
    monkeypatch.setitem(sys.modules, "control", None)  # import control now raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'tsfault\[control\]'"):
        ts_model_from_nlsys(nm.system, cfg.model.premise, cfg.ts.linearisation.operating_points)


def test_simulating_a_nonlinear_io_system_directly_points_to_the_bridge():
    from tsfault.sim.simulate import Scenario, simulate

    with pytest.raises(InvalidValueError, match=r"tsfault\.interop\.nlsys"):
        simulate(_pendulum(), Scenario(x0=(0.9, 0.0), t_final=0.1, dt=1e-3))
    with pytest.raises(InvalidValueError, match="plant_from_statespace"):
        simulate(control.ss([[-1.0]], [[1.0]], [[1.0]], 0), Scenario(x0=(1.0,), t_final=0.1))
