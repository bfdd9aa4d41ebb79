"""The nonlinear inverse (37)-(40) and the rank test of Assumption 1.

Main property: the inverse applied to a plant's own noise-free trajectory returns its input.
The output derivatives come from the trajectory itself (central differences of y(t) from a
tight solve_ivp) and, where it is a plain formula, from the plant's right-hand side.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from tsfault.errors import NotApplicableError
from tsfault.inverse import (
    derivative_symbol,
    nonlinear_inverse,
    rank_CB,
    sample_region,
    ts_inverse,
)
from tsfault.model import TSModel
from tsfault.model.plant import NonlinearPlant


def trajectory(plant: NonlinearPlant, x0, u_of_t, t_end: float):
    sol = solve_ivp(
        lambda t, x: plant.rhs(x, u_of_t(t)),
        (0.0, t_end),
        np.asarray(x0, dtype=float),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    assert sol.success
    return sol.sol


def fd_derivatives(plant, xsol, t, order, h=5e-3):
    """y, y', y'' at t by 4th-order central differences of y(t) = h(x(t)); (order+1, p)."""
    if order > 2:
        raise NotImplementedError
    ys = {k: plant.output(xsol(t + k * h)) for k in range(-2, 3)}
    out = [ys[0]]
    if order >= 1:
        out.append((-ys[2] + 8 * ys[1] - 8 * ys[-1] + ys[-2]) / (12 * h))
    if order >= 2:
        out.append((-ys[2] + 16 * ys[1] - 30 * ys[0] + 16 * ys[-1] - ys[-2]) / (12 * h**2))
    return np.array(out)


def test_example1_inverse_returns_the_input():
    ex1 = pytest.importorskip("tsfault.examples.paper_example1")
    plant = ex1.plant()
    inv = nonlinear_inverse(plant)
    assert inv.relative_degree == (1,) and inv.order == 1
    assert [s.name for s in inv.input_symbols] == ["x1", "x2", "y1_d0", "y1_d1"]
    assert inv.D_expr.shape == (1, 1) and inv.a_expr.shape == (1, 1)

    def u(t):
        return np.array([2.0 * math.sin(2.0 * t) + 0.5 * math.cos(3.0 * t)])

    xsol = trajectory(plant, ex1.X0, u, 1.5)
    tape = inv.tape()
    for t in np.linspace(0.1, 1.4, 9):
        x = xsol(t)
        # exact y' = (dh/dx) f(x, u) from the plant's own Jacobian and right-hand side
        _fx, _fu, hx = plant.jacobians(x, u(t))
        dy_exact = hx @ plant.rhs(x, u(t))
        d = np.array([plant.output(x), dy_exact])
        v = tape(np.concatenate([x, d.reshape(-1)]))
        np.testing.assert_allclose(v, u(t), rtol=1e-9, atol=1e-9)
        # and with derivatives taken from the trajectory
        dfd = fd_derivatives(plant, xsol, t, 1)
        np.testing.assert_allclose(dfd[1], dy_exact, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(inv.evaluate(x, dfd), u(t), rtol=1e-4, atol=1e-4)


def test_example2_inverse_returns_the_input():
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    plant = ex2.plant()
    inv = nonlinear_inverse(plant)
    assert inv.relative_degree == (2, 2) and inv.order == 2
    assert [s.name for s in inv.input_symbols] == [
        "x1",
        "x2",
        "x3",
        "x4",
        "y1_d0",
        "y2_d0",
        "y1_d1",
        "y2_d1",
        "y1_d2",
        "y2_d2",
    ]
    # only x and the top derivatives occur in the inverse map
    used = set().union(*(e.free_symbols for e in inv.exprs))
    assert used <= set(inv.states) | {derivative_symbol(0, 2), derivative_symbol(1, 2)}
    # Table 1: det M = 2 - cos^2(q1 - q2) in [1, 2]; sigma_min(M^-1) = 1/sigma_max(M) >= 0.38
    assert 0.38 < inv.min_singular_value < 1.0

    def u(t):
        return np.array([5.0 * math.sin(1.5 * t), 3.0 * math.cos(2.0 * t) - 1.0])

    xsol = trajectory(plant, ex2.X0, u, 1.5)
    tape = inv.tape()
    for t in np.linspace(0.1, 1.4, 9):
        x = xsol(t)
        dd = plant.rhs(x, u(t))[2:]  # y = (q1, q2): y'' = (q1'', q2'') exactly
        d = np.array([x[:2], x[2:], dd])
        np.testing.assert_allclose(tape(np.concatenate([x, d.reshape(-1)])), u(t), atol=1e-8)
        dfd = fd_derivatives(plant, xsol, t, 2)
        np.testing.assert_allclose(dfd[1], x[2:], atol=1e-5)
        np.testing.assert_allclose(dfd[2], dd, atol=1e-4)
        np.testing.assert_allclose(inv.evaluate(x, dfd), u(t), atol=1e-3)


def test_example2_mass_matrix_is_recovered():
    """D(x) = M(q)^-1, so the inverse map's coefficients of y'' are M(q) (Table 1)."""
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    inv = nonlinear_inverse(ex2.plant())
    x1, x2 = inv.states[:2]
    d2 = [derivative_symbol(0, 2), derivative_symbol(1, 2)]
    coeffs = sp.Matrix([[sp.diff(e, s) for s in d2] for e in inv.exprs])
    mass = sp.Matrix([[2, sp.cos(x1 - x2)], [sp.cos(x1 - x2), 1]])
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-3, 3, 2)
        sub = {x1: q[0], x2: q[1]}
        np.testing.assert_allclose(
            np.array(coeffs.xreplace(sub), dtype=float),
            np.array(mass.xreplace(sub), dtype=float),
            atol=1e-12,
        )


