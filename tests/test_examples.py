"""The paper's examples (§5, Appendix) and the backstepping law, by defining properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from tsfault.control.backstepping import backstepping_tracking_law
from tsfault.errors import ExpressionError, InvalidValueError, ShapeError, UnknownCaseError
from tsfault.examples import paper_example1 as ex1
from tsfault.examples import paper_example2 as ex2

finite = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)

# --------------------------------------------------------------------------------------------
# Example 1
# --------------------------------------------------------------------------------------------


def _ex1_rhs(x, v):
    """(57) written out independently (no noise)."""
    c = math.cos(x[0])
    return np.array(
        [
            (-21.96 + 21.96 * c) * math.sin(x[0]) + (6.1 - 5.55 * c) * x[1] + v / (1.54 - 0.54 * c),
            3 * x[0] + 0.11 * x[1],
        ]
    )


@settings(deadline=None, max_examples=25)
@given(st.floats(-1.5, 1.5), finite, finite, finite)
def test_ex1_plant_matches_equation_57(xa, xb, u, mu):
    p = ex1.plant()
    x = np.array([xa, xb])
    assert np.allclose(p.rhs(x, [u], [mu]), _ex1_rhs(x, u + mu), rtol=1e-12, atol=1e-12)
    assert np.allclose(p.output(x), [3 * xa + 2 * xb], rtol=1e-14, atol=1e-14)


def test_ex1_rule1_reproduces_published_a1_b1():
    derived, published = ex1.ts_model_derived(), ex1.ts_model_published()
    assert np.array_equal(derived.A[0], published.A[0])
    assert np.array_equal(derived.B[0], published.B[0])
    assert np.array_equal(derived.C, published.C)


def test_ex1_derived_rule1_is_the_jacobian_at_the_origin():
    a, b, c = ex1.plant().jacobians([0.0, 0.0], [0.0])
    model = ex1.ts_model_derived()
    assert np.allclose(model.A[0], a, rtol=0, atol=1e-14)
    assert np.allclose(model.B[0], b, rtol=0, atol=1e-14)
    assert np.allclose(model.C[0], c, rtol=0, atol=1e-14)


def test_ex1_rule2_published_vs_derived():
    """A_2[0,0] = -13.98 is -21.96 (2/pi) (cos·sin term dropped); B_2 = 0.6574 printed 0.65."""
    published, derived = ex1.ts_model_published(), ex1.ts_model_derived()
    c88 = math.cos(math.radians(88.0))
    assert round(-21.96 * 2 / math.pi, 2) == published.A[1, 0, 0]
    assert math.isclose(derived.A[1, 0, 0], (-21.96 + 21.96 * c88) * 2 / math.pi, rel_tol=1e-12)
    assert math.isclose(derived.A[1, 0, 1], 6.1 - 5.55 * c88, rel_tol=1e-12)
    assert round(derived.A[1, 0, 1], 4) == published.A[1, 0, 1]
    assert math.isclose(derived.B[1, 0, 0], 1 / (1.54 - 0.54 * c88), rel_tol=1e-12)
    assert abs(derived.B[1, 0, 0] - published.B[1, 0, 0]) < 0.01
    assert np.array_equal(derived.A[1, 1], published.A[1, 1])


@settings(deadline=None, max_examples=25)
@given(finite, finite, finite)
def test_ex1_blended_model_equals_plant_where_exact(xb, u, mu):
    """At x1 = 0, h = (1, 0) and rule 1's substitutions are exact: T–S rhs = plant rhs."""
    p, model, prem = ex1.plant(), ex1.ts_model_derived(), ex1.premise()
    x = np.array([0.0, xb])
    h = prem.weights([abs(x[0])])
    assert np.array_equal(h, [1.0, 0.0])
    assert np.allclose(model.rhs(x, [u], [mu], h=h), p.rhs(x, [u], [mu]), rtol=1e-12, atol=1e-12)
    assert np.allclose(model.output(x, h=h), p.output(x), rtol=1e-14, atol=1e-14)


