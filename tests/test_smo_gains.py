"""Theorem 1 (§3.1): partition, check, design and the relaxed design, re-checked independently.

Every matrix of Theorem 1 is recomputed here from its definition: ``A^0 = A - K C``,
``A^M`` by the equivalent-control formula on ``ker M`` (coordinate-free, no partition),
``A^s`` by (29) written out again.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from tsfault.design.smo_gains import (
    RelaxedDesign,
    Theorem1Check,
    Theorem1Design,
    check_theorem1,
    design_relaxed,
    design_theorem1,
    equivalent_dynamics,
    lyapunov_rate_matrix,
    theorem1_partition,
)
from tsfault.errors import DesignError, NotApplicableError, ShapeError
from tsfault.examples import paper_example1 as ex1
from tsfault.model import TSModel

MODELS = {"published": ex1.ts_model_published, "derived": ex1.ts_model_derived}


# --------------------------------------------------------------------------------------------
# independent recomputations
# --------------------------------------------------------------------------------------------


def a_s(M, A0):
    """(29), written out."""
    G = M.T @ M
    return 0.5 * (G @ A0 + A0.T @ G)


def sliding_dynamics_eigs(A0, B, M):
    """Eigenvalues of the sliding motion on ker M by the equivalent control, no partition.

    With ``ν_eq`` keeping ``s = M e = 0``: ``e' = (I - B (M B)^-1 M) A0 e`` on ``ker M``.
    """
    N = null_space(M)
    P = np.eye(A0.shape[0]) - B @ np.linalg.solve(M @ B, M)
    return np.linalg.eigvals(np.linalg.pinv(N) @ P @ A0 @ N)


def obs_rank(A, C):
    n = A.shape[0]
    return np.linalg.matrix_rank(np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)]))


def assert_theorem1_holds(model, K, F, *, alpha):
    """The three conditions of Theorem 1, numpy only, for every rule."""
    for i in range(model.n_rules):
        A, B, C = model.A[i], model.B[i], model.C[i]
        A0 = A - K[i] @ C
        M = F[i] @ C
        assert np.max(np.linalg.eigvals(A0).real) < 0
        am = sliding_dynamics_eigs(A0, B, M)
        assert np.max(am.real) <= -alpha + 1e-7
        S = a_s(M, A0)
        scale = np.linalg.norm(M, 2) ** 2 * np.linalg.norm(A0, 2)
        assert np.max(np.linalg.eigvalsh(S)) <= 1e-10 * scale
        # the structure behind it: ker M is A0-invariant
        N = null_space(M)
        assert np.linalg.norm(M @ A0 @ N) <= 1e-9 * np.linalg.norm(M) * np.linalg.norm(A0)


# --------------------------------------------------------------------------------------------
# constructed plants where Theorem 1 can hold
# --------------------------------------------------------------------------------------------


def plant_p_equals_m() -> TSModel:
    """n = 2, p = m = 1, B_i = [b_i; 0] like Example 1, and C = [1, 1] a left eigenvector.

    ``C A_1 = 1 · C``, ``C A_2 = 3 · C`` (unstable modes C sees); ``ker C = span(1, -1)`` is
    A_i-invariant with eigenvalues -2.5 and -2: these modes are unobservable (necessarily, for
    p = m: module docstring fact 2) but stable.
    """
    A = np.array([[[-2.0, 0.5], [3.0, 0.5]], [[-1.0, 1.0], [4.0, 2.0]]])
    B = np.array([[[1.0], [0.0]], [[0.5], [0.0]]])
    return TSModel(A, B, np.array([[1.0, 1.0]]), ex1.premise(), name="constructed p = m")


def plant_p_greater_m() -> TSModel:
    """n = 3, p = 2, m = 1, observable; F must lie in the left null space of C A (I - C^+ C)."""
    A = np.random.default_rng(3).normal(size=(2, 3, 3))
    B = np.array([[[1.0], [0.0], [0.0]], [[2.0], [0.0], [0.0]]])
    C = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 1.0]])
    return TSModel(A, B, C, ex1.premise(), name="constructed p > m")


# --------------------------------------------------------------------------------------------
# partition (25)-(26)
# --------------------------------------------------------------------------------------------


def test_partition_example1_reorders_to_x2_x1():
    part = theorem1_partition(ex1.ts_model_published().B)
    assert part.exists and part.common and part.reordered
    assert part.nonzero_rows == ((0,), (0,))
    assert part.n1 == 1 and part.n2 == 1
    np.testing.assert_array_equal(part.perm, [1, 0])
    b = ex1.ts_model_published().B
    for i in range(2):
        assert np.all(b[i][part.perm][:1] == 0)  # B_i = [0; B_i2] in (x2, x1)
    assert "(x2, x1)" in part.message and "reordered" in part.message


def test_partition_without_reordering_and_per_rule():
    part = theorem1_partition(np.array([[0.0], [2.0]]))
    assert part.exists and not part.reordered
    np.testing.assert_array_equal(part.perm, [0, 1])
    per_rule = theorem1_partition(np.array([[[1.0], [0.0], [0.0]], [[0.0], [1.0], [0.0]]]))
    assert per_rule.exists and not per_rule.common
    np.testing.assert_array_equal(per_rule.perms, [[1, 2, 0], [0, 2, 1]])
    assert "different permutations" in per_rule.message
    with pytest.raises(NotApplicableError):
        _ = per_rule.perm


def test_partition_does_not_exist_and_the_check_says_why():
    A = np.array([[-1.0, 0.0], [0.0, -2.0]])
    B = np.array([[1.0], [1.0]])  # two nonzero rows, one input
    part = theorem1_partition(B)
    assert not part.exists and part.perms is None
    assert "does not exist" in part.message
    model = TSModel.linear(A, B, np.array([[1.0, 0.0]]))
    chk = check_theorem1(model, np.zeros((2, 1)), np.ones((1, 1)))
    assert not chk.holds
    assert chk.rules[0].AM is None and "partition" in chk.rules[0].AM_reason
    assert any(f.startswith("(25)-(26)") for f in chk.failures)
    with pytest.raises(NotApplicableError, match="does not exist"):
        design_theorem1(model)


# --------------------------------------------------------------------------------------------
# the check on the paper's gains
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["published", "derived"])
def test_check_paper_gains_recomputed_independently(which):
    model = MODELS[which]()
    K, F = ex1.OBSERVER_GAINS, ex1.SLIDING_F
    chk = check_theorem1(model, K, F)
    assert isinstance(chk, Theorem1Check)
    for i, r in enumerate(chk.rules):
        A, B, C = model.A[i], model.B[i], model.C[i]
        A0 = A - K[i] @ C
        M = F[i] @ C
        np.testing.assert_allclose(r.A0, A0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            np.sort_complex(r.A0_eigs), np.sort_complex(np.linalg.eigvals(A0)), atol=1e-12
        )
        # A^M: (28) in (x2, x1) by hand, and the coordinate-free sliding motion
        Ar, Mr = A0[[1, 0]][:, [1, 0]], M[:, [1, 0]]
        am_hand = Ar[0, 0] - Ar[0, 1] * Mr[0, 0] / Mr[0, 1]
        np.testing.assert_allclose(r.AM, [[am_hand]], rtol=1e-12)
        np.testing.assert_allclose(sliding_dynamics_eigs(A0, B, M).real, [am_hand], rtol=1e-10)
        np.testing.assert_allclose(am_hand, -1.89, rtol=1e-12)  # zero of 3 s + 5.67
        assert r.AM_hurwitz
        S = a_s(M, A0)
        np.testing.assert_allclose(r.As, S, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r.As_max, np.max(np.linalg.eigvalsh(S)), rtol=1e-12)
        assert r.As_max > 1.0 and not r.As_ok
        assert not r.gain_can_fix_As and not r.some_F_can_fix_As
    # A_1^0 is Hurwitz; A_2^0 has an unstable eigenvalue (+0.84 published, +0.87 derived)
    assert chk.rules[0].A0_hurwitz and not chk.rules[1].A0_hurwitz
    unstable = float(np.max(chk.rules[1].A0_eigs.real))
    assert unstable == pytest.approx(0.8443 if which == "published" else 0.8714, abs=1e-3)
    assert not chk.holds
    assert sum(f.startswith("(22)") for f in chk.failures) == 1
    assert sum(f.startswith("(29)") for f in chk.failures) == 2
    text = chk.summary()
    assert "NOT Hurwitz" in text and "do NOT hold" in text and "Assumption 1" in text
    with pytest.raises(dataclasses.FrozenInstanceError):
        chk.holds = True  # type: ignore[misc]
    with pytest.raises(ValueError):
        chk.rules[0].A0[0, 0] = 1.0


@pytest.mark.parametrize("f", [-7.0, 0.01, 3.31, 100.0])
@pytest.mark.parametrize("k", [(0.0, 0.0), (0.34, 0.0854), (-5.0, 20.0)])
def test_example1_am_does_not_depend_on_k_or_f(f, k):
    """With p = m the K and F terms cancel in (28): A^M is the zero dynamics, -1.89."""
    model = ex1.ts_model_published()
    chk = check_theorem1(model, np.array(k).reshape(2, 1), np.array([[f]]))
    for r in chk.rules:
        np.testing.assert_allclose(r.AM, [[-1.89]], rtol=1e-11)


def test_equivalent_dynamics_is_28():
    rng = np.random.default_rng(1)
    A0, M = rng.normal(size=(4, 4)), rng.normal(size=(2, 4))
    AM = equivalent_dynamics(A0, M, 2)
    np.testing.assert_allclose(
        AM, A0[:2, :2] - A0[:2, 2:] @ np.linalg.inv(M[:, 2:]) @ M[:, :2], rtol=1e-12
    )
    # = the sliding motion on ker M for B = [0; I] (equivalent control)
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(AM)),
        np.sort_complex(sliding_dynamics_eigs(A0, B, M)),
        atol=1e-9,
    )
    with pytest.raises(ShapeError, match="square"):
        equivalent_dynamics(A0, M, 1)
    with pytest.raises(ValueError, match="singular"):
        equivalent_dynamics(A0, np.hstack([M[:, :2], np.zeros((2, 2))]), 2)


def test_check_reports_non_square_m2():
    chk = check_theorem1(ex1.ts_model_published(), ex1.OBSERVER_GAINS, np.ones((2, 2, 1)))
    assert chk.rules[0].AM is None and "square" in chk.rules[0].AM_reason
    assert any(f.startswith("(27)") for f in chk.failures)


def test_check_rejects_bad_shapes():
    with pytest.raises(ShapeError, match="K has shape"):
        check_theorem1(ex1.ts_model_published(), np.zeros((2, 3, 1)), ex1.SLIDING_F)
    with pytest.raises(ShapeError, match="F has shape"):
        check_theorem1(ex1.ts_model_published(), ex1.OBSERVER_GAINS, np.zeros((2, 1, 2)))


# --------------------------------------------------------------------------------------------
# the structural fact for p = 1
# --------------------------------------------------------------------------------------------

entries = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


@settings(deadline=None, max_examples=60)
@given(
    st.integers(2, 5).flatmap(
        lambda n: st.tuples(
            st.lists(entries, min_size=n * n, max_size=n * n),
            st.lists(entries, min_size=n, max_size=n),
            st.floats(0.0, 3.0),
        )
    )
)
def test_p1_eigenvalues_of_As(data):
    """A^s = ½(m w^T + w m^T), w = A0^T m: nonzero eigenvalues ½(m·w ± |m||w|), λ_max >= 0."""
    a_flat, m_list, c = data
    n = len(m_list)
    A0 = np.array(a_flat).reshape(n, n)
    m = np.array(m_list)
    if np.linalg.norm(m) < 1e-3:
        m = m + np.eye(n)[0]
    M = m[None, :]
    S = lyapunov_rate_matrix(M, A0)
    np.testing.assert_allclose(S, a_s(M, A0), rtol=1e-13, atol=1e-13)
    w = A0.T @ m
    scale = np.linalg.norm(m) ** 2 * max(1.0, np.linalg.norm(A0, 2))
    eigs = np.linalg.eigvalsh(S)
    pair = 0.5 * np.array(
        [
            m @ w - np.linalg.norm(m) * np.linalg.norm(w),
            m @ w + np.linalg.norm(m) * np.linalg.norm(w),
        ]
    )
    # spectrum = {pair} ∪ {0 (n - 2 times)}
    expected = np.sort(np.concatenate([pair, np.zeros(n - 2)]))
    np.testing.assert_allclose(eigs, expected, atol=1e-10 * scale)
    assert eigs[-1] >= -1e-10 * scale
    # equality iff w = -c m: make A0^T m = -c m and λ_max(A^s) vanishes
    A0c = A0 - np.outer(m, m @ A0 + c * m) / (m @ m)
    np.testing.assert_allclose(A0c.T @ m, -c * m, atol=1e-10 * scale)
    assert abs(np.max(np.linalg.eigvalsh(a_s(M, A0c)))) <= 1e-9 * scale
    # and otherwise it is strictly positive, by the gap from anti-parallel
    w_perp = w - (w @ m) / (m @ m) * m
    if np.linalg.norm(w_perp) > 1e-2 * max(1.0, np.linalg.norm(w)):
        assert eigs[-1] > 0.0


def test_example1_lambda_max_positive_for_every_gain_infimum_zero():
    """For Example 1, λ_max(A_1^s) > 0 for all K; it tends to 0+ only as C K -> +∞."""
    model = ex1.ts_model_published()
    A, C = model.A[0], model.C[0]
    M = C  # F = 1 (A^s scales with F²)
    v = np.array([[3.0], [2.0]]) / 13.0  # C v = 1
    values = []
    for k in [0.0, 1.0, 10.0, 100.0, 1000.0, 1e4]:
        A0 = A - k * v @ C
        values.append(float(np.max(np.linalg.eigvalsh(a_s(M, A0)))))
    assert all(x > 0 for x in values)
    assert all(b < a for a, b in itertools.pairwise(values))
    assert values[-1] < 1e-2 * values[0]
    rng = np.random.default_rng(0)
    for _ in range(200):
        K = rng.normal(scale=10.0, size=(2, 1))
        assert np.max(np.linalg.eigvalsh(a_s(M, A - K @ C))) > 0


# --------------------------------------------------------------------------------------------
# design_theorem1
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["published", "derived"])
def test_example1_theorem1_is_impossible(which):
    with pytest.raises(DesignError) as info:
        design_theorem1(MODELS[which]())
    msg = str(info.value)
    assert "cannot be satisfied" in msg and "rule(s) 1, 2" in msg
    assert "λ_max(A_i^s)" in msg and "left-invariance" in msg
    assert "Assumption 1" in msg and "no K_i, F_i" in msg
    assert "[[ 0.9831 -1.4746]]" in msg  # residual of C A_1 - Γ C at Γ = 1.6723
    assert "1.6723" in msg


def test_design_p_equals_m_plant_satisfies_theorem1():
    model = plant_p_equals_m()
    for i in range(2):  # C is a left eigenvector of A_i, hence (A_i, C) is unobservable
        C, A = model.C[i], model.A[i]
        assert np.linalg.matrix_rank(np.vstack([C, C @ A])) == 1
        assert obs_rank(A, C) == 1
    des = design_theorem1(model, alpha=1.0)
    assert isinstance(des, Theorem1Design) and des.status == "certified"
    assert des.check.holds and des.partition.reordered
    assert_theorem1_holds(model, des.gains, des.F, alpha=1.0)
    for i in range(2):
        M = des.F[i] @ model.C[i]
        np.testing.assert_allclose(M @ model.B[i], [[1.0]], rtol=1e-12)  # F normalised
        A0 = model.A[i] - des.gains[i] @ model.C[i]
        np.testing.assert_allclose(M @ A0, -des.Lambda[i] @ M, atol=1e-12)
    # A^M is fixed (the unobservable modes -2.5, -2): a faster alpha is refused, with the bound
    with pytest.raises(DesignError, match=r"choose alpha < 2"):
        design_theorem1(model, alpha=3.0)


def test_design_p_greater_m_observable_plant_satisfies_theorem1():
    model = plant_p_greater_m()
    for i in range(2):
        assert obs_rank(model.A[i], model.C[i]) == 3  # Assumption 1 holds here
    des = design_theorem1(model, alpha=1.0, sliding_rate=2.0)
    assert des.check.holds
    assert all(c is not None and c.solver == "CLARABEL" for c in des.AM_certificates)
    assert_theorem1_holds(model, des.gains, des.F, alpha=1.0)
    for i in range(2):
        A0 = model.A[i] - des.gains[i] @ model.C[i]
        eig = np.linalg.eigvals(A0)
        # eig A^0 = eig A^M ∪ {-sliding_rate}
        assert np.min(np.abs(eig + 2.0)) < 1e-8
    # an F whose rows are not in the left null space of C A (I - C^+ C) is refused
    with pytest.raises(DesignError, match="given F"):
        design_theorem1(model, F=np.array([[1.0, 0.0]]))


def test_design_refuses_rank_cb_zero():
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    model = TSModel.linear(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    with pytest.raises(NotApplicableError, match=r"rank\(C_1 B_1\) = 0"):
        design_theorem1(model)
    with pytest.raises(NotApplicableError, match="strategy 1 does not apply"):
        design_relaxed(model)


# --------------------------------------------------------------------------------------------
# design_relaxed
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["published", "derived"])
def test_relaxed_design_example1(which):
    model = MODELS[which]()
    alpha = 0.5
    rd = design_relaxed(model, alpha=alpha)
    assert isinstance(rd, RelaxedDesign)
    K = rd.gains
    for i in range(2):
        for j in range(2):
            eig = np.linalg.eigvals(model.A[i] - K[i] @ model.C[j])
            assert np.max(eig.real) < -alpha + 1e-9  # common C: A_i - K_i C_j = A_i^0
    # the common P, rebuilt here
    P = rd.lmi.P
    assert np.min(np.linalg.eigvalsh(P)) > 0
    for i in range(2):
        for j in range(i, 2):

            def phi(a, b):
                X = P @ (model.A[a] - K[a] @ model.C[b])
                return X + X.T + 2 * alpha * P

            blk = phi(i, i) if i == j else phi(i, j) + phi(j, i)
            assert np.max(np.linalg.eigvalsh(blk)) < 0
    # F_i = (C B_i)^-1, A^M = -1.89 Hurwitz, and (29) fails: reported, not hidden
    for i in range(2):
        np.testing.assert_allclose(rd.F[i] @ model.C[i] @ model.B[i], [[1.0]], rtol=1e-12)
        r = rd.check.rules[i]
        np.testing.assert_allclose(r.AM, [[-1.89]], rtol=1e-11)
        assert r.As_max > 0 and r.As_max == pytest.approx(
            np.max(np.linalg.eigvalsh(a_s(rd.F[i] @ model.C[i], model.A[i] - K[i] @ model.C[i])))
        )
    assert not rd.theorem1_holds
    assert "deviation from Theorem 1" in rd.deviation and "(29)" in rd.deviation
