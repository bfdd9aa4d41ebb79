"""The unknown-input observer (kind "uio"): the textbook LTI form integrated independently,
the LMI certificate rebuilt in numpy, refusals with their reasons, a TOML run, and the
default tuning on Example 1."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from tsfault.config import ConfigError, load_config, run_config
from tsfault.control.pdc import PDCController
from tsfault.design.uio_lmi import design_uio_gains, uio_structure
from tsfault.errors import DesignError, InvalidValueError, NotApplicableError, ShapeError
from tsfault.estimators import registry
from tsfault.estimators.uio import UnknownInputObserver, nonlinear_refusal
from tsfault.examples import paper_example1 as ex1
from tsfault.examples import paper_example2 as ex2
from tsfault.metrics import fault_errors
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.estimate import estimate_from_data
from tsfault.sim.online import OnlineEstimator
from tsfault.sim.signals import FaultProfile, FaultTerm
from tsfault.sim.simulate import Scenario, simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
KIND = UnknownInputObserver.kind


@pytest.fixture
def registered():
    """The kind is built in: the registry and the TOML reader know it."""
    assert registry.get(UnknownInputObserver.kind) is UnknownInputObserver
    yield


# -- one-rule linear plants: (m, p) = (1, 2) (C H != I) and (2, 3) (least squares, Cholesky) --
A = np.array([[0.0, 1.0, 0.0], [-2.0, -1.0, 1.0], [0.0, 0.0, -3.0]])
B = np.array([[0.0], [1.0], [0.0]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
X = sp.symbols("x1:4")
U = sp.Symbol("u")
LTI = {
    "m1-p2": dict(
        B=B, C=C, Ko=[[10.0, 0.0], [0.0, 0.0], [0.0, 5.0]], Kc=[[[-1.0, -1.0, 0.0]]],
        fault=[FaultTerm("constant", 0, 1.0, t_on=0.1)],
    ),
    "m2-p3": dict(
        B=np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]),
        C=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [1.0, 1.0, 0.0]]),
        Ko=[[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 0.0]],
        Kc=[[[-2.0, -1.0, 0.0], [0.0, -2.0, 0.0]]],
        fault=[FaultTerm("constant", 0, 1.0, t_on=0.1), FaultTerm("constant", 1, -0.5, t_on=0.2)],
    ),
}  # fmt: skip


def _linear_plant(A, B, C, name="linear") -> NonlinearPlant:
    n, m = B.shape
    us = (U,) if m == 1 else sp.symbols(f"u1:{m + 1}")
    f = tuple(
        sum(A[r, b] * X[b] for b in range(n)) + sum(B[r, a] * us[a] for a in range(m))
        for r in range(n)
    )
    h = tuple(sum(C[j, b] * X[b] for b in range(n)) for j in range(C.shape[0]))
    return NonlinearPlant(name, X[:n], tuple(us), f, h)


@pytest.mark.parametrize("case", list(LTI))
def test_one_rule_equals_the_textbook_lti_uio(case):
    B, C = LTI[case]["B"], LTI[case]["C"]
    Ko, Kc = np.array(LTI[case]["Ko"]), np.array(LTI[case]["Kc"])
    m, p = B.shape[1], C.shape[0]
    plant, model = _linear_plant(A, B, C), TSModel.linear(A, B, C)
    est = UnknownInputObserver(model, Ko, tau=0.01, plant=plant)
    fault = FaultProfile(m, tuple(LTI[case]["fault"]))
    sc = Scenario(x0=(0.3, -0.2, 0.5), t_final=3.0, dt=1e-3, method="euler", fault=fault)
    xhat0 = (0.1, 0.0, -0.1)
    ctrl = PDCController(Kc, feedback="estimate")
    r = simulate(plant, sc, estimator=est, controller=ctrl, xhat0=xhat0)
    assert r.status == "ok"
    # textbook (Chen, Patton & Zhang 1996), from scratch: H = B (CB)^+, T = I - H C, ...
    H = B @ np.linalg.pinv(C @ B)
    T = np.eye(3) - H @ C
    N = T @ A - Ko @ C
    Lg = Ko @ (np.eye(p) - C @ H) + T @ A @ H
    x = np.array(sc.x0)
    y = C @ x
    zeta, w = np.array(xhat0) - H @ y, y.copy()
    for k in range(r.t.shape[0] - 1):
        y = C @ x
        xe = zeta + H @ y  # the exact x̂: the controller, the fault estimate and the record
        u = Kc[0] @ xe
        mu = fault.values(k * sc.dt)[0]
        ydot = (y - w) / est.tau
        muhat = np.linalg.pinv(C @ B) @ (ydot - C @ A @ xe) - u
        for got, want in ((r.x[k], x), (r.y[k], y), (r.u[k], u), (r.muhat[k], muhat),
                          (r.xhat[k], xe)):  # fmt: skip
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
        x = x + sc.dt * (A @ x + B @ (u + mu))
        zeta = zeta + sc.dt * (N @ zeta + Lg @ y)
        w = w + sc.dt * (y - w) / est.tau
    np.testing.assert_allclose(r.xhat[0], xhat0, rtol=0, atol=1e-12)
    # the fault does not enter the error: μ̂ reaches μ once the filter has settled
    np.testing.assert_allclose(r.muhat[-1], r.mu[-1], atol=0.05)
    if case == "m1-p2":  # the nonlinear predictor on a linear plant is the same observer
        rn = simulate(plant, sc, estimator=replace(est, predictor="nonlinear"), controller=ctrl,
                      xhat0=xhat0)  # fmt: skip
        np.testing.assert_allclose(rn.muhat, r.muhat, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rn.xhat, r.xhat, rtol=0, atol=1e-10)
        # online, sample by sample, x̂ = ζ + H y of the fed y: the batch estimate of the record
        batch = estimate_from_data(plant, est, r.t[:200], r.u[:200], r.y[:200], xhat0=xhat0)
        online = OnlineEstimator(plant, est, dt=sc.dt, xhat0=xhat0)
        for k in range(200):
            xe, mh = online.step(r.u[k], r.y[k])
            np.testing.assert_allclose(xe, batch.xhat[k], rtol=0, atol=1e-12)
            np.testing.assert_allclose(mh, batch.muhat[k], rtol=0, atol=1e-12)


def test_lmi_certificate_rebuilt_in_numpy():
    model = ex1.ts_model_published()
    res = design_uio_gains(model, alpha=0.9)
    Rb = np.concatenate(list(model.B), axis=1)
    Cm = model.C[0]
    H = Rb @ np.linalg.pinv(Cm @ Rb)
    T = np.eye(2) - H @ Cm
    np.testing.assert_allclose(res.structure.H, H, atol=1e-12)
    P, K = res.P, res.gains
    assert np.linalg.eigvalsh(P)[0] > 0
    for i in range(model.n_rules):
        assert np.max(np.abs(T @ model.B[i])) < 1e-12  # T B_i = 0
        Ni = T @ model.A[i] - K[i] @ Cm
        blk = P @ Ni + Ni.T @ P + 2 * 0.9 * P
        assert np.linalg.eigvalsh(0.5 * (blk + blk.T))[-1] < 0
        # the plant's zero at -1.89 is a pole of N_i that no gain moves
        assert np.min(np.abs(np.linalg.eigvals(Ni) + 1.89)) < 1e-9
    assert "certified decay rate alpha = 0.9" in res.summary()
    with pytest.raises(DesignError, match=r"invariant zero at -1\.89.*choose alpha < 1\.89"):
        design_uio_gains(model, alpha=2.0)


def test_plants_outside_the_assumptions_are_refused(tmp_path, registered):
    robot = UnknownInputObserver.applies_to(ex2.plant(), ex2.ts_model_published())
    assert "rank(C R̄) = 0 < rank(R̄) = 2" in robot
    # an unstable invariant zero: G(s) = (s - 1) / ((s + 1)(s + 2))
    Az, Bz, Cz = (
        np.array([[0.0, 1.0], [-2.0, -3.0]]),
        np.array([[0.0], [1.0]]),
        np.array([[-1.0, 1.0]]),
    )
    why = UnknownInputObserver.applies_to(None, TSModel.linear(Az, Bz, Cz))
    assert "invariant zero(s) 1" in why and "no unknown-input observer exists" in why
    with pytest.raises(NotApplicableError, match="invariant zero"):
        UnknownInputObserver(TSModel.linear(Az, Bz, Cz), np.zeros((2, 1)))
    # the nonlinear predictor needs y = C x
    model = TSModel.linear(A, B, C)
    bent = NonlinearPlant("bent", X, (U,), _linear_plant(A, B, C).f, (sp.sin(X[0]), X[1] + X[2]))
    assert "linear output" in nonlinear_refusal(bent, model)
    with pytest.raises(NotApplicableError, match="linear output"):
        UnknownInputObserver(model, np.zeros((3, 2)), plant=bent, predictor="nonlinear")
    # x̂ = ζ + H y needs the outputs: estimate(states) alone is refused, estimate_from checks shapes
    est = UnknownInputObserver(model, np.zeros((3, 2)))
    with pytest.raises(InvalidValueError, match="needs the measured outputs"):
        est.estimate(np.zeros((4, 3)))
    with pytest.raises(ShapeError, match=r"outputs \(4, 3\).*\(n_t, 2\)"):
        est.estimate_from(np.zeros((4, 3)), np.zeros((4, 3)))
    # ... and through a TOML file: a double integrator seen by its position (C B = 0)
    text = (
        (EXAMPLES / "mass_spring_damper_s2.toml").read_text().replace('kind = "s2"', 'kind = "uio"')
    )
    text = text.replace('y = "2*x1 + x2"', 'y = "x1"')
    path = tmp_path / "cb0.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"kind = 'uio' does not apply.*rank\(C R̄\) = 0"):
        load_config(path)


def test_runs_from_a_toml_config(tmp_path, registered):
    text = (EXAMPLES / "mass_spring_damper_s2.toml").read_text()
    text = text.replace('kind = "s2"', 'kind = "uio"\npredictor = "nonlinear"')
    path = tmp_path / "msd-uio.toml"
    path.write_text(text, encoding="utf-8")
    metrics = run_config(path, t_final=5.0)
    assert metrics["status"] == "ok"
    assert metrics["fault_rmse"][0] < 0.05  # faults of amplitude 0.5 (and 0.3 from t = 6 s)
    # the former output lag's key is gone (no file in examples/ used it)
    path.write_text(text.replace('kind = "uio"', 'kind = "uio"\ntau_y = 0.001'), encoding="utf-8")
    with pytest.raises(ConfigError, match="tau_y"):
        load_config(path)


def test_default_on_example_1_meets_the_target():
    plant, model = ex1.plant(), ex1.ts_model_published()
    sc = Scenario(x0=tuple(ex1.X0), t_final=10.0, dt=1e-4, fault=ex1.fault_profile("constant"))
    est = UnknownInputObserver.default(plant, model, sc)
    assert est.predictor == "nonlinear" and est.tau == 0.005
    # α = ½ · 1.89 (half the zero's decay); the zero stays a pole of N_i
    assert (
        np.max(np.linalg.eigvals(uio_structure(model).TA[0] - est.gains[0] @ model.C[0]).real)
        < -0.9
    )
    ctrl = PDCController(ex1.PDC_GAINS, feedback="estimate")
    r = simulate(plant, sc, estimator=est, controller=ctrl, xhat0=tuple(ex1.XHAT0))
    assert r.status == "ok"
    assert fault_errors(r)["fault_rmse"][0] <= 0.2