@settings(deadline=None, max_examples=40)
@given(st.floats(-math.pi / 2, math.pi / 2))
def test_ex1_premise_partition_of_unity_and_symmetric(z):
    prem = ex1.premise()
    h = prem.weights([abs(z)])
    assert np.all(h >= 0) and math.isclose(h.sum(), 1.0, abs_tol=1e-12)
    assert math.isclose(h[0], 1 - abs(z) / (math.pi / 2), abs_tol=1e-12)
    assert np.array_equal(prem.weights([math.pi / 2]), [0.0, 1.0])
    assert prem.variables == ("Abs(x1)",)


def test_ex1_constants():
    assert ex1.PDC_GAINS.shape == (2, 1, 2)
    assert ex1.OBSERVER_GAINS.shape == (2, 2, 1)
    assert ex1.SLIDING_F.shape == (2, 1, 1)
    assert np.array_equal(ex1.PDC_GAINS[1, 0], [12.1769, -11.7884])
    assert np.array_equal(ex1.OBSERVER_GAINS[0, :, 0], [0.340, 0.0854])
    assert ex1.X0.shape == ex1.XHAT0.shape == (2,)
    assert (ex1.BETA, ex1.ETA, ex1.RHO, ex1.TAU, ex1.NOISE_POWER, ex1.T_FINAL) == (
        10.0,
        0.1,
        5.0,
        0.005,
        0.001,
        10.0,
    )
    with pytest.raises(ValueError):
        ex1.PDC_GAINS[0, 0, 0] = 0.0


def test_ex1_faults_are_literal():
    t = np.array([0.0, 2.999, 3.0, 3.25, 7.5, 10.0])
    const = ex1.fault_profile("constant").values(t)[:, 0]
    assert np.array_equal(const, [0, 0, 20, 20, 20, 20])
    tv = ex1.fault_profile("time-varying").values(t)[:, 0]
    assert np.allclose(tv, np.where(t >= 3, 20 * np.sin(np.pi * t), 0.0), atol=1e-12)
    assert math.isclose(tv[3], 20 * math.sin(math.pi * 3.25))  # not sin(pi * 0.25)
    assert tv[3] < 0
    with pytest.raises(UnknownCaseError):
        ex1.fault_profile("ramp").values(t)


# --------------------------------------------------------------------------------------------
# Example 2
# --------------------------------------------------------------------------------------------


def _robot_numpy(x, tau):
    """(58) with the paper's literal s1 s2 + c1 c2 and c1 s2 - s1 c2, solved with numpy."""
    q1, q2, w1, w2 = x
    s1, s2, c1, c2 = math.sin(q1), math.sin(q2), math.cos(q1), math.cos(q2)
    m = np.array([[2.0, s1 * s2 + c1 * c2], [s1 * s2 + c1 * c2, 1.0]])
    c = (c1 * s2 - s1 * c2) * np.array([[0.0, w2], [-w1, 0.0]])
    g = np.array([-2.0 * 9.8 * s1, -9.8 * s2])
    acc = np.linalg.solve(m, np.asarray(tau) - c @ np.array([w1, w2]) - g)
    return np.array([w1, w2, acc[0], acc[1]])


def _minv(q1, q2):
    c = math.cos(q1) * math.cos(q2) + math.sin(q1) * math.sin(q2)
    return np.linalg.inv(np.array([[2.0, c], [c, 1.0]]))


@settings(deadline=None, max_examples=25)
@given(finite, finite, finite, finite, finite, finite)
def test_ex2_plant_matches_numpy_robot(q1, q2, w1, w2, t1, t2):
    x = np.array([q1, q2, w1, w2])
    assert np.allclose(ex2.plant().rhs(x, [t1, t2]), _robot_numpy(x, [t1, t2]), atol=1e-10)
    assert np.array_equal(ex2.plant().output(x), [q1, q2])


