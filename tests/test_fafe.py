"""FAFE (fast adaptive fault estimation): the compiled estimator against its textbook LTI form,
the LMI certificate rebuilt in numpy, refusals (robot, non-minimum phase, explicit step) and a
TOML run."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.linalg import expm

from tsfault.config import ConfigError, load_config, run_config
from tsfault.design.fafe_lmi import design_fafe, invariant_zeros
from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.estimators import registry
from tsfault.estimators.fafe import FastAdaptiveFaultEstimator as FAFE
from tsfault.examples import paper_example1 as ex1
from tsfault.examples import paper_example2 as ex2
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm
from tsfault.sim.simulate import Scenario, bind, simulate
from tsfault.sim.specialise import specialise

x1, x2, u = sp.symbols("x1 x2 u")
A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 1.0]])  # C B = 1, invariant zero at -1
LINEAR = NonlinearPlant("linear", (x1, x2), (u,), (x2, -2 * x1 - 3 * x2 + u), (x1 + x2,))
MODEL = TSModel.linear(A, B, C, name="linear")
L_GAIN = np.array([[[1.0], [0.5]]])
F_GAIN = np.array([[1.0]])


@pytest.fixture
def registered():
    """The kind is built in: the registry and the TOML reader know it."""
    assert registry.get(FAFE.kind) is FAFE
    yield FAFE


def _scenario(method: str, dt: float, t_final: float = 0.5) -> Scenario:
    fault = FaultProfile(1, (FaultTerm("constant", 0, 2.0, t_on=0.0),))
    return Scenario(x0=(0.3, -0.2), t_final=t_final, dt=dt, method=method, fault=fault)


@pytest.mark.parametrize("form", ["nonlinear", "ts"])
def test_linear_plant_equals_numpy_euler_recursion(form):
    est = FAFE(LINEAR, MODEL, L_GAIN, F_GAIN, gamma=50.0, sigma=2.0, form=form, dt=1e-3)
    sc = _scenario("euler", 1e-3)
    xhat0 = np.array([0.0, 0.1])
    r = simulate(LINEAR, sc, estimator=est, xhat0=xhat0)
    assert r.status == "ok"
    # independent: plant and estimator as one numpy Euler recursion (integrated fault law)
    L, F, g, s = L_GAIN[0], F_GAIN, 50.0, 2.0
    x, xh, zeta = np.array(sc.x0), xhat0.copy(), np.zeros(1)
    ey0 = C @ xh - C @ x
    for k in range(r.t.shape[0]):
        ey = C @ xh - C @ x
        fhat = -g * F @ (ey - ey0 + s * zeta)
        assert np.allclose(r.xhat[k], xh, rtol=0, atol=1e-10)
        assert np.allclose(r.muhat[k], fhat, rtol=0, atol=1e-10)
        x, xh, zeta = (
            x + sc.dt * (A @ x + B @ np.array([2.0])),
            xh + sc.dt * (A @ xh + B @ fhat - L @ ey),
            zeta + sc.dt * ey,
        )


def test_integrated_law_is_the_derivative_law_of_the_source():
    """RK4 of the estimator against expm of the textbook form f̂' = −Γ F (e_y' + σ e_y)."""
    g, s, L = 50.0, 2.0, L_GAIN[0]
    est = FAFE(LINEAR, MODEL, L_GAIN, F_GAIN, gamma=g, sigma=s, form="ts", dt=1e-3)
    sc = _scenario("rk4", 1e-3)
    xhat0 = np.array([0.0, 0.1])
    r = simulate(LINEAR, sc, estimator=est, xhat0=xhat0)
    # z = [x, x̂, f̂, 1]: x' = A x + B μ, x̂' = A x̂ + B f̂ − L C (x̂ − x),
    # f̂' = −Γ F (C (x̂' − x') + σ C (x̂ − x)), μ = 2
    Z = np.zeros((6, 6))
    Z[0:2, 0:2], Z[0:2, 5] = A, 2.0 * B[:, 0]
    Z[2:4, 0:2], Z[2:4, 2:4], Z[2:4, 4] = L @ C, A - L @ C, B[:, 0]
    dex = Z[2:4] - Z[0:2]  # e' = x̂' − x' as a row map of z
    Z[4] = -g * (F_GAIN @ C @ dex)[0] - g * s * np.concatenate([-C[0], C[0], [0.0, 0.0]])
    z0 = np.concatenate([sc.x0, xhat0, [0.0, 1.0]])
    for k in (100, 250, 500):
        zt = expm(Z * r.t[k]) @ z0
        np.testing.assert_allclose(r.xhat[k], zt[2:4], rtol=0, atol=1e-8)
        np.testing.assert_allclose(r.muhat[k], zt[4:5], rtol=0, atol=1e-7)
    assert abs(r.muhat[-1, 0] - 2.0) < 0.05  # and it converges to the fault


def test_lmi_certificate_rebuilt_in_numpy():
    model = ex1.ts_model_published()
    sigma, alpha = 2.0, 0.5
    d = design_fafe(model, sigma=sigma, alpha=alpha)
    P, F, Cm = d.P, d.F, model.C[0]
    B1 = model.B[0]
    assert np.isclose(np.linalg.norm(F @ Cm @ B1, 2), 1.0)  # max_i ||F C B_i||: b = (1, 0.65)
    assert np.all(np.linalg.eigvalsh(P) > 0)
    for i in range(model.n_rules):
        Ai, Bi = model.A[i], model.B[i]
        b = float(Bi[0, 0] / B1[0, 0])
        assert np.max(np.abs(Bi.T @ P - b * F @ Cm)) <= 1e-8  # B_i^T P = b_i F C
        W = P @ d.gains[i]
        top = P @ Ai - W @ Cm
        top = top + top.T + 2 * alpha * P
        off = (b - sigma) * P @ B1 - Ai.T @ P @ B1 + Cm.T @ W.T @ B1
        blk = np.block([[top, off], [off.T, -2 * b * B1.T @ P @ B1]])
        assert np.linalg.eigvalsh(blk)[-1] < 0
    # one rule, b = 1: the block of METHODS.md (b) exactly
    d1 = design_fafe(MODEL, sigma=3.0, alpha=0.3)
    P, W = d1.P, d1.P @ d1.gains[0]
    top = P @ A - W @ C
    off = (1 - 3.0) * P @ B - A.T @ P @ B + C.T @ W.T @ B
    blk = np.block([[top + top.T + 0.6 * P, off], [off.T, -2 * B.T @ P @ B]])
    assert np.linalg.eigvalsh(blk)[-1] < 0
    assert np.max(np.abs(B.T @ P - d1.F @ C)) <= 1e-8


def test_robot_and_non_minimum_phase_plants_are_refused():
    reason = FAFE.applies_to(ex2.plant(), ex2.ts_model_published())
    assert reason is not None and "rank(C B_i)" in reason and "C B = 0" in reason
    with pytest.raises(NotApplicableError, match="rank"):
        FAFE.default(ex2.plant(), ex2.ts_model_published(), None)
    nmp = TSModel.linear(A, B, np.array([[-1.0, 1.0]]))  # zero at +1
    assert np.allclose(invariant_zeros(A, B, np.array([[-1.0, 1.0]])), [1.0])
    assert "minimum-phase" in FAFE.applies_to(LINEAR, nmp)


def test_explicit_step_bound_is_refused_and_would_diverge():
    with pytest.raises(InvalidValueError, match=r"dt·Γ·max_i \|\|F C B_i\|\| = 3 >= 2"):
        FAFE(LINEAR, MODEL, L_GAIN, F_GAIN, gamma=3000.0, dt=1e-3)
    # built for a smaller step, run at 1e-3: simulate refuses the step (the hook below) ...
    est = FAFE(LINEAR, MODEL, L_GAIN, F_GAIN, gamma=3000.0, dt=1e-4)
    with pytest.raises(InvalidValueError, match=r"= 3 >= 2"):
        simulate(LINEAR, _scenario("euler", 1e-3, 0.2), estimator=est, xhat0=(0.0, 0.1))
    # ... because explicit Euler would diverge there, as the check says
    kernel = specialise(LINEAR, estimator=est, controller=None, model=est.model)
    prep = bind(kernel, LINEAR, _scenario("euler", 1e-3, 0.2), estimator=est, controller=None,
                xhat0=(0.0, 0.1))  # fmt: skip
    assert prep.run()[2] != 0  # status: non-finite or bound (check_setup bypassed)
    ok = replace(est, gamma=1500.0, dt=1e-3)  # dt·Γ·||FCB|| = 1.5
    assert simulate(LINEAR, _scenario("euler", 1e-3, 0.2), estimator=ok).status == "ok"
    # the simulate-time hook: limit 2 for Euler, 2.785 for RK4
    refusal, _ = est.check_step(1e-3, "euler")
    assert refusal is not None and "dt·Γ·max_i ||F C B_i|| = 3 >= 2" in refusal
    assert est.check_step(9e-4, "rk4") == (None, None)  # 2.7 < 2.785
    assert est.check_step(1e-3, "rk4")[0] is not None


def test_default_does_not_look_at_the_fault():
    plant, model = ex1.plant(), ex1.ts_model_published()
    sc = Scenario(x0=(0.1, 0.5), fault=ex1.fault_profile("constant"))
    a = FAFE.default(plant, model, sc)
    b = FAFE.default(plant, model, replace(sc, fault=ex1.fault_profile("time-varying")))
    assert np.array_equal(a.gains, b.gains) and a.gamma == b.gamma == 1e3
    # F normalised to max_i ||F C B_i|| = 1 (C B_1 = 3): the fault loop's rate is Γ = 1e3 1/s
    assert a.step_ratio() < 2.0 and np.allclose(a.F, [[1.0 / 3.0]])


TOML = """
name = "fafe-toml"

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
kind = "fafe"
design = {{ alpha = 0.5 }}
gamma = {gamma}
sigma = 2.0
dt = 1e-3

[simulation]
t_final = 4.0
dt = 1e-3
x0 = [0.2, 0.0]
eval_window = [2.0, 4.0]
"""


def _write(tmp_path: Path, **kw) -> Path:
    path = tmp_path / "fafe.toml"
    path.write_text(TOML.format(**{"output": "2*x1 + x2", "gamma": 500.0, **kw}))
    return path


def test_runs_from_a_toml_config(registered, tmp_path):
    metrics = run_config(_write(tmp_path))
    assert metrics["status"] == "ok"
    assert metrics["fault_rmse"][0] < 0.05


def test_toml_refusals_name_the_reason(registered, tmp_path):
    with pytest.raises(ConfigError, match=r"does not apply.*rank\(C B_1\) = 0"):
        load_config(_write(tmp_path, output="x1"))  # C B = 0
    with pytest.raises(ConfigError, match="explicit integration of the fault loop diverges"):
        run_config(_write(tmp_path, gamma=5000.0))
