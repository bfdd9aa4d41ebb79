"""Sector nonlinearity: the blended T–S model equals the plant on its region."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from tsfault.errors import ExpressionError, InvalidValueError, NotApplicableError
from tsfault.model.expressions import parse_expression
from tsfault.model.local import jacobian_linearisation
from tsfault.model.membership import triangular_partition
from tsfault.model.model_check import check_sector_model
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.sector import (
    expanded_size,
    expression_text,
    find_terms,
    sector_model,
    term_range,
)

x1, x2, x3, u = sp.symbols("x1 x2 x3 u")
c1, c2, c3 = sp.symbols("c1 c2 c3")


def msd(bound: float = 1.5) -> NonlinearPlant:
    """Tanaka and Wang's nonlinear mass-spring-damper (M = D = 1)."""
    return NonlinearPlant(
        "msd",
        (x1, x2),
        (u,),
        (x2, -c1 * x1 - c2 * x1**3 - x2 + (1 + c3 * x2**3) * u),
        (2 * x1 + x2,),
        params={"c1": 0.01, "c2": 0.1, "c3": 0.13},
        bounds=((-bound, bound), (-bound, bound)),
    )


def test_mass_spring_damper_terms_rules_and_vertices():
    plant = msd()
    assert find_terms(plant) == (x1**2, x2**3)
    sm = sector_model(plant)
    assert sm.model.n_rules == 4
    assert [(t.lo, t.hi) for t in sm.terms] == [(0.0, 2.25), (-3.375, 3.375)]
    assert sm.premise.variables == ("x1**2", "x2**3")
    # rule order: first term slowest, set 0 = at min
    np.testing.assert_allclose(sm.model.A[:, 1, 0], [-0.01, -0.01, -0.235, -0.235])
    np.testing.assert_allclose(sm.model.B[:, 1, 0], [0.56125, 1.43875, 0.56125, 1.43875])
    np.testing.assert_allclose(sm.model.C, np.tile([[2.0, 1.0]], (4, 1, 1)))


def test_blended_model_equals_the_plant_on_the_region():
    plant = msd()
    check = check_sector_model(sector_model(plant), plant, samples=5000, seed=3)
    assert check.max_error < 1e-12
    assert check.max_output_error < 1e-12
    assert "max |f - f_TS|" in check.summary()


def test_weights_are_a_partition_of_unity_and_reproduce_the_terms():
    plant = msd()
    sm = sector_model(plant)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.5, 1.5, (500, 2))
    z = np.column_stack([x[:, 0] ** 2, x[:, 1] ** 3])
    h = sm.premise.weights(z)
    assert np.all(h >= 0.0)
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-14)
    # sum_i h_i z^(i) = z: the vertices blend back to the term values
    vertices = np.array(
        [
            [t.lo if s == 0 else t.hi for t, s in zip(sm.terms, row, strict=True)]
            for row in sm.premise.rule_sets
        ]
    )
    np.testing.assert_allclose(h @ vertices, z, atol=1e-12)


def test_three_terms_found_automatically_and_declared_by_hand():
    """Tanaka and Wang's x1' = -x1 + x1 x2^3, x2' = -x2 + (3 + x2) x1^3 + (1 + x1^2) u."""
    plant = NonlinearPlant(
        "tw",
        (x1, x2),
        (u,),
        (-x1 + x1 * x2**3, -x2 + (3 + x2) * x1**3 + (1 + x1**2) * u),
        (x1,),
        bounds=((-1.0, 1.0), (-1.0, 1.0)),
    )
    auto = sector_model(plant)
    assert auto.model.n_rules == 2 ** len(auto.terms) == 8
    assert check_sector_model(auto, plant).max_error < 1e-12
    hand = sector_model(plant, [x2**3, x1**2, x1**2 * x2], names=["a", "b", "c"])
    assert hand.A_z[1, 0] == 3 * sp.Symbol("b") + sp.Symbol("c")
    assert check_sector_model(hand, plant).max_error < 1e-12


