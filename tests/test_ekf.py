"""The augmented extended Kalman filter (kind "ekf"): against the Kalman–Bucy filter of an LTI
plant integrated independently, its tuning rebuilt in numpy, refusals, and a TOML run on the
robot of Example 2."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.linalg import solve_continuous_are

from tsfault.config import load_config
from tsfault.config.load import build_setup
from tsfault.control.pdc import ExpressionController
from tsfault.design import ekf_tuning as tun
from tsfault.errors import ConfigError, InvalidValueError, NotApplicableError, ShapeError
from tsfault.estimators import registry
from tsfault.estimators.ekf import ExtendedKalmanFilter as EKF
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm, NoiseSpec
from tsfault.sim.simulate import Scenario, prepare, simulate

x1, x2, u, t = sp.symbols("x1 x2 u t")
A = np.array([[0.0, 1.0], [-2.0, -0.3]])
B = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.5]])
LINEAR = NonlinearPlant("linear", (x1, x2), (u,), (x2, -2 * x1 - 0.3 * x2 + u), (x1 + 0.5 * x2,))
MODEL = TSModel.linear(A, B, C)
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def ekf_kind():
    """The kind is built in: the registry and the TOML reader know it."""
    assert registry.get(EKF.kind) is EKF
    yield


def _scenario(dt=1e-3, t_final=2.0):
    fault = FaultProfile(
        1, (FaultTerm("constant", 0, 0.8, t_on=0.5), FaultTerm("sine", 0, 0.5, t_on=1.0, omega=3.0))
    )
    return Scenario(
        x0=(0.4, -0.2),
        t_final=t_final,
        dt=dt,
        method="euler",
        fault=fault,
        process_noise=NoiseSpec(1e-3, 1e-2, (0, 1)),
        measurement_noise=NoiseSpec(1e-4, 1e-2, (0,)),
        seed=3,
    )


def _run_lti(sc, est, fault_model, extra):
    """Run ``est`` on the LTI plant under a state-feedback law; its recorded states, u, y, μ̂
    and the textbook matrices ``F``, ``C̄``, ``B̄``, ``Q``, ``z0`` and the fault model."""
    law = ExpressionController((-0.5 * x1 + 0.3 * sp.sin(2 * t),), (x1, x2), t, feedback="state")
    xhat0 = (0.1, 0.0)
    prep = prepare(LINEAR, sc, estimator=est, controller=law, xhat0=xhat0)
    S, Rec, status, *_ = prep.run()
    assert status == 0
    k = prep.kernel
    fm = tun.FaultModel(fault_model, 1, extra.get("omega", 0.0))
    F, Cbar = tun.augment(A, B, C, fm)
    Bbar = np.vstack([B, np.zeros((fm.size, 1))])
    Q = tun.full_q(est.Q_x, fm.G() @ est.Q_f @ fm.G().T)
    z0 = np.concatenate([xhat0, np.zeros(fm.size)])
    signals = (k.signal(Rec, "u"), k.signal(Rec, "y"), k.signal(Rec, "muhat"))
    return (k.block(S, "xs"), *signals, F, Cbar, Bbar, Q, z0, fm)


def _textbook(F, Bbar, Cbar, Q, R, P0, z0, U, Y, dt, alpha):
    """Kalman–Bucy filter of the LTI system, explicit Euler in numpy (Riccati form)."""
    Ri = np.linalg.inv(R)
    z, P = z0.copy(), P0.copy()
    Z, Ps = [z.copy()], [P.copy()]
    for k in range(U.shape[0] - 1):
        K = P @ Cbar.T @ Ri
        dz = F @ z + Bbar @ U[k] + K @ (Y[k] - Cbar @ z)
        dP = F @ P + P @ F.T + Q - P @ Cbar.T @ Ri @ Cbar @ P + 2 * alpha * P
        z, P = z + dt * dz, P + dt * dP
        Z.append(z.copy())
        Ps.append(P.copy())
    return np.array(Z), np.array(Ps)


@pytest.mark.parametrize(
    ("fault_model", "extra"),
    [("random-walk", {}), ("integrated-random-walk", {"alpha": 0.3}), ("harmonic", {"omega": 3.0})],
)
def test_equals_the_kalman_bucy_filter_of_the_lti_plant(fault_model, extra):
    sc = _scenario()
    est = EKF.build(
        LINEAR,
        MODEL,
        None,
        name="ekf",
        premise_source="state",
        scenario=sc,
        fault_model=fault_model,
        form="continuous",
        **extra,
    )
    assert est.sample_time is None
    xs, U, Y, muhat, F, Cbar, Bbar, Q, z0, fm = _run_lti(sc, est, fault_model, extra)
    Z, Ps = _textbook(F, Bbar, Cbar, Q, est.R, est.P0, z0, U, Y, sc.dt, extra.get("alpha", 0.0))
    N = 2 + fm.size
    np.testing.assert_allclose(xs[:, :N], Z, rtol=0, atol=1e-10)
    np.testing.assert_allclose(muhat[:, 0], Z[:, 2], rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.covariance(xs), Ps, rtol=1e-10, atol=1e-12)
    # the Q and R the scenario gave: intensities = noise powers; R from the measurement noise
    np.testing.assert_array_equal(est.Q_x, 1e-3 * np.eye(2))
    np.testing.assert_array_equal(est.R, [[1e-4]])


def _textbook_cd(F, Bbar, Cbar, Q, Rd, P0, z0, U, Y, dt, every, alpha):
    """Continuous–discrete Kalman filter of the LTI system in numpy: explicit Euler prediction
    of ``z`` and ``P`` between samples, the Joseph-form update at every ``every``-th step."""
    z, P = z0.copy(), P0.copy()
    Z, Ps = [], []
    eye = np.eye(F.shape[0])
    for k in range(U.shape[0]):
        if k % every == 0:
            K = P @ Cbar.T @ np.linalg.inv(Cbar @ P @ Cbar.T + Rd)
            z = z + K @ (Y[k] - Cbar @ z)
            A_ = eye - K @ Cbar
            P = A_ @ P @ A_.T + K @ Rd @ K.T
        Z.append(z.copy())
        Ps.append(P.copy())
        dz = F @ z + Bbar @ U[k]
        dP = F @ P + P @ F.T + Q + 2 * alpha * P
        z, P = z + dt * dz, P + dt * dP
    return np.array(Z), np.array(Ps)


@pytest.mark.parametrize(
    ("fault_model", "extra"),
    [("random-walk", {}), ("integrated-random-walk", {"alpha": 0.3}), ("harmonic", {"omega": 3.0})],
)
def test_equals_the_continuous_discrete_kalman_filter_of_the_lti_plant(fault_model, extra):
    sc = _scenario()
    est = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state", scenario=sc,
                    fault_model=fault_model, **extra)  # fmt: skip
    # the default form; the sample time is the measurement noise's (1e-2 s: every 10 steps)
    assert est.form == "continuous-discrete" and est.sample_time == 1e-2
    xs, U, Y, muhat, F, Cbar, Bbar, Q, z0, fm = _run_lti(sc, est, fault_model, extra)
    Rd = est.R / est.sample_time
    Z, Ps = _textbook_cd(F, Bbar, Cbar, Q, Rd, est.P0, z0, U, Y, sc.dt, 10, extra.get("alpha", 0))
    N = 2 + fm.size
    np.testing.assert_allclose(xs[:, :N], Z, rtol=0, atol=1e-10)
    np.testing.assert_allclose(muhat[:, 0], Z[:, 2], rtol=0, atol=1e-10)
    np.testing.assert_allclose(est.covariance(xs), Ps, rtol=1e-10, atol=1e-12)
    # the update changes the estimate only at the samples: between them z follows the model
    jumps = np.abs(np.diff(xs[:, 2])) > 0
    assert jumps.any()


def test_sample_time_must_fit_the_step():
    sc = _scenario()
    est = EKF.build(LINEAR, MODEL, None, name="e", premise_source="state", sample_time=2.5e-3)
    with pytest.raises(InvalidValueError, match=r"sample_time 0.0025 s must be a whole multiple"):
        prepare(LINEAR, sc, estimator=est)
    with pytest.raises(InvalidValueError, match="form = 'continuous-discrete' only"):
        EKF.build(LINEAR, MODEL, None, name="e", premise_source="state", form="continuous",
                  sample_time=1e-2)  # fmt: skip
    with pytest.raises(InvalidValueError, match="discrete measurement update"):
        simulate(LINEAR, Scenario(x0=(0.0, 0.0), t_final=0.1, method="radau"), estimator=est)


def test_design_rebuilt_in_numpy():
    params = {
        "fault_model": "integrated-random-walk",
        "fault_bandwidth": 6.0,
        "Q_x": [1e-3, 1e-3],
        "R": [1e-4],
    }
    d = EKF.design(LINEAR, MODEL, params, {"alpha": 0.0})
    assert d.gains.shape == (0, 2, 1)
    Qx, Qf, R, P0 = (np.asarray(d.params[k]) for k in ("Q_x", "Q_f", "R", "P0"))
    fm = tun.FaultModel("integrated-random-walk", 1)
    F, Cb = tun.augment(A, B, C, fm)
    Q = np.zeros((4, 4))
    Q[:2, :2] = Qx
    Q[3, 3] = Qf[0, 0]  # the noise drives the chain's last state f'
    # P0 is the stabilising solution of the filter's algebraic Riccati equation
    np.testing.assert_allclose(P0, solve_continuous_are(F.T, Cb.T, Q, R), rtol=1e-8)
    res = F @ P0 + P0 @ F.T + Q - P0 @ Cb.T @ np.linalg.solve(R, Cb @ P0)
    assert np.abs(res).max() < 1e-9 * np.abs(P0).max()
    assert np.linalg.eigvalsh(P0).min() > 0
    K = P0 @ Cb.T @ np.linalg.inv(R)
    assert np.linalg.eigvals(F - K @ Cb).real.max() < 0
    # Q_f's rule: |1 - T(j 6)| = 1/sqrt(2) for the fault-to-estimate transfer, written here
    # as plant (sI - A)^-1 B followed by the filter (sI - A_cl)^-1 K C
    s = 6.0j
    plant = C @ np.linalg.solve(s * np.eye(2) - A, B)
    T = fm.H() @ np.linalg.solve(s * np.eye(4) - (F - K @ Cb), K)[2:] @ plant
    assert abs(1 - T[0, 0]) == pytest.approx(1 / np.sqrt(2), rel=1e-6)
    est = EKF.build(
        LINEAR,
        MODEL,
        d.gains,
        name="ekf",
        premise_source="state",
        fault_model="integrated-random-walk",
        **d.params,
    )
    text = est.certificate(d.result)
    assert "plant Jacobian at the origin: observable" in text and "P0 =" in text
    assert "Q_f = q ρ D_u (B̃ᵀ B̃)⁻¹ D_u" in text and "RK4 needs dt <" in text


def test_noise_rules():
    # no noise: Q_x = 0 and the common scale of Q_f, R, P0 fixed by max diag P0 = 1
    est = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state")
    assert np.diag(est.P0).max() == pytest.approx(1.0)
    assert not est.Q_x.any()
    # exact outputs with process noise: R_jj = (C Q_x C^T)_jj T_s^2
    sc = Scenario(x0=(0.0, 0.0), process_noise=NoiseSpec(1e-3, 1e-2, (0, 1)))
    est = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state", scenario=sc)
    np.testing.assert_allclose(est.R, [[1e-3 * (1 + 0.25) * 1e-4]], rtol=1e-14)
    np.testing.assert_array_equal(est.Q_x, 1e-3 * np.eye(2))
    # the sample time of the continuous-discrete form: the process noise's
    assert est.sample_time == 1e-2
    # a Kalman–Bucy filter too fast for the explicit step is refused, with the step it needs
    stiff = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state", scenario=sc,
                      R=[1e-12], form="continuous")  # fmt: skip
    refusal, warning = stiff.check_step(1e-4, "rk4")
    assert re.search(r"explicit rk4 needs dt < .* \(dt = 0.0001 s\)", refusal) and warning is None
    assert est.check_step(1e-4, "rk4") == (None, None)
    # the continuous-discrete form with the same R: the fast gains are in the discrete update,
    # and the prediction's rate is 2 max |λ(F)| (here 2 sqrt(2)), far below the step's limit
    cd = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state", scenario=sc,
                   R=[1e-12])  # fmt: skip
    assert cd.check_step(1e-4, "rk4") == (None, None)
    assert "prediction's covariance ODE" in cd.check_step(1.0, "euler")[0]
    with pytest.raises(InvalidValueError, match="prediction's covariance ODE"):  # simulate's
        simulate(LINEAR, replace(sc, dt=1.0, method="euler"), estimator=cd)


BLIND = NonlinearPlant("blind", (x1, x2), (u,), (-x1, -x2 + u), (x1,))


def test_unobservable_fault_is_refused(ekf_kind, tmp_path):
    model = TSModel.linear([[-1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    reason = EKF.applies_to(BLIND, model)
    assert reason is not None and "not observable" in reason and "0" in reason
    with pytest.raises(NotApplicableError, match="not observable"):
        EKF.default(BLIND, model, Scenario(x0=(0.0, 0.0)))
    text = """
