"""NonlinearPlant, paper (1)-(2): validation, numeric evaluation, Jacobians."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from tsfault.errors import ExpressionError, InvalidValueError, ShapeError
from tsfault.model.plant import NonlinearPlant

x1, x2, u1, u2, a, b = sp.symbols("x1 x2 u1 u2 a b")

finite = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


def _pendulum() -> NonlinearPlant:
    """x1' = x2, x2' = -a sin(x1) - b x2 + cos(x1) u1, y = (x1, a x1 + x2)."""
    return NonlinearPlant(
        name="pendulum",
        states=(x1, x2),
        inputs=(u1,),
        f=(x2, -a * sp.sin(x1) - b * x2 + sp.cos(x1) * u1),
        h=(x1, a * x1 + x2),
        params={"a": 9.8, "b": 0.5},
    )


def _pendulum_rhs(x, v):
    return np.array([x[1], -9.8 * math.sin(x[0]) - 0.5 * x[1] + math.cos(x[0]) * v[0]])


def test_rhs_output_match_hand_formula():
    p = _pendulum()
    x = np.array([0.3, -1.2])
    assert np.allclose(p.rhs(x, [0.7]), _pendulum_rhs(x, [0.7]), rtol=1e-14, atol=0)
    assert np.allclose(p.output(x), [0.3, 9.8 * 0.3 - 1.2], rtol=1e-14, atol=0)
    assert p.rhs(x, [0.7]).shape == (2,)
    assert p.output(x).shape == (2,)


@settings(deadline=None, max_examples=30)
@given(finite, finite, finite, finite)
def test_fault_enters_as_u_plus_mu(xa, xb, u, mu):
    """Paper (2): f is evaluated at v = u + mu."""
    p = _pendulum()
    x = np.array([xa, xb])
    assert np.allclose(p.rhs(x, [u], [mu]), p.rhs(x, [u + mu]), rtol=1e-12, atol=1e-12)
    assert np.allclose(p.rhs(x, [u], [mu]), _pendulum_rhs(x, [u + mu]), rtol=1e-12, atol=1e-12)


def test_f_numeric_substitutes_parameters():
    p = _pendulum()
    for e in (*p.f_numeric(), *p.h_numeric()):
        assert e.free_symbols <= {x1, x2, u1}
    assert p.params["a"] == 9.8
    with pytest.raises(TypeError):
        p.params["a"] = 1.0  # read-only mapping


def test_jacobians_match_finite_differences():
    p = _pendulum()
    x0, u0 = np.array([0.4, 0.2]), np.array([1.5])
    fx, fu, hx = p.jacobians(x0, u0)
    assert fx.shape == (2, 2) and fu.shape == (2, 1) and hx.shape == (2, 2)
    eps = 1e-6
    for k in range(2):
        d = np.zeros(2)
        d[k] = eps
        col = (p.rhs(x0 + d, u0) - p.rhs(x0 - d, u0)) / (2 * eps)
        assert np.allclose(fx[:, k], col, atol=1e-8)
        hcol = (p.output(x0 + d) - p.output(x0 - d)) / (2 * eps)
        assert np.allclose(hx[:, k], hcol, atol=1e-8)
    ucol = (p.rhs(x0, u0 + eps) - p.rhs(x0, u0 - eps)) / (2 * eps)
    assert np.allclose(fu[:, 0], ucol, atol=1e-8)


def test_unknown_symbol_in_f_is_named():
    k = sp.Symbol("k")
    with pytest.raises(ExpressionError, match="unknown symbol 'k'"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2, k * x1 + u1), (x1,), {})


def test_input_in_h_is_rejected():
    with pytest.raises(ExpressionError, match=r"h\[0\].*'u1'"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2, x1 + u1), (x1 + u1,), {})


def test_same_name_different_assumptions_is_explained():
    x1r = sp.Symbol("x1", real=True)
    with pytest.raises(ExpressionError, match="assumptions"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2, x1r + u1), (x1,), {})


def test_undefined_function_rejected():
    fn = sp.Function("phi")
    with pytest.raises(ExpressionError, match="undefined function"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2, fn(x1) + u1), (x1,), {})


def test_strings_are_not_parsed():
    with pytest.raises(ExpressionError, match="strings"):
        NonlinearPlant("bad", (x1, x2), (u1,), ("x2", x1), (x1,), {})


def test_wrong_number_of_components():
    with pytest.raises(ShapeError, match="f has 1 components; expected 2"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2,), (x1,), {})


def test_clashing_names_and_bad_params():
    with pytest.raises(InvalidValueError, match="unique"):
        NonlinearPlant("bad", (x1, x2), (u1,), (x2, x1), (x1,), {"x1": 1.0})
    with pytest.raises(InvalidValueError, match="finite"):
        NonlinearPlant("bad", (x1, x2), (u1,), (a * x2, x1), (x1,), {"a": math.nan})


def test_bounds_validated():
    ok = NonlinearPlant(
        "b", (x1, x2), (u1,), (x2, u1), (x1,), {}, bounds=((-1, 1), (-math.inf, math.inf))
    )
    assert ok.in_bounds([0.5, 100.0])
    assert not ok.in_bounds([1.5, 0.0])
    with pytest.raises(ShapeError, match=r"bounds has shape \(1, 2\); expected \(2, 2\)"):
        NonlinearPlant("b", (x1, x2), (u1,), (x2, u1), (x1,), {}, bounds=((-1, 1),))
    with pytest.raises(InvalidValueError, match="lo < hi"):
        NonlinearPlant("b", (x1, x2), (u1,), (x2, u1), (x1,), {}, bounds=((1, -1), (0, 1)))


def test_shape_errors_name_object_and_shapes():
    p = _pendulum()
    with pytest.raises(
        ShapeError, match=r"x of plant 'pendulum' has shape \(3,\); expected \(2,\)"
    ):
        p.rhs([1.0, 2.0, 3.0], [0.0])
    with pytest.raises(ShapeError, match=r"u of plant 'pendulum' has shape \(2,\)"):
        p.rhs([1.0, 2.0], [0.0, 1.0])
    with pytest.raises(ShapeError, match=r"mu .*expected \(1,\)"):
        p.rhs([1.0, 2.0], [0.0], [1.0, 2.0])


def test_frozen_hashable_and_equal():
    p, q = _pendulum(), _pendulum()
    assert p == q and hash(p) == hash(q)
    p.rhs([0.0, 0.0], [0.0])  # fills the cache; equality must ignore it
    assert p == q
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.name = "other"  # type: ignore[misc]


def test_multi_input_and_constant_components():
    p = NonlinearPlant(
        "two inputs", (x1, x2), (u1, u2), (sp.Integer(0), u1 * u2 + x1), (sp.Integer(1),), {}
    )
    assert np.array_equal(p.rhs([1.0, 0.0], [2.0, 3.0], [1.0, 0.0]), [0.0, 10.0])
    assert np.array_equal(p.output([5.0, 5.0]), [1.0])
    _, fu, hx = p.jacobians([0.0, 0.0], [2.0, 3.0])
    assert np.array_equal(fu, [[0.0, 0.0], [3.0, 2.0]])
    assert np.array_equal(hx, [[0.0, 0.0]])