def test_a_product_of_declared_terms_is_recognised():
    """A coefficient that is the product of two declared terms (x1^2 cos(x2)) becomes the
    bilinear entry z1 z2, and the vertex model is still exact (multilinear in the terms)."""
    plant = NonlinearPlant(
        "msd-cos",
        (x1, x2),
        (u,),
        (x2, -c1 * x1 - c2 * x1**3 * sp.cos(x2) - x2 + (1 + c3 * x2**3) * u),
        (2 * x1 + x2,),
        params={"c1": 0.01, "c2": 0.1, "c3": 0.13},
        bounds=((-1.5, 1.5), (-1.5, 1.5)),
    )
    sm = sector_model(plant, [x1**2, sp.cos(x2), x2**3], names=["z1", "z2", "z3"])
    z1, z2 = sp.symbols("z1 z2")
    assert sp.simplify(sm.A_z[1, 0] - (-0.1 * z1 * z2 - 0.01)) == 0
    assert sm.model.n_rules == 8
    assert check_sector_model(sm, plant, samples=3000, seed=5).max_error < 1e-12


def test_given_matrices_are_checked_not_trusted():
    plant = msd()
    z1, z2 = sp.symbols("z1 z2")
    good = sector_model(
        plant,
        [x1**2, x2**3],
        A=[[0, 1], [-0.01 - 0.1 * z1, -1]],
        B=[[0], [1 + 0.13 * z2]],
        C=[[2, 1]],
    )
    assert check_sector_model(good, plant).max_error < 1e-12
    wrong = sector_model(plant, [x1**2, x2**3], A=[[0, 1], [-0.01 - 0.2 * z1, -1]])
    assert check_sector_model(wrong, plant).max_error > 0.1


def test_wider_given_bounds_keep_the_model_exact_narrower_are_refused():
    plant = msd()
    wide = sector_model(plant, [x1**2, x2**3], bounds=[(-1.0, 3.0), None])
    assert wide.terms[0].lo == -1.0 and wide.terms[0].sampled == (0.0, 2.25)
    assert check_sector_model(wide, plant).max_error < 1e-12
    with pytest.raises(InvalidValueError, match="do not contain it"):
        sector_model(plant, [x1**2, x2**3], bounds=[(0.0, 2.0), None])


def test_ranges_are_refined_beyond_the_grid():
    plant = NonlinearPlant(
        "p", (x1,), (u,), (-x1 * sp.cos(x1 - 0.123456789) + u,), (x1,), bounds=((-1.0, 1.0),)
    )
    lo, hi = term_range(plant, sp.cos(x1 - 0.123456789), samples=11)
    assert hi == pytest.approx(1.0, abs=1e-12)
    assert lo == pytest.approx(math.cos(1.123456789), abs=1e-12)


def test_refusals_name_the_problem():
    unbounded = NonlinearPlant("p", (x1, x2), (u,), (x2, -(x1**3) + u), (x1,))
    with pytest.raises(NotApplicableError, match="declare finite bounds for x1"):
        sector_model(unbounded)
    affine = NonlinearPlant("p", (x1,), (u,), (1 - x1 + u,), (x1,), bounds=((-1, 1),))
    with pytest.raises(NotApplicableError, match=r"it is linear; use .*one_rule_model"):
        sector_model(affine)
    offset = NonlinearPlant("p", (x1,), (u,), (-(x1**3) + u,), (x1 + 1,), bounds=((-1, 1),))
    with pytest.raises(NotApplicableError, match="output y1 has the constant term 1"):
        sector_model(offset)
    nonaffine_u = NonlinearPlant("p", (x1,), (u,), (-x1 + u**3,), (x1,), bounds=((-1, 1),))
    with pytest.raises(NotApplicableError, match="not affine in the input"):
        sector_model(nonaffine_u)
    plant = msd()
    with pytest.raises(NotApplicableError, match="still depends on"):
        sector_model(plant, [x2**3])  # x1**2 is not declared
    with pytest.raises(NotApplicableError, match="not affine in z1"):
        sector_model(plant, [x1, x2**3])  # the entry -0.1 x1^2 is z1^2
    singular = NonlinearPlant(
        "p", (x1,), (u,), (-x1 * sp.log(sp.Abs(x1)) + u,), (x1,), bounds=((-1, 1),)
    )  # the term log|x1| is -inf at x1 = 0 (sin(x1)/x1 is defined there by its limit)
    with pytest.raises(ExpressionError, match="not finite"):
        sector_model(singular)
    removable = NonlinearPlant("p", (x1,), (u,), (-sp.sin(x1) + u,), (x1,), bounds=((-1, 1),))
    z = sector_model(removable).terms[0]
    assert z.hi == pytest.approx(1.0) and z.lo == pytest.approx(math.sin(1.0))
    linear = NonlinearPlant("p", (x1,), (u,), (-x1 + u,), (x1,), bounds=((-1, 1),))
    with pytest.raises(NotApplicableError, match="linear"):
        sector_model(linear)


