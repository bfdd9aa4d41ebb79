"""SMO-EOI (sliding-mode observer, equivalent output injection): the compiled estimator
against a numpy Euler recursion, the LMI certificate rebuilt in numpy, refusals (robot,
non-minimum phase), the chattering warning and a TOML run."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from tsfault.config import ConfigError, load_config, run_config
from tsfault.design.smo_eoi_lmi import design_smo_eoi
from tsfault.errors import NotApplicableError
from tsfault.estimators import registry
from tsfault.estimators.smo_eoi import ChatterWarning
from tsfault.estimators.smo_eoi import EquivalentInjectionObserver as EOI
from tsfault.examples import paper_example1 as ex1
from tsfault.examples import paper_example2 as ex2
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm
from tsfault.sim.simulate import Scenario, simulate

x1, x2, u = sp.symbols("x1 x2 u")
A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 1.0]])  # C B = 1, invariant zero at -1
LINEAR = NonlinearPlant("linear", (x1, x2), (u,), (x2, -2 * x1 - 3 * x2 + u), (x1 + x2,))
MODEL = TSModel.linear(A, B, C, name="linear")
L_GAIN = np.array([[[1.0], [0.5]]])
F_GAIN = np.array([[[1.0]]])


@pytest.fixture
def registered():
    """The kind is built in: the registry and the TOML reader know it."""
    assert registry.get(EOI.kind) is EOI
    yield EOI


def _scenario(dt: float, t_final: float = 0.5) -> Scenario:
    fault = FaultProfile(1, (FaultTerm("constant", 0, 2.0, t_on=0.0),))
    return Scenario(x0=(0.3, -0.2), t_final=t_final, dt=dt, method="euler", fault=fault)


@pytest.mark.parametrize("form", ["nonlinear", "ts"])
def test_linear_plant_equals_numpy_euler_recursion(form):
    rho, delta = 5.0, 0.05
    est = EOI(LINEAR, MODEL, L_GAIN, F_GAIN, rho=rho, delta=delta, form=form, dt=1e-3)
    sc = _scenario(1e-3)
    xhat0 = np.array([0.0, 0.1])
    r = simulate(LINEAR, sc, estimator=est, xhat0=xhat0)
    assert r.status == "ok"
    L, F = L_GAIN[0], F_GAIN[0]
    x, xh = np.array(sc.x0), xhat0.copy()
    for k in range(r.t.shape[0]):
        ey = C @ xh - C @ x
        s = F @ ey
        nu = -rho * s / (np.linalg.norm(s) + delta)
        assert np.allclose(r.xhat[k], xh, rtol=0, atol=1e-10)
        assert np.allclose(r.muhat[k], nu, rtol=0, atol=1e-10)
        assert np.allclose(est.injection(ey, [1.0]), nu, rtol=0, atol=1e-14)
        x, xh = x + sc.dt * (A @ x + B @ np.array([2.0])), xh + sc.dt * (A @ xh + B @ nu - L @ ey)
    assert abs(r.muhat[-1, 0] - 2.0) < 0.2  # ν tracks the fault (boundary-layer bias)


def test_lmi_certificate_rebuilt_in_numpy():
    model = ex1.ts_model_published()
    alpha = 0.5
    d = design_smo_eoi(model, alpha=alpha)
    P, Cm = d.P, model.C[0]
    # normalised: max_i ||F_i C B_i|| = 1 (here rule 1: B_2 = 0.65 B_1)
    assert np.isclose(np.linalg.norm(d.F[0] @ Cm @ model.B[0], 2), 1.0)
    assert np.allclose(d.F[1], 0.65 * d.F[0])
    assert np.all(np.linalg.eigvalsh(P) > 0)
    for i in range(model.n_rules):
        assert np.max(np.abs(P @ model.B[i] - Cm.T @ d.F[i].T)) <= 1e-8
        X = P @ model.A[i] - P @ d.gains[i] @ Cm
        assert np.linalg.eigvalsh(X + X.T + 2 * alpha * P)[-1] < 0


def test_robot_and_non_minimum_phase_plants_are_refused():
    reason = EOI.applies_to(ex2.plant(), ex2.ts_model_published())
    assert reason is not None and "rank(C B_i) = rank(B_i) = 2" in reason and "C B = 0" in reason
    with pytest.raises(NotApplicableError, match="rank"):
        EOI.default(ex2.plant(), ex2.ts_model_published(), None)
    nmp = TSModel.linear(A, B, np.array([[-1.0, 1.0]]))  # zero at +1
    assert "minimum-phase" in EOI.applies_to(LINEAR, nmp)


def test_chattering_check_warns():
    with pytest.warns(ChatterWarning, match=r"= 10 >= 2.*delta >= 0.005"):
        est = EOI(LINEAR, MODEL, L_GAIN, F_GAIN, rho=10.0, delta=1e-3, dt=1e-3)
    assert est.chatter_ratio() == pytest.approx(10.0)
    assert ">= 2" in est.certificate()
    assert est.check_step(1e-4, "euler") == (None, None)  # ratio 1 at the step actually used
    refusal, warning = est.check_step(3e-4, "rk4")  # ratio 3 >= 2.785
    assert refusal is None and "chatters" in warning


def test_default_does_not_look_at_the_fault():
    plant, model = ex1.plant(), ex1.ts_model_published()
    sc = Scenario(x0=(0.1, 0.5), fault=ex1.fault_profile("constant"))
    a = EOI.default(plant, model, sc)  # and emits no warning (warnings are errors here)
    b = EOI.default(plant, model, replace(sc, fault=ex1.fault_profile("time-varying")))
    assert np.array_equal(a.gains, b.gains) and a.rho == b.rho == 30.0
    assert a.delta == b.delta == 1e-2 and a.chatter_ratio() < 2.0
    slow = EOI.default(plant, model, replace(sc, dt=1e-3))  # δ grows with the step
    assert slow.delta > 1e-2 and slow.chatter_ratio() == pytest.approx(1.0)


TOML = """
name = "smo-eoi-toml"

[plant]
states = ["x1", "x2"]
inputs = ["u"]
parameters = {{ c = 0.5 }}
bounds = {{ x1 = [-1.5, 1.5], x2 = [-1.5, 1.5] }}

[plant.equations]
x1 = "x2"
x2 = "-x1 - c*x2 - 0.1*x1**3 + u"

[plant.outputs]
y = "{output}"

[ts]
method = "sector"

[[fault]]
shape = "constant"
amplitude = 0.5
t_on = 1.0

[estimator]
kind = "smo-eoi"
design = {{ alpha = 0.5 }}
rho = 2.0
delta = 0.01
dt = 1e-3

[simulation]
t_final = 4.0
dt = 1e-3
x0 = [0.2, 0.0]
eval_window = [2.0, 4.0]
"""


def _write(tmp_path: Path, **kw) -> Path:
    path = tmp_path / "smo_eoi.toml"
    path.write_text(TOML.format(**{"output": "2*x1 + x2", **kw}))
    return path


def test_runs_from_a_toml_config(registered, tmp_path):
    metrics = run_config(_write(tmp_path))
    assert metrics["status"] == "ok"
    assert metrics["fault_rmse"][0] < 0.05


def test_toml_refusal_names_the_reason(registered, tmp_path):
    with pytest.raises(ConfigError, match=r"does not apply.*rank\(C B_1\) = 0"):
        load_config(_write(tmp_path, output="x1"))  # C B = 0