def test_linear_plant_agrees_with_the_ts_inverse():
    """Two implementations: Lie derivatives of a linear plant vs C^j A^k B of (47)-(50)."""
    rng = np.random.default_rng(11)
    A = rng.normal(size=(3, 3)).round(3)
    A[0] = [0.0, 1.0, 0.0]
    B = np.array([[0.0, 0.0], [1.0, 0.5], [0.25, 2.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    xs = sp.symbols("x1:4")
    us = sp.symbols("u1:3")
    xv, uv = sp.Matrix(xs), sp.Matrix(us)
    f = sp.Matrix(A.tolist()) * xv + sp.Matrix(B.tolist()) * uv
    h = sp.Matrix(C.tolist()) * xv
    plant = NonlinearPlant("linear", xs, us, tuple(f), tuple(h))
    ni = nonlinear_inverse(plant, samples=50)
    li = ts_inverse(TSModel.linear(A, B, C))
    assert ni.relative_degree == li.r == (2, 1)
    np.testing.assert_allclose(np.array(ni.D_expr, dtype=float), li.D[0], atol=1e-12)
    x = rng.normal(size=3)
    a_num = np.array(ni.a_expr.xreplace(dict(zip(xs, x, strict=True))), dtype=float).ravel()
    np.testing.assert_allclose(a_num, li.Gamma[0] @ x, atol=1e-12)
    d = rng.normal(size=(3, 2))
    y_r = np.array([d[2, 0], d[1, 1]])
    np.testing.assert_allclose(ni.evaluate(x, d), li.local_inputs(x, y_r)[0], atol=1e-10)


def _plant(f, h, states, inputs, bounds=None, name="test plant"):
    return NonlinearPlant(name, states, inputs, f, h, bounds=bounds)


def test_non_affine_input_is_refused():
    x1, x2, u = sp.symbols("x1 x2 u")
    plant = _plant((x2, sp.sin(u) - x1), (x1,), (x1, x2), (u,))
    with pytest.raises(NotApplicableError, match="enters non-affinely"):
        nonlinear_inverse(plant)


def test_singular_decoupling_on_the_region_is_refused():
    x1, u = sp.symbols("x1 u")
    plant = _plant((x1 * u - x1,), (x1,), (x1,), (u,), bounds=((-1.0, 1.0),))
    with pytest.raises(NotApplicableError, match=r"singular at \(x1=0\).*smallest singular"):
        nonlinear_inverse(plant)
    # away from x1 = 0 the inverse exists
    ok = _plant((x1 * u - x1,), (x1,), (x1,), (u,), bounds=((0.5, 1.0),))
    inv = nonlinear_inverse(ok, samples=100)
    assert inv.relative_degree == (1,)
    assert 0.5 <= inv.min_singular_value <= 0.76


def test_output_without_input_and_too_few_outputs_are_refused():
    x1, x2, u = sp.symbols("x1 x2 u")
    blind = _plant((-x1, u), (x1,), (x1, x2), (u,))
    with pytest.raises(NotApplicableError, match=r"does not depend on the input \('u',\) within 2"):
        nonlinear_inverse(blind)
    u2 = sp.Symbol("u2")
    narrow = _plant((u, u2), (x1,), (x1, x2), (u, u2))
    with pytest.raises(NotApplicableError, match="m = 2 inputs from p = 1 outputs"):
        nonlinear_inverse(narrow)


def test_more_outputs_than_inputs_give_the_left_inverse():
    """y1 = x1 (r = 2), y2 = x2 (r = 1), x1' = x2, x2' = -x1 + u: y^(r) = a(x) + [1, 1]' v,
    so v = ((y1'' + x1) + (y2' + x1)) / 2; ``outputs`` picks the square system of one."""
    x1, x2, u = sp.symbols("x1 x2 u")
    wide = _plant((x2, -x1 + u), (x1, x2), (x1, x2), (u,))
    inv = nonlinear_inverse(wide)
    assert inv.relative_degree == (2, 1) and inv.outputs == (0, 1) and inv.n_outputs == 2
    x, v = np.array([0.3, -0.7]), 1.25
    dd = np.zeros((3, 2))
    dd[0], dd[1] = [x[0], x[1]], [x[1], -x[0] + v]
    dd[2, 0] = -x[0] + v  # y1'' = x2' (y2'' is not used)
    assert inv.evaluate(x, dd)[0] == pytest.approx(v)
    dd[2, 0] += 0.2  # inconsistent derivatives: the least-squares v, the mean of the two
    assert inv.evaluate(x, dd)[0] == pytest.approx(v + 0.1)
    one = nonlinear_inverse(wide, outputs=(1,))
    assert one.relative_degree == (1,) and one.order == 1
    assert one.evaluate(x, dd[:2])[0] == pytest.approx(v)


def test_sample_region_is_seeded_and_respects_bounds():
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u")
    plant = _plant(
        (x2, x3, u),
        (x1,),
        (x1, x2, x3),
        (u,),
        bounds=((-2.0, 3.0), (-math.inf, math.inf), (0.0, math.inf)),
    )
    a = sample_region(plant, 500, 4)
    b = sample_region(plant, 500, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert np.all(a.min(axis=0) >= [-2.0, -1.0, 0.0])
    assert np.all(a.max(axis=0) <= [3.0, 1.0, 2.0])
    np.testing.assert_allclose(a[0], [0.5, 0.0, 1.0])


def test_rank_cb_refuses_strategy_1_on_example_2():
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    for obj in (ex2.ts_model_published(), ex2.ts_model_derived(), ex2.plant()):
        with pytest.raises(NotApplicableError) as info:
            rank_CB(obj)
        msg = str(info.value)
        assert "strategy 1" in msg and "relative degree 1" in msg
        assert "rank(CB) = 0" in msg and "strategy 2" in msg
        assert rank_CB(obj, require=False) == 0


def test_rank_cb_accepts_example_1():
    ex1 = pytest.importorskip("tsfault.examples.paper_example1")
    assert rank_CB(ex1.ts_model_published()) == 1
    assert rank_CB(ex1.plant()) == 1
