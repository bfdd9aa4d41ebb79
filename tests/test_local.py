"""T–S construction from a plant: local approximation and Jacobian linearisation, (3)-(4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from tsfault.errors import ExpressionError, ShapeError
from tsfault.model.local import affine_residuals, jacobian_linearisation, local_approximation
from tsfault.model.membership import triangular_partition
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise

x1, x2, u = sp.symbols("x1 x2 u")


def _plant() -> NonlinearPlant:
    """x1' = x2, x2' = -k sin(x1) + u / (2 - cos x1), y = x1."""
    k = sp.Symbol("k")
    return NonlinearPlant(
        "toy",
        (x1, x2),
        (u,),
        (x2, -k * sp.sin(x1) + u / (2 - sp.cos(x1))),
        (x1,),
        {"k": 4.0},
    )


def _premise(n_rules: int) -> Premise:
    centres = np.linspace(-1.0, 1.0, n_rules) if n_rules > 1 else [0.0]
    part = triangular_partition("x1", centres, lo=-1.0, hi=1.0)
    return Premise.grid(("x1",), (part,))


def test_local_approximation_matrices():
    subs = (
        {sp.sin(x1): x1, sp.cos(x1): 1},
        {sp.sin(x1): sp.Rational(1, 2) * x1, sp.cos(x1): 0.5},
    )
    model = local_approximation(_plant(), _premise(2), subs)
    assert model.A.shape == (2, 2, 2) and model.B.shape == (2, 2, 1) and model.C.shape == (2, 1, 2)
    assert np.array_equal(model.A[0], [[0.0, 1.0], [-4.0, 0.0]])
    assert np.array_equal(model.A[1], [[0.0, 1.0], [-2.0, 0.0]])
    assert np.array_equal(model.B[:, :, 0], [[0.0, 1.0], [0.0, 1.0 / 1.5]])
    assert np.array_equal(model.C[:, 0, :], [[1.0, 0.0], [1.0, 0.0]])
    assert model.state_names == ("x1", "x2") and model.input_names == ("u",)


def test_substitutions_are_simultaneous():
    """A replacement value is not substituted again: sin(x1) -> x1 cos(x1) keeps cos(x1)."""
    subs = ({sp.sin(x1): x1 * sp.cos(x1), sp.cos(x1): 1},)
    with pytest.raises(ExpressionError, match="not linear"):
        local_approximation(_plant(), _premise(1), subs)


def test_nonlinear_remainder_names_rule_and_component():
    subs = ({sp.sin(x1): x1, sp.cos(x1): 1}, {sp.sin(x1): x1})  # rule 2 keeps cos(x1)
    with pytest.raises(ExpressionError, match=r"rule 2 component f\[1\] \(dx2/dt\)"):
        local_approximation(_plant(), _premise(2), subs)


def test_constant_term_is_rejected():
    subs = ({sp.sin(x1): x1 + 1, sp.cos(x1): 1},)
    with pytest.raises(ExpressionError, match=r"rule 1 .* constant term"):
        local_approximation(_plant(), _premise(1), subs)


def test_foreign_symbol_after_substitution_is_rejected():
    subs = ({sp.sin(x1): sp.Symbol("zeta") * x1, sp.cos(x1): 1},)
    with pytest.raises(ExpressionError, match="zeta"):
        local_approximation(_plant(), _premise(1), subs)


def test_number_of_substitutions_must_match_rules():
    with pytest.raises(ShapeError, match="substitutions has 1 entries; expected 3"):
        local_approximation(_plant(), _premise(3), ({sp.sin(x1): x1, sp.cos(x1): 1},))


def test_linear_plant_is_reproduced_by_both_constructions():
    """A one-rule T–S model of a linear plant equals the plant; no affine term is dropped."""
    plant = NonlinearPlant("lin", (x1, x2), (u,), (x2 - 2 * x1, 3 * x1 + u), (x1 + x2,), {})
    want_a = np.array([[-2.0, 1.0], [3.0, 0.0]])
    la = local_approximation(plant, _premise(1), ({},))
    model, info = jacobian_linearisation(plant, _premise(3), [[-1.0, 5.0], [0.0, 0.0], [1, 2]])
    assert np.array_equal(la.A[0], want_a)
    for i in range(3):
        assert np.array_equal(model.A[i], want_a)
        assert np.array_equal(model.B[i], [[0.0], [1.0]])
        assert np.array_equal(model.C[i], [[1.0, 1.0]])
    assert np.array_equal(info.affine_norms, np.zeros(3))


def test_jacobian_linearisation_reports_dropped_affine_term():
    plant = _plant()
    points = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.5]])
    model, info = jacobian_linearisation(plant, _premise(3), points)
    for i, xi in enumerate(points):
        ai, bi, _ = plant.jacobians(xi, [0.0])
        assert np.allclose(model.A[i], ai) and np.allclose(model.B[i], bi)
        want = plant.rhs(xi, [0.0]) - ai @ xi
        assert np.allclose(info.affine_terms[i], want, rtol=1e-14, atol=1e-14)
    # at x1 = +-1 the remainder is -4 (sin(1) - cos(1)) in the x2 row, zero at the origin
    r = -4.0 * (math.sin(1.0) - math.cos(1.0))
    assert np.allclose(info.affine_terms[2], [0.0, r])
    assert np.allclose(info.affine_terms[0], [0.0, -r])
    assert info.affine_norms[1] == 0.0
    assert np.allclose(affine_residuals(plant, points), info.affine_terms)
    assert "rule 3" in info.summary()
    with pytest.raises(ValueError):
        info.affine_terms[0, 0] = 1.0  # read-only


def test_operating_points_shape_is_checked():
    with pytest.raises(ShapeError, match=r"operating_points has shape \(2, 2\); expected \(3, 2\)"):
        jacobian_linearisation(_plant(), _premise(3), np.zeros((2, 2)))
