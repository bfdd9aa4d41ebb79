"""Membership functions, partitions and rule weights, paper (7)–(8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model import (
    GAUSSIAN,
    SIGMOID,
    TRAPEZOID,
    FuzzyPartition,
    MembershipFunction,
    Premise,
    PremiseArrays,
    mf_value,
    rule_weights_into,
    triangular_partition,
)

FAST = settings(deadline=None, max_examples=60)

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
any_z = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False),
    st.sampled_from([-math.inf, math.inf, -1e300, 1e300, 0.0]),
)


@st.composite
def centres(draw, min_size=2, max_size=6):
    """Distinct centres in random order, gaps >= 1e-3."""
    start = draw(st.floats(-50, 50))
    gaps = draw(st.lists(st.floats(1e-3, 20), min_size=min_size - 1, max_size=max_size - 1))
    cs = list(np.cumsum([start, *gaps]))
    return draw(st.permutations(cs))


@st.composite
def membership_functions(draw):
    kind = draw(st.sampled_from(["trapezoid", "triangle", "left", "right", "gaussian", "sigmoid"]))
    if kind in ("trapezoid", "triangle"):
        pts = sorted(draw(st.lists(finite, min_size=4, max_size=4)))
        if kind == "triangle":
            return MembershipFunction.triangle(pts[0], pts[1], pts[3])
        return MembershipFunction.trapezoid(*pts)
    if kind in ("left", "right"):
        b, c = sorted(draw(st.lists(finite, min_size=2, max_size=2)))
        if kind == "left":
            return MembershipFunction.left_shoulder(b, c)
        return MembershipFunction.right_shoulder(b, c)
    centre = draw(finite)
    if kind == "gaussian":
        return MembershipFunction.gaussian(centre, draw(st.floats(1e-3, 1e3)))
    slope = draw(st.floats(-1e6, 1e6).filter(lambda s: abs(s) > 1e-6))
    return MembershipFunction.sigmoid(centre, slope)


@st.composite
def partitions(draw, name="z"):
    """A triangular partition or a covering family of Gaussians/sigmoids."""
    if draw(st.booleans()):
        return triangular_partition(name, draw(centres(min_size=1, max_size=4)), lo=-60, hi=60)
    lo = draw(st.floats(-20, 0))
    hi = lo + draw(st.floats(0.5, 20))
    # sigma >= (hi - lo) / 5 keeps every Gaussian above ~4e-6 on the range (no underflow gap)
    s_min = max(0.3, (hi - lo) / 5)
    sets = [
        MembershipFunction.gaussian(draw(st.floats(lo, hi)), draw(st.floats(s_min, s_min + 10)))
        for _ in range(draw(st.integers(1, 3)))
    ]
    if draw(st.booleans()):
        sets.append(MembershipFunction.sigmoid(draw(st.floats(lo, hi)), draw(st.floats(0.1, 5))))
    return FuzzyPartition(name, lo, hi, tuple(sets))


# --- single membership functions -------------------------------------------------------------


@FAST
@given(membership_functions(), any_z)
def test_membership_in_unit_interval(mf, z):
    value = mf(z)
    assert isinstance(value, float)
    assert 0.0 <= value <= 1.0


def test_trapezoid_shape_and_triangle():
    mf = MembershipFunction.trapezoid(0.0, 1.0, 2.0, 4.0)
    z = np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(mf(z), [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0])
    tri = MembershipFunction.triangle(-1.0, 0.0, 2.0)
    np.testing.assert_allclose(tri(np.array([-1.0, -0.5, 0.0, 1.0, 2.0])), [0, 0.5, 1, 0.5, 0])


def test_call_keeps_shape():
    mf = MembershipFunction.gaussian(0.0, 1.0)
    z = np.linspace(-2, 2, 12).reshape(3, 4)
    assert mf(z).shape == (3, 4)
    assert mf(np.empty((0,))).shape == (0,)
    assert isinstance(mf(0.5), float)


def test_infinite_shoulders_never_nan():
    zs = np.array([-math.inf, -1e308, -1.0, 0.0, 0.5, 1.0, 1e308, math.inf])
    left = MembershipFunction.left_shoulder(0.0, 1.0)
    right = MembershipFunction.right_shoulder(0.0, 1.0)
    always = MembershipFunction.trapezoid(-math.inf, -math.inf, math.inf, math.inf)
    np.testing.assert_array_equal(left(zs), [1, 1, 1, 1, 0.5, 0, 0, 0])
    np.testing.assert_array_equal(right(zs), [0, 0, 0, 0, 0.5, 1, 1, 1])
    np.testing.assert_array_equal(always(zs), np.ones_like(zs))
    for mf in (left, right, always):
        assert not np.any(np.isnan(mf(zs)))


def test_gaussian_and_sigmoid_closed_forms():
    z = np.array([-3.0, -0.7, 0.0, 0.2, 1.0, 2.5, 10.0])
    g = MembershipFunction.gaussian(0.5, 1.3)
    np.testing.assert_allclose(g(z), np.exp(-0.5 * ((z - 0.5) / 1.3) ** 2), rtol=1e-14)
    s = MembershipFunction.sigmoid(0.5, -2.0)
    np.testing.assert_allclose(s(z), 1.0 / (1.0 + np.exp(2.0 * (z - 0.5))), rtol=1e-14)


def test_sigmoid_is_safe_for_large_arguments():
    s = MembershipFunction.sigmoid(0.0, 1e8)
    values = s(np.array([-1e300, -1.0, 0.0, 1.0, 1e300, -math.inf, math.inf]))
    np.testing.assert_array_equal(values, [0.0, 0.0, 0.5, 1.0, 1.0, 0.0, 1.0])


def test_mf_value_kind_codes_match_python_api():
    par = np.array([0.0, 2.0, 0.0, 0.0])
    assert mf_value(GAUSSIAN, par, 2.0) == pytest.approx(math.exp(-0.5))
    assert mf_value(SIGMOID, par, 0.0) == pytest.approx(0.5)
    assert mf_value(TRAPEZOID, np.array([0.0, 1.0, 1.0, 2.0]), 0.5) == pytest.approx(0.5)
    assert MembershipFunction.triangle(0, 1, 2).code == TRAPEZOID
    assert math.isnan(mf_value(TRAPEZOID, np.array([0.0, 1.0, 1.0, 2.0]), math.nan))


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda: MembershipFunction.trapezoid(0, 2, 1, 3, label="bad"), "a <= b <= c <= d"),
        (lambda: MembershipFunction.triangle(0, math.nan, 1), "no NaN"),
        (lambda: MembershipFunction.trapezoid(-math.inf, 0, 1, 2), "left shoulder"),
        (lambda: MembershipFunction.trapezoid(0, 1, 2, math.inf), "right shoulder"),
        (lambda: MembershipFunction.gaussian(0, 0), "sigma > 0"),
        (lambda: MembershipFunction.gaussian(math.inf, 1), "finite centre"),
        (lambda: MembershipFunction.sigmoid(0, 0), "nonzero slope"),
        (lambda: MembershipFunction("gaussian", (0, 1, 1, 0)), "last two params"),
        (lambda: MembershipFunction("bell", (0, 1, 0, 0)), "kind 'bell'"),
    ],
)
def test_invalid_params_are_rejected(make, fragment):
    with pytest.raises(InvalidValueError, match="MembershipFunction") as info:
        make()
    assert fragment in str(info.value)


def test_invalid_params_message_names_function_and_values():
    with pytest.raises(InvalidValueError, match=r"'bad'.*\(0, 2, 1, 3\)"):
        MembershipFunction.trapezoid(0, 2, 1, 3, label="bad")


def test_wrong_number_of_params():
    with pytest.raises(ShapeError, match="3 params"):
        MembershipFunction("trapezoid", (0, 1, 2))


# --- partitions --------------------------------------------------------------------------------


@FAST
@given(centres(), st.lists(any_z, min_size=1, max_size=20))
def test_triangular_partition_sums_to_one(cs, zs):
    part = triangular_partition("x", cs)
    z = np.array(zs)
    grades = part.grades(z)
    assert grades.shape == (len(zs), len(cs))
    assert np.all(grades >= 0.0)
    assert not np.any(np.isnan(grades))
    np.testing.assert_allclose(grades.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    # One-premise rule weights: clipped to the range, saturated shoulders, never NaN.
    premise = Premise.grid(("x",), (part,))
    h = premise.weights(z[:, None])
    assert not np.any(np.isnan(h))
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(h, part.grades(np.clip(z, part.lo, part.hi)), atol=1e-12)


def test_triangular_partition_structure():
    part = triangular_partition("x1", [math.pi / 2, 0.0, -math.pi / 2])
    assert part.lo == pytest.approx(-math.pi / 2)
    assert part.hi == pytest.approx(math.pi / 2)
    assert [s.label for s in part.sets] == ["about -1.5708", "about 0", "about 1.5708"]
    # Outer sets saturate at 1 beyond the outer centres.
    np.testing.assert_allclose(part.grades(np.array([-10.0, 10.0])), [[1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(part.grades(0.0), [0, 1, 0])


def test_triangular_partition_single_centre_and_errors():
    single = triangular_partition("x", [0.0], lo=-1.0, hi=1.0)
    assert single.n_sets == 1
    np.testing.assert_array_equal(single.grades(np.array([-math.inf, 0.0, 5.0])), [[1], [1], [1]])
    with pytest.raises(InvalidValueError, match="'x'"):
        triangular_partition("x", [0.0])  # lo == hi
    with pytest.raises(InvalidValueError, match="distinct"):
        triangular_partition("x", [0.0, 1.0, 1.0])
    with pytest.raises(InvalidValueError, match="no centres"):
        triangular_partition("x", [])


def test_partition_coverage_gap_is_reported():
    sets = (MembershipFunction.triangle(0, 1, 2), MembershipFunction.triangle(3, 4, 5))
    with pytest.raises(InvalidValueError, match=r"'gappy'.*z = 2") as info:
        FuzzyPartition("gappy", 0.5, 4.5, sets)
    assert "does not cover" in str(info.value)


@pytest.mark.parametrize(
    ("lo", "hi", "sets", "fragment"),
    [
        (1.0, 0.0, (MembershipFunction.gaussian(0, 1),), "lo < hi"),
        (0.0, math.inf, (MembershipFunction.gaussian(0, 1),), "lo < hi"),
        (0.0, 1.0, (), "no sets"),
        (0.0, 1.0, ("not a set",), "expected MembershipFunction"),
    ],
)
def test_partition_validation(lo, hi, sets, fragment):
    with pytest.raises(InvalidValueError, match="FuzzyPartition 'p'") as info:
        FuzzyPartition("p", lo, hi, sets)
    assert fragment in str(info.value)


# --- premises and rule weights ------------------------------------------------------------------


@FAST
@given(st.data(), st.integers(1, 3))
def test_grid_weights_are_a_convex_combination(data, q):
    parts = tuple(data.draw(partitions(name=f"z{j}")) for j in range(q))
    premise = Premise.grid(tuple(f"z{j}" for j in range(q)), parts)
    assert premise.n_premises == q
    assert premise.n_rules == math.prod(p.n_sets for p in parts)
    z = np.array(
        data.draw(st.lists(st.lists(any_z, min_size=q, max_size=q), min_size=1, max_size=5))
    )
    h = premise.weights(z)
    assert h.shape == (z.shape[0], premise.n_rules)
    assert np.all(h >= 0.0)
    np.testing.assert_allclose(h.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(premise.weights(z[0]), h[0])


def test_product_t_norm_against_outer_product():
    p1 = FuzzyPartition(
        "a",
        -2.0,
        2.0,
        (MembershipFunction.gaussian(-1.0, 0.8), MembershipFunction.gaussian(1.0, 1.1)),
    )
    p2 = FuzzyPartition(
        "b",
        -3.0,
        3.0,
        (
            MembershipFunction.gaussian(-2.0, 1.0),
            MembershipFunction.gaussian(0.5, 0.6),
            MembershipFunction.sigmoid(1.0, 3.0),
        ),
    )
    premise = Premise.grid(("a", "b"), (p1, p2))
    for z1, z2 in [(0.3, -0.4), (-1.7, 2.2), (5.0, -9.0), (1.0, 1.0)]:
        c1, c2 = np.clip(z1, -2, 2), np.clip(z2, -3, 3)
        m1 = np.exp(-0.5 * ((c1 - np.array([-1.0, 1.0])) / np.array([0.8, 1.1])) ** 2)
        m2 = np.array(
            [
                math.exp(-0.5 * (c2 + 2.0) ** 2),
                math.exp(-0.5 * ((c2 - 0.5) / 0.6) ** 2),
                1.0 / (1.0 + math.exp(-3.0 * (c2 - 1.0))),
            ]
        )
        nu = np.outer(m1, m2).ravel()  # row-major: first premise varies slowest
        np.testing.assert_allclose(premise.weights([z1, z2]), nu / nu.sum(), rtol=1e-13)


def test_grid_order_matches_paper_example_2():
    part = triangular_partition("q", [-math.pi / 2, 0.0, math.pi / 2])
    premise = Premise.grid(("x1", "x2"), (part, part))
    assert premise.n_rules == 9
    np.testing.assert_array_equal(premise.rule_sets[:3], [[0, 0], [0, 1], [0, 2]])
    np.testing.assert_array_equal(premise.rule_sets[-1], [2, 2])
    assert premise.rule_label(0) == "x1 is about -1.5708 and x2 is about -1.5708"
    assert premise.rule_label(1) == "x1 is about -1.5708 and x2 is about 0"
    assert premise.rule_label(4) == "x1 is about 0 and x2 is about 0"
    # At the centre of rule 5 only rule 5 fires.
    np.testing.assert_array_equal(premise.weights([0.0, 0.0]), np.eye(9)[4])
    with pytest.raises(InvalidValueError, match=r"0\.\.8"):
        premise.rule_label(9)


def test_nan_premise_gives_nan_weights():
    part = triangular_partition("x", [0.0, 1.0])
    premise = Premise.grid(("x", "y"), (part, part))
    h = premise.weights(np.array([[0.5, 0.5], [math.nan, 0.5]]))
    assert np.all(np.isfinite(h[0]))
    assert np.all(np.isnan(h[1]))


def test_zero_total_falls_back_to_uniform():
    part = triangular_partition("x", [0.0, 1.0, 2.0])
    premise = Premise(("x",), (part,), np.array([[0], [2]]))
    np.testing.assert_array_equal(premise.weights([1.0]), [0.5, 0.5])


def test_arrays_drive_rule_weights_into_directly():
    p1 = triangular_partition("x1", [-1.0, 0.0, 1.0])
    p2 = FuzzyPartition("x2", -1.0, 1.0, (MembershipFunction.gaussian(0.0, 0.5),))
    premise = Premise.grid(("x1", "x2"), (p1, p2))
    arrays = premise.arrays()
    assert isinstance(arrays, PremiseArrays)
    assert arrays.lo.dtype == np.float64 and arrays.lo.shape == (2,)
    assert arrays.mf_kind.dtype == np.int64 and arrays.mf_kind.shape == (2, 3)
    assert arrays.mf_par.shape == (2, 3, 4)
    assert arrays.rule_sets.dtype == np.int64 and arrays.rule_sets.shape == (3, 2)
    assert all(a.flags.c_contiguous for a in arrays)
    z = np.array([0.25, 0.3])
    nu = np.empty(3)
    h = np.empty(3)
    rule_weights_into(z, *arrays, nu, h)
    g = math.exp(-0.5 * (0.3 / 0.5) ** 2)
    np.testing.assert_allclose(nu, [0.0, 0.75 * g, 0.25 * g], rtol=1e-14)
    np.testing.assert_allclose(h, premise.weights(z), rtol=1e-15)
    # arrays() hands out copies: mutating them does not change the premise.
    arrays.lo[:] = 99.0
    assert premise.arrays().lo[0] == -1.0


@pytest.mark.parametrize(
    ("rule_sets", "error", "fragment"),
    [
        (np.zeros((4, 3), dtype=np.int64), ShapeError, r"rule_sets has shape \(4, 3\); expected"),
        (np.zeros(4, dtype=np.int64), ShapeError, r"rule_sets has shape \(4,\); expected"),
        (np.array([[0, 3]]), InvalidValueError, r"rule_sets\[0, 1\] = 3"),
        (np.array([[-1, 0]]), InvalidValueError, r"rule_sets\[0, 0\] = -1"),
        (np.array([[0.5, 0.0]]), InvalidValueError, "integer"),
    ],
)
def test_premise_validation(rule_sets, error, fragment):
    part = triangular_partition("x", [0.0, 1.0, 2.0])
    with pytest.raises(error, match=fragment):
        Premise(("x1", "x2"), (part, part), rule_sets)


def test_premise_variable_count_and_z_shape():
    part = triangular_partition("x", [0.0, 1.0])
    with pytest.raises(ShapeError, match="1 variables"):
        Premise(("x1",), (part, part), np.zeros((1, 2), dtype=np.int64))
    premise = Premise.grid(("x1", "x2"), (part, part))
    with pytest.raises(ShapeError, match=r"z has shape \(3,\); expected \(2,\) or \(n_t, 2\)"):
        premise.weights([0.0, 1.0, 2.0])


def test_premise_is_immutable_value():
    part = triangular_partition("x", [0.0, 1.0])
    a = Premise.grid(("x",), (part,))
    b = Premise.grid(("x",), (part,))
    assert a == b and hash(a) == hash(b)
    with pytest.raises(ValueError, match="read-only"):
        a.rule_sets[0, 0] = 1