[plant]
states = ["x1", "x2"]
inputs = ["u"]
[plant.equations]
x1 = "-x1"
x2 = "-x2 + u"
[plant.outputs]
y = "x1"
[[premise]]
variable = "x1"
centres = [-1, 1]
[ts]
method = "given"
A = [[[-1.0, 0.0], [0.0, -1.0]], [[-1.0, 0.0], [0.0, -1.0]]]
B = [[[0.0], [1.0]], [[0.0], [1.0]]]
C = [[1.0, 0.0]]
[estimator]
kind = "ekf"
design = {}
[simulation]
x0 = [0.0, 0.0]
"""
    path = tmp_path / "blind.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"does not apply to this plant.*not observable"):
        load_config(path)


def test_bad_parameters_are_refused():
    with pytest.raises(InvalidValueError, match=r"harmonic.*omega"):
        EKF.build(LINEAR, MODEL, None, name="e", premise_source="state", fault_model="harmonic")
    with pytest.raises(ShapeError, match=r"Q_x has shape \(3,\); expected \(2, 2\)"):
        EKF.build(LINEAR, MODEL, None, name="e", premise_source="state", Q_x=[1, 2, 3])
    with pytest.raises(InvalidValueError, match="R is not positive definite"):
        EKF.build(LINEAR, MODEL, None, name="e", premise_source="state", R=[0.0])
    with pytest.raises(InvalidValueError, match="takes no gains"):
        EKF.build(LINEAR, MODEL, np.ones((1, 2, 1)), name="e", premise_source="state")


def test_runs_from_toml_on_the_robot(ekf_kind, tmp_path):
    text = (EXAMPLES / "paper_example2_s2.toml").read_text(encoding="utf-8")
    head, rest = text.split("\n[estimator]", 1)
    tail = rest[rest.index("\n[simulation]") :]
    est = """
