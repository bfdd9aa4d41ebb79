"""The T–S model, paper (3)–(6) and (11)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model import Premise, TSModel, triangular_partition

FAST = settings(deadline=None, max_examples=40)
entries = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


def premise_with(n_rules: int) -> Premise:
    return Premise.grid(
        ("z",), (triangular_partition("z", list(range(n_rules)), lo=-1, hi=n_rules),)
    )


def random_model(rng: np.random.Generator, n_rules=3, n=4, m=2, p=2) -> TSModel:
    return TSModel(
        rng.normal(size=(n_rules, n, n)),
        rng.normal(size=(n_rules, n, m)),
        rng.normal(size=(n_rules, p, n)),
        premise_with(n_rules),
    )


@st.composite
def linear_systems(draw):
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, 3))
    p = draw(st.integers(1, 3))
    A = draw(hnp.arrays(np.float64, (n, n), elements=entries))
    B = draw(hnp.arrays(np.float64, (n, m), elements=entries))
    C = draw(hnp.arrays(np.float64, (p, n), elements=entries))
    x = draw(hnp.arrays(np.float64, (n,), elements=entries))
    u = draw(hnp.arrays(np.float64, (m,), elements=entries))
    mu = draw(hnp.arrays(np.float64, (m,), elements=entries))
    return A, B, C, x, u, mu


@FAST
@given(linear_systems(), st.floats(-1e6, 1e6) | st.sampled_from([-math.inf, math.inf]))
def test_one_rule_model_equals_its_linear_system(system, z):
    A, B, C, x, u, mu = system
    model = TSModel.linear(A, B, C, name="lin")
    assert (model.n_rules, model.n_states, model.n_inputs, model.n_outputs) == (
        1,
        *A.shape[:1],
        B.shape[1],
        C.shape[0],
    )
    h = model.premise.weights([z])
    np.testing.assert_array_equal(h, [1.0])
    np.testing.assert_allclose(model.rhs(x, u, h=h), A @ x + B @ u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        model.rhs(x, u, mu, h=h), A @ x + B @ u + B @ mu, rtol=1e-12, atol=1e-11
    )
    np.testing.assert_allclose(model.output(x, h=h), C @ x, rtol=1e-12, atol=1e-12)


def test_blend_of_one_hot_weights_returns_that_rule():
    model = random_model(np.random.default_rng(1))
    for i in range(model.n_rules):
        A, B, C = model.blend(np.eye(model.n_rules)[i])
        Ai, Bi, Ci = model.local_matrices(i)
        np.testing.assert_array_equal(A, Ai)
        np.testing.assert_array_equal(B, Bi)
        np.testing.assert_array_equal(C, Ci)


@FAST
@given(st.lists(st.floats(0, 1), min_size=3, max_size=3).filter(lambda w: sum(w) > 1e-3))
def test_blend_and_rhs_are_the_weighted_sums(w):
    model = random_model(np.random.default_rng(2))
    h = np.array(w) / sum(w)
    A, B, C = model.blend(h)
    np.testing.assert_allclose(A, sum(h[i] * model.A[i] for i in range(3)), atol=1e-12)
    np.testing.assert_allclose(B, sum(h[i] * model.B[i] for i in range(3)), atol=1e-12)
    np.testing.assert_allclose(C, sum(h[i] * model.C[i] for i in range(3)), atol=1e-12)
    x, u, mu = np.arange(4.0), np.array([1.0, -2.0]), np.array([0.5, 0.25])
    np.testing.assert_allclose(model.rhs(x, u, mu, h=h), A @ x + B @ (u + mu), atol=1e-10)
    np.testing.assert_allclose(model.output(x, h=h), C @ x, atol=1e-10)


def test_c_single_matrix_is_broadcast_and_arrays_are_read_only():
    C = np.array([[1.0, 0.0, 2.0]])
    A = np.zeros((2, 3, 3))
    model = TSModel(A, np.ones((2, 3, 1)), C, premise_with(2))
    assert model.C.shape == (2, 1, 3)
    np.testing.assert_array_equal(model.C[1], C)
    for stack in (model.A, model.B, model.C):
        assert not stack.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            stack[0, 0, 0] = 1.0
    # The caller's arrays are not frozen.
    A[0, 0, 0] = 5.0
    assert model.A[0, 0, 0] == 0.0


def test_error_names_the_matrix_and_both_shapes():
    premise = premise_with(2)
    A = [np.eye(4), np.eye(4)]
    with pytest.raises(ShapeError, match=r"^B_2 has shape \(5, 2\); expected \(4, 2\)$"):
        TSModel(A, [np.ones((4, 2)), np.ones((5, 2))], np.ones((1, 4)), premise)
    with pytest.raises(ShapeError, match=r"^A_2 has shape \(3, 3\); expected \(4, 4\)$"):
        TSModel([np.eye(4), np.eye(3)], np.ones((2, 4, 2)), np.ones((1, 4)), premise)
    with pytest.raises(ShapeError, match=r"^A_1 has shape \(4, 3\); expected \(4, 4\)$"):
        TSModel(np.ones((2, 4, 3)), np.ones((2, 4, 2)), np.ones((1, 4)), premise)
    with pytest.raises(ShapeError, match=r"^B_1 has shape \(3, 2\); expected \(4, 2\)$"):
        TSModel(A, np.ones((2, 3, 2)), np.ones((1, 4)), premise)
    with pytest.raises(ShapeError, match=r"^C has shape \(1, 3\); expected \(1, 4\)$"):
        TSModel(A, np.ones((2, 4, 2)), np.ones((1, 3)), premise)
    with pytest.raises(ShapeError, match=r"^C_2 has shape \(1, 3\); expected \(1, 4\)$"):
        TSModel(A, np.ones((2, 4, 2)), [np.ones((1, 4)), np.ones((1, 3))], premise)
    with pytest.raises(ShapeError, match=r"A has 3 matrices; expected 2 \(premise.n_rules\)"):
        TSModel(np.ones((3, 4, 4)), np.ones((2, 4, 2)), np.ones((1, 4)), premise)
    with pytest.raises(ShapeError, match=r"^B has shape \(4, 2\); expected \(n_rules"):
        TSModel(A, np.ones((4, 2)), np.ones((1, 4)), premise)


def test_non_finite_entry_is_named():
    A = np.zeros((2, 2, 2))
    A[1, 0, 1] = math.nan
    with pytest.raises(InvalidValueError, match=r"A_2 has the non-finite entry nan at \[0, 1\]"):
        TSModel(A, np.ones((2, 2, 1)), np.ones((1, 2)), premise_with(2))
    with pytest.raises(InvalidValueError, match="B_1 is not a numeric matrix"):
        TSModel(
            np.zeros((2, 2, 2)), [[["a"], ["b"]], [[1.0], [2.0]]], np.ones((1, 2)), premise_with(2)
        )


@pytest.mark.parametrize(
    ("h", "error", "fragment"),
    [
        ([0.5, 0.5], ShapeError, r"h has shape \(2,\); expected \(3,\)"),
        ([1.2, -0.2, 0.0], InvalidValueError, r"h\[1\] = -0.2; expected weights >= 0"),
        ([0.5, 0.2, 0.2], InvalidValueError, "h sums to"),
        ([math.nan, 0.5, 0.5], InvalidValueError, "non-finite"),
    ],
)
def test_weight_validation(h, error, fragment):
    model = random_model(np.random.default_rng(4))
    with pytest.raises(error, match=fragment):
        model.blend(h)
    with pytest.raises(error, match=fragment):
        model.rhs(np.zeros(4), np.zeros(2), h=h)


def test_vector_shapes_and_names_are_checked():
    model = random_model(np.random.default_rng(5))
    h = [1.0, 0.0, 0.0]
    with pytest.raises(ShapeError, match=r"x has shape \(3,\); expected \(4,\)"):
        model.rhs(np.zeros(3), np.zeros(2), h=h)
    with pytest.raises(ShapeError, match=r"mu has shape \(1,\); expected \(2,\)"):
        model.rhs(np.zeros(4), np.zeros(2), np.zeros(1), h=h)
    with pytest.raises(ShapeError, match=r"state_names has 2 names; expected 4"):
        TSModel(model.A, model.B, model.C, model.premise, state_names=("a", "b"))
    named = TSModel.linear(np.eye(2), np.ones((2, 1)), np.eye(2), state_names=["x1", "x2"])
    assert named.state_names == ("x1", "x2")
    with pytest.raises(InvalidValueError, match=r"0\.\.2"):
        model.local_matrices(3)


def test_premise_must_match_rule_count_and_model_is_a_value():
    rng = np.random.default_rng(6)
    model = random_model(rng)
    again = TSModel(model.A, model.B, model.C, premise_with(3))
    assert model == again and hash(model) == hash(again)
    with pytest.raises(InvalidValueError, match="expected Premise"):
        TSModel(model.A, model.B, model.C, "rules")