def test_expansion_is_bounded():
    assert expanded_size((x1 + x2 + x3) ** 64) == math.comb(66, 64)
    huge = NonlinearPlant(
        "p",
        (x1, x2, x3),
        (u,),
        (x2, x3, -x1 * (x1 + x2 + x3 + 1) ** 60 + u),
        (x1,),
        bounds=((-1, 1), (-1, 1), (-1, 1)),
    )
    with pytest.raises(ExpressionError, match="would expand"):
        sector_model(huge)


def test_the_check_detects_an_inexact_model():
    plant = msd()
    part = triangular_partition("x1", [-1.5, 0.0, 1.5])
    premise = Premise.grid(("x1",), (part,))
    pts = np.array([[-1.5, 0.0], [0.0, 0.0], [1.5, 0.0]])
    model, _ = jacobian_linearisation(plant, premise, pts)
    assert check_sector_model(model, plant).max_error > 0.01


@settings(max_examples=25, deadline=None)
@given(
    st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False),
    st.floats(min_value=1e-300, max_value=1e300),
)
def test_premise_strings_round_trip_exactly(a, b):
    expr = sp.Float(a) * x1**2 + x2 / sp.Float(b) + sp.E * sp.Max(x1, x2) - sp.pi
    text = expression_text(expr)
    back = parse_expression(text, {"x1": x1, "x2": x2})
    pt = {x1: 0.3, x2: -0.7}
    assert float(back.xreplace(pt)) == float(expr.xreplace(pt))


@settings(max_examples=6, deadline=None)
@given(
    st.floats(min_value=0.2, max_value=3.0),
    st.floats(min_value=0.2, max_value=3.0),
    st.floats(min_value=0.0, max_value=0.5),
)
def test_any_box_gives_an_exact_model(b1, b2, c):
    plant = NonlinearPlant(
        "p",
        (x1, x2),
        (u,),
        (x2 * sp.cos(x1), -sp.sin(x1) * x2**2 - x1 + (2 + c * sp.cos(x2)) * u),
        (x1 + x2,),
        bounds=((-b1, b1), (-b2, b2)),
    )
    sm = sector_model(plant, samples=51)
    assert check_sector_model(sm, plant, samples=500).max_relative_error < 1e-12


def test_a_constant_in_f_is_every_rules_affine_term():
    """A hanging hardening spring, x2' = -x1 - 0.5 x1^3 - 9.81 + u: exact with a = (0, -9.81)."""
    plant = NonlinearPlant("hanging", (x1, x2), (u,), (x2, -x1 - 0.5 * x1**3 - 9.81 + u),
                           (x1,), bounds=((-2, 2), (-2, 2)))  # fmt: skip
    sm = sector_model(plant)
    assert sm.model.n_rules == 2
    np.testing.assert_array_equal(sm.model.affine, [[0.0, -9.81], [0.0, -9.81]])
    chk = check_sector_model(sm, plant)
    assert chk.max_error < 1e-12 and chk.max_output_error < 1e-12
