"""The compiled loop against independent computations on small systems."""

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.errors import ShapeError
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm, NoiseSpec, step_fault
from tsfault.sim.simulate import Scenario, simulate

x1, x2, u, t = sp.symbols("x1 x2 u t")
A = np.array([[0.0, 1.0], [-2.0, -0.3]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
LINEAR = NonlinearPlant("linear", (x1, x2), (u,), (x2, -2 * x1 - 0.3 * x2 + u), (x1,))


@pytest.mark.parametrize(("method", "order"), [("euler", 1), ("rk4", 4)])
def test_integrators_converge_at_their_order(method, order):
    exact = expm(A * 2.0) @ np.array([1.0, 0.0])
    errs = []
    for dt in (2e-2, 1e-2):
        r = simulate(LINEAR, Scenario(x0=(1, 0), t_final=2.0, dt=dt, method=method))
        errs.append(np.max(np.abs(r.x[-1] - exact)))
    observed = math.log2(errs[0] / errs[1])
    assert abs(observed - order) < 0.3, (errs, observed)


def test_nonlinear_plant_matches_solve_ivp():
    pend = NonlinearPlant("pendulum", (x1, x2), (u,), (x2, -9.8 * sp.sin(x1) - 0.1 * x2 + u), (x1,))
    r = simulate(pend, Scenario(x0=(1.0, 0.0), t_final=3.0, dt=1e-3))
    ref = solve_ivp(
        lambda _t, s: [s[1], -9.8 * math.sin(s[0]) - 0.1 * s[1]],
        (0, 3),
        [1.0, 0.0],
        rtol=1e-11,
        atol=1e-12,
    )
    np.testing.assert_allclose(r.x[-1], ref.y[:, -1], atol=1e-8)


def test_fault_enters_as_u_plus_mu():
    fault = FaultProfile(1, (FaultTerm("constant", 0, 2.0, t_on=0.0),))
    r = simulate(LINEAR, Scenario(x0=(0, 0), t_final=1.0, dt=1e-3, fault=fault))
    # x' = A x + B (0 + 2): exact solution from the augmented exponential
    M = np.zeros((3, 3))
    M[:2, :2] = A
    M[:2, 2] = B[:, 0] * 2.0
    exact = (expm(M * 1.0) @ np.array([0, 0, 1.0]))[:2]
    np.testing.assert_allclose(r.x[-1], exact, atol=1e-10)
    np.testing.assert_allclose(r.mu[:, 0], 2.0)


def test_step_fault_switches_on_the_grid():
    fault = step_fault(20.0, 3.0)
    r = simulate(LINEAR, Scenario(x0=(0, 0), t_final=4.0, dt=1e-2, fault=fault))
    k3 = round(3.0 / 1e-2)
    assert r.mu[k3 - 1, 0] == 0.0 and r.mu[k3, 0] == 20.0
    np.testing.assert_allclose(r.mu[:, 0], fault.values(r.t)[:, 0])


def test_one_rule_observer_equals_linear_observer():
    model = TSModel.linear(A, B, C)
    K = np.array([[[3.0], [2.0]]])
    obs = TSLuenbergerObserver(model, K)
    sc = Scenario(x0=(1.0, -0.5), t_final=2.0, dt=1e-3)
    r = simulate(LINEAR, sc, estimator=obs, xhat0=(0.0, 0.0))
    # joint linear system [x; xhat]' with u = 0: xhat' = A xhat - K (C xhat - C x)
    Kf = K[0]
    J = np.block([[A, np.zeros((2, 2))], [Kf @ C, A - Kf @ C]])
    exact = expm(J * 2.0) @ np.array([1.0, -0.5, 0.0, 0.0])
    np.testing.assert_allclose(r.xhat[-1], exact[2:], atol=1e-9)
    np.testing.assert_allclose(r.x[-1], exact[:2], atol=1e-9)
    assert np.all(np.isnan(r.muhat))


def test_pdc_and_expression_controllers_agree():
    model = TSModel.linear(A, B, C)
    K = np.array([[[-1.0, -2.0]]])
    sc = Scenario(x0=(1.0, 0.0), t_final=2.0, dt=1e-3)
    r1 = simulate(
        LINEAR,
        sc,
        controller=PDCController(K, feedback="state"),
        estimator=TSLuenbergerObserver(model, np.zeros((1, 2, 1))),
    )
    law = ExpressionController((-1.0 * x1 - 2.0 * x2,), (x1, x2), t, feedback="state")
    r2 = simulate(LINEAR, sc, controller=law)
    np.testing.assert_allclose(r1.x, r2.x, atol=1e-12)
    exact = expm((A + B @ K[0]) * 2.0) @ np.array([1.0, 0.0])
    np.testing.assert_allclose(r1.x[-1], exact, atol=1e-9)


def test_divergence_is_reported_not_raised():
    unstable = NonlinearPlant("blowup", (x1,), (u,), (x1**2,), (x1,))
    r = simulate(unstable, Scenario(x0=(1.0,), t_final=2.0, dt=1e-3))
    assert r.status == "diverged" and r.diverged
    assert r.diverged_at is not None and 0.9 < r.diverged_at < 1.01  # blows up at t = 1
    assert "x1" in r.message
    assert np.all(np.isfinite(r.x))


def test_noise_is_band_limited_white_noise():
    spec = NoiseSpec(power=0.001, sample_time=1e-3, channels=(1,))
    rng = np.random.default_rng(1)
    w = spec.samples(100.0, 2, rng)
    assert np.all(w[:, 0] == 0)
    np.testing.assert_allclose(np.var(w[:, 1]), 0.001 / 1e-3, rtol=0.03)


def test_noise_is_seeded():
    spec = NoiseSpec(power=0.001, sample_time=1e-2, channels=(0, 1))
    sc = Scenario(x0=(0, 0), t_final=1.0, dt=1e-3, process_noise=spec, seed=7)
    a = simulate(LINEAR, sc)
    b = simulate(LINEAR, sc)
    c = simulate(LINEAR, Scenario(x0=(0, 0), t_final=1.0, dt=1e-3, process_noise=spec, seed=8))
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.allclose(a.x, c.x)


def test_bad_shapes_are_named():
    with pytest.raises(ShapeError, match=r"x0 has shape \(3,\); expected \(2,\)"):
        simulate(LINEAR, Scenario(x0=(1, 2, 3)))
    model = TSModel.linear(A, B, C)
    with pytest.raises(ShapeError, match="observer gains K"):
        TSLuenbergerObserver(model, np.zeros((1, 2, 2)))


def test_nan_is_reported_as_diverged():
    sq = NonlinearPlant("sqrt", (x1,), (u,), (-sp.sqrt(x1),), (x1,))
    r = simulate(sq, Scenario(x0=(0.5,), t_final=3.0, dt=1e-2))  # x1 = (sqrt(.5) - t/2)^2 hits 0
    assert r.diverged and "non-finite values in state x1" in r.message


def test_leaving_the_declared_region_is_measured_not_fatal():
    from tsfault.metrics import summarise

    drift = NonlinearPlant("drift", (x1,), (u,), (1 + 0 * x1 + u,), (x1,), bounds=((-1.0, 1.0),))
    r = simulate(drift, Scenario(x0=(0.0,), t_final=3.0, dt=1e-3))
    assert r.status == "ok"
    m = summarise(r, case="drift", window=(0.0, 3.0))
    assert abs(m["region_exit_t"] - 1.0) < 2e-3
    assert abs(m["outside_region_s"] - 2.0) < 5e-3


def test_division_by_zero_in_the_plant_is_divergence_not_an_exception():
    # x' = 1/x at x = 0: 1/0 is IEEE inf in the compiled loop, reported as diverged
    pole = NonlinearPlant("pole", (x1,), (u,), (1 / x1 + 0 * u,), (x1,))
    r = simulate(pole, Scenario(x0=(0.0,), t_final=0.1, dt=1e-3, method="euler"))
    assert r.diverged and r.diverged_at == pytest.approx(1e-3)