def test_ex2_b_matrices_are_inverse_inertia_at_centres():
    derived, published = ex2.ts_model_derived(), ex2.ts_model_published()
    for i, (q1, q2) in enumerate(ex2.RULE_CENTRES):
        want = np.vstack([np.zeros((2, 2)), _minv(q1, q2)])
        assert np.allclose(derived.B[i], want, atol=1e-12), i
        assert np.allclose(published.B[i], want, atol=1e-12), i


def test_ex2_derived_a_is_finite_difference_jacobian():
    p, model = ex2.plant(), ex2.ts_model_derived()
    eps = 1e-6
    for i in (4, 0, 1, 3):  # A_5 (origin) and three others
        x0 = np.array([*ex2.RULE_CENTRES[i], 0.0, 0.0])
        fd = np.zeros((4, 4))
        for k in range(4):
            d = np.zeros(4)
            d[k] = eps
            fd[:, k] = (p.rhs(x0 + d, [0, 0]) - p.rhs(x0 - d, [0, 0])) / (2 * eps)
        assert np.allclose(model.A[i], fd, atol=1e-7), i
    assert np.allclose(model.A[4, 2:, :2], [[19.6, -9.8], [-19.6, 19.6]], atol=1e-12)


def test_ex2_derived_affine_terms():
    _, info = ex2.derived_linearisation()
    assert info.affine_norms[4] == 0.0  # the origin is an equilibrium
    assert np.all(np.delete(info.affine_norms, 4) > 1.0)  # gravity off the origin


def test_ex2_premise_rule_order():
    prem = ex2.premise()
    assert prem.n_rules == 9
    for i, c in enumerate(ex2.RULE_CENTRES):
        h = prem.weights(c)
        assert np.allclose(h, np.eye(9)[i], atol=1e-12), i
    assert np.allclose(ex2.RULE_CENTRES[1], [-math.pi / 2, 0.0])


def test_ex2_published_matrices():
    model = ex2.ts_model_published()
    assert model.A.shape == (9, 4, 4) and model.B.shape == (9, 4, 2) and model.C.shape == (9, 2, 4)
    assert ex2.PAPER_OBSERVER_GAINS.shape == (9, 4, 2)
    assert np.array_equal(model.A[:, :2], np.tile([[0, 0, 1, 0], [0, 0, 0, 1]], (9, 1, 1)))
    assert np.array_equal(model.A[4, 2:, :2], [[11.1336, -1.18145], [-9.0918, 9.1638]])
    assert np.array_equal(model.A[8, 3], [-7.4649, 3.2693, 0.0024, 9.2e-6])
    assert np.array_equal(model.A[8, 2], model.A[0, 2])  # symmetry reconstruction
    alt = ex2.ts_model_published(a9_row3="derived")
    jac, _, _ = ex2.plant().jacobians([math.pi / 2, math.pi / 2, 0, 0], [0, 0])
    assert np.allclose(alt.A[8, 2], jac[2])
    assert np.array_equal(model.C[0], [[1, 0, 0, 0], [0, 1, 0, 0]])
    for key in ("A_5", "A_8", "A_9 row 3", "A_9 row 4", "B_2", "C_i"):
        assert key in ex2.RECONSTRUCTIONS
    with pytest.raises(InvalidValueError, match="a9_row3"):
        ex2.ts_model_published(a9_row3="guess")


def test_ex2_published_differs_from_jacobian_at_origin():
    published, derived = ex2.ts_model_published(), ex2.ts_model_derived()
    assert not np.allclose(published.A[4], derived.A[4], atol=1.0)