[estimator]
kind = "ekf"
fault_model = "integrated-random-walk"
Q_x = [1e-3, 1e-3, 1e-3, 1e-3]
R = [1e-9, 1e-9]
fault_bandwidth = 10.0
design = { alpha = 0.0 }
"""
    path = tmp_path / "ex2_ekf.toml"
    path.write_text(head + est + tail, encoding="utf-8")
    setup = build_setup(path, t_final=4.0)
    assert isinstance(setup.estimator, EKF) and setup.estimator.fault_model.startswith("integ")
    assert "Q_f = q ρ D_u (B̃ᵀ B̃)⁻¹ D_u" in setup.design()
    r = simulate(
        setup.plant,
        setup.scenario,
        estimator=setup.estimator,
        controller=setup.controller,
        xhat0=setup.xhat0,
    )
    assert r.status == "ok", r.message
    late = r.t > 3.5  # faults 50 sin(2(t-3)) and 50(1 - exp(-4(t-3))) from t = 3
    err = np.sqrt(np.mean((r.muhat[late] - r.mu[late]) ** 2, axis=0))
    assert np.all(err < 5.0), err


def test_continuous_discrete_filter_on_recorded_data_and_online():
    """The same update in the three loops: closed loop, data mode and the online step (Euler,
    one sample per step, so the recorded u and y are exactly what the closed loop used)."""
    from tsfault.sim.estimate import estimate_from_data
    from tsfault.sim.online import OnlineEstimator

    sc = replace(_scenario(dt=1e-2, t_final=1.0), method="euler")
    est = EKF.build(LINEAR, MODEL, None, name="ekf", premise_source="state", scenario=sc)
    assert est.sample_time == 1e-2
    law = ExpressionController((-0.5 * x1 + 0.3 * sp.sin(2 * t),), (x1, x2), t, feedback="state")
    r = simulate(LINEAR, sc, estimator=est, controller=law, xhat0=(0.1, 0.0))
    assert r.status == "ok"
    d = estimate_from_data(LINEAR, est, r.t, r.u, r.y, x=r.x, xhat0=(0.1, 0.0), method="euler")
    np.testing.assert_allclose(d.muhat, r.muhat, rtol=0, atol=1e-12)
    online = OnlineEstimator(LINEAR, est, dt=1e-2, xhat0=(0.1, 0.0), method="euler")
    steps = [online.step(r.u[k], r.y[k], x=r.x[k]) for k in range(r.t.size)]
    np.testing.assert_allclose([m for _, m in steps], r.muhat, rtol=0, atol=1e-12)
    with pytest.raises(InvalidValueError, match="must be equal to the step"):
        OnlineEstimator(LINEAR, est, dt=5e-3)


def test_default_p0_adds_the_prior_of_the_declared_bounds():
    """P0 of the continuous–discrete default = the stationary covariance + diag((hi − lo)²/12)
    on the states, scaled together with Q_f and R when there is no noise (max diag P0 = 1);
    the Kalman–Bucy form keeps the stationary P0 (its Riccati ODE would be stiff)."""
    bounded = replace(LINEAR, bounds=((-1.0, 1.0), (-4.0, 2.0)))
    cd = EKF.build(bounded, MODEL, None, name="ekf", premise_source="state")
    kb = EKF.build(bounded, MODEL, None, name="ekf", premise_source="state", form="continuous")
    r = cd.R[0, 0] / kb.R[0, 0]  # the ratio of the two common scales
    np.testing.assert_allclose(cd.Q_f, r * kb.Q_f, rtol=1e-9)
    extra = cd.P0 - r * kb.P0  # = c · blkdiag(diag(2²/12, 6²/12), 0), c > 0 the common scale
    c = extra[0, 0] / (2.0**2 / 12)
    want = np.diag([2.0**2 / 12, 6.0**2 / 12, 0.0]) * c
    assert c > 0
    np.testing.assert_allclose(extra, want, rtol=0, atol=1e-9 * np.abs(cd.P0).max())
    assert any("declared bounds" in h for h in cd.how)
    assert np.diag(cd.P0).max() == pytest.approx(1.0)


def test_two_tanks_default_does_not_diverge(tmp_path):
    """examples/two_tanks_s2.toml with kind = "ekf": x̂(0) is 0.1 m off on both levels. With
    the stationary P0 (σ of h2 about 3e-5 m: 'known' from a long noise-free run) the first
    update moved the fault estimate by about 1800 m³/s and h1 by 63 m, and the run stopped
    non-finite at t = 0.072 s. With the bounds' prior it runs, and x̂ converges."""
    text = (EXAMPLES / "two_tanks_s2.toml").read_text(encoding="utf-8")
    text = text.replace('kind = "s2"\ndesign = { alpha = 2.0 }\ntau = 0.005',
                        'kind = "ekf"\ndesign = {}').replace("t_final = 10.0", "t_final = 2.0")
    text = text.replace("eval_window = [4.0, 10.0]", "eval_window = [1.0, 2.0]")
    assert 'kind = "ekf"' in text
    path = tmp_path / "tanks_ekf.toml"
    path.write_text(text, encoding="utf-8")
    setup = build_setup(load_config(path))
    r = simulate(setup.plant, setup.scenario, estimator=setup.estimator,
                 controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
    assert r.status == "ok", r.message
    assert np.all(np.abs(r.xhat[-1] - r.x[-1]) < 0.02), (r.xhat[-1], r.x[-1])