def test_ex2_faults_and_constants():
    t = np.array([0.0, 2.9, 3.0, 3.0 + math.pi / 4, 10.0])
    mu = ex2.fault_profile("paper").values(t)
    assert mu.shape == (5, 2)
    assert np.allclose(mu[:, 0], [0, 0, 0, 50, 50 * math.sin(14)], atol=1e-12)
    assert np.allclose(mu[:, 1], [0, 0, 0, 50 * (1 - math.exp(-math.pi)), 50 * (1 - math.exp(-28))])
    assert np.array_equal(ex2.X0, [1, 1, 0, 0]) and np.array_equal(ex2.XHAT0, [0, 0, 0, 0])


# --------------------------------------------------------------------------------------------
# Backstepping
# --------------------------------------------------------------------------------------------


def test_backstepping_tracks_reference_on_exact_robot():
    tau = ex2.backstepping_controller()
    x = sp.symbols("x1:5")
    for e in tau:
        assert e.free_symbols <= {*x, ex2.T}
    tau_fn = sp.lambdify((*x, ex2.T), list(tau), modules="math")
    plant = ex2.plant()

    def closed_loop(t, s):
        return plant.rhs(s, tau_fn(*s, t))

    sol = solve_ivp(closed_loop, (0.0, 10.0), ex2.X0, rtol=1e-9, atol=1e-11, method="RK45")
    assert sol.success
    t_end, s_end = sol.t[-1], sol.y[:, -1]
    err = s_end[:2] - math.sin(0.5 * t_end)
    assert np.max(np.abs(err)) < 1e-3
    assert np.max(np.abs(s_end[2:] - 0.5 * math.cos(0.5 * t_end))) < 1e-3


def test_backstepping_error_dynamics_one_link():
    """For a 1-DOF plant, substituting tau gives e2' = -e1 - k2 e2 and V' = -k1 e1² - k2 e2²."""
    q, w, t = sp.symbols("q w t")
    k1, k2 = 3, sp.Rational(7, 2)  # exact gains: the identities hold symbolically
    m = sp.Matrix([[2 + sp.cos(q)]])
    c = sp.Matrix([[sp.sin(q) * w]])
    g = sp.Matrix([4 * sp.sin(q)])
    ref = sp.cos(t) + t / 3
    (tau,) = backstepping_tracking_law(m, c, g, (q,), (w,), reference=(ref,), t=t, k1=k1, k2=k2)
    qdd = (tau - c[0, 0] * w - g[0, 0]) / m[0, 0]
    e1 = q - ref
    e2 = w - (ref.diff(t) - k1 * e1)
    # total time derivatives along the closed loop
    de1 = w - ref.diff(t)
    de2 = qdd - (ref.diff(t, 2) - k1 * de1)
    assert sp.simplify(de2 - (-e1 - k2 * e2)) == 0
    vdot = e1 * de1 + e2 * de2
    assert sp.simplify(vdot - (-k1 * e1**2 - k2 * e2**2)) == 0


def test_backstepping_validation():
    mass, cor, grav, q, qd = ex2.mechanics()
    t = ex2.T
    ref = ex2.REFERENCE
    with pytest.raises(InvalidValueError, match="k1"):
        backstepping_tracking_law(mass, cor, grav, q, qd, reference=ref, t=t, k1=0.0, k2=5.0)
    with pytest.raises(InvalidValueError, match="k2"):
        backstepping_tracking_law(mass, cor, grav, q, qd, reference=ref, t=t, k1=5.0, k2=-1.0)
    with pytest.raises(ShapeError, match=r"M has shape \(1, 1\); expected \(2, 2\)"):
        backstepping_tracking_law(
            sp.Matrix([[1]]), cor, grav, q, qd, reference=ref, t=t, k1=5.0, k2=5.0
        )
    with pytest.raises(ExpressionError, match="'m9'"):
        backstepping_tracking_law(
            mass * sp.Symbol("m9"), cor, grav, q, qd, reference=ref, t=t, k1=5.0, k2=5.0
        )
    with pytest.raises(ExpressionError, match="reference"):
        backstepping_tracking_law(
            mass, cor, grav, q, qd, reference=(sp.Symbol("s"), ref[1]), t=t, k1=5.0, k2=5.0
        )
