"""Observer gains for (56): certificates re-checked here independently, refusals explained."""

from __future__ import annotations

import ast
import dataclasses
import pathlib

import cvxpy as cp
import numpy as np
import pytest

from tsfault.design import (
    DesignResult,
    GainCheck,
    check_gains,
    design_for_inverse,
    design_observer_gains,
    lmi,
)
from tsfault.errors import DesignError
from tsfault.inverse import ts_inverse
from tsfault.model import TSModel

SRC = pathlib.Path(__file__).resolve().parents[1] / "src" / "tsfault"


def independent_blocks(P, A_bar, C, K, alpha):
    """λ_max of Φ_ii and Φ_ij + Φ_ji, written again from the definition (not lmi.py)."""
    L = len(A_bar)
    out = []
    for i in range(L):
        for j in range(i, L):

            def phi(a, b):
                M = P @ (A_bar[a] - K[a] @ C[b])
                return M + M.T + 2 * alpha * P

            blk = phi(i, i) if i == j else phi(i, j) + phi(j, i)
            out.append(np.max(np.linalg.eigvalsh(blk)))
    return np.array(out)


def assert_certificate(res: DesignResult, A_bar, C):
    A_bar, C = np.asarray(A_bar), np.asarray(C)
    L = A_bar.shape[0]
    if C.ndim == 2:
        C = np.repeat(C[None], L, axis=0)
    K = res.gains
    P = res.P
    np.testing.assert_allclose(P, P.T, atol=0)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    assert np.all(independent_blocks(P, A_bar, C, K, res.alpha) < 0)
    for i in range(L):
        for j in range(L):
            eig = np.linalg.eigvals(A_bar[i] - K[i] @ C[j])
            assert np.max(eig.real) < 0
            np.testing.assert_allclose(
                np.sort_complex(eig), np.sort_complex(res.closed_loop_eigs[i, j]), atol=1e-8
            )
        # V' <= -2 alpha V for rule i alone: every eigenvalue of Ā_i - K_i C_i has Re <= -alpha
        assert np.max(np.linalg.eigvals(A_bar[i] - K[i] @ C[i]).real) <= -res.alpha + 1e-9
    np.testing.assert_allclose(res.gain_norms, [np.linalg.norm(k, 2) for k in K])
    assert np.all(res.gain_norms <= np.sqrt(res.kappa) * (1 + 1e-6))


def test_example2_design_is_certified():
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    inv = ts_inverse(ex2.ts_model_published())
    res = design_for_inverse(inv, alpha=0.5)
    assert res.status == "certified" and res.solver == "CLARABEL"
    assert res.solver_status == "optimal"
    assert res.gains.shape == (9, 4, 2)
    assert_certificate(res, inv.A_bar, inv.C)
    assert res.decay_of_P >= 0.5 - 1e-9
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.alpha = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.gains[0, 0, 0] = 0.0


def test_example1_design_is_certified_and_the_zero_stays():
    ex1 = pytest.importorskip("tsfault.examples.paper_example1")
    inv = ts_inverse(ex1.ts_model_derived())
    res = design_observer_gains(inv.A_bar, inv.C, alpha=0.5)
    assert_certificate(res, inv.A_bar, inv.C)
    # the plant's zero at -1.89 is unobservable from C in Ā_i: no gain moves it
    for i in range(2):
        assert np.min(np.abs(res.closed_loop_eigs[i, i] + 1.89)) < 1e-8
    # a decay rate beyond the zero is impossible, and the message says why
    with pytest.raises(DesignError, match=r"λ = -1\.89.*slower than the requested decay"):
        design_observer_gains(inv.A_bar, inv.C, alpha=2.0)


def test_non_minimum_phase_plant_is_refused_with_the_zero():
    """(s - 1)/((s + 1)(s + 2)): the zero s = 1 is an undetectable unstable mode of Ā."""
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[-1.0, 1.0]])
    inv = ts_inverse(TSModel.linear(A, B, C))
    with pytest.raises(DesignError) as info:
        design_for_inverse(inv)
    msg = str(info.value)
    assert "unstable zero dynamics" in msg and "non-minimum phase" in msg
    assert "λ = 1" in msg and "Ā_1" in msg


def test_gain_cap_makes_the_lmi_infeasible():
    A_bar = np.array([[[0.0, 1.0], [0.0, 0.0]]])
    C = np.array([[1.0, 0.0]])
    with pytest.raises(DesignError, match=r"status 'infeasible'.*PBH test"):
        design_observer_gains(A_bar, C, alpha=1.0, max_gain_norm=0.1)
    res = design_observer_gains(A_bar, C, alpha=1.0, max_gain_norm=100.0)
    assert_certificate(res, A_bar, C)


def test_solver_is_clarabel_and_inaccurate_is_rejected(monkeypatch):
    seen = {}

    class FakeProblem:
        status = "optimal_inaccurate"

        def solve(self, **kwargs):
            seen.update(kwargs)

    with pytest.raises(DesignError, match="optimal_inaccurate"):
        lmi.solve(FakeProblem(), "fake")
    assert seen == {"solver": cp.CLARABEL}


def _paper_gain_check(model):
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    inv = ts_inverse(model)
    K = np.array(ex2.PAPER_OBSERVER_GAINS)
    return inv, K, check_gains(inv.A_bar, inv.C, K, alpha=0.0)


@pytest.mark.parametrize("which", ["published", "derived"])
def test_check_gains_on_the_papers_example2_gains_is_consistent(which):
    ex2 = pytest.importorskip("tsfault.examples.paper_example2")
    model = ex2.ts_model_published() if which == "published" else ex2.ts_model_derived()
    inv, K, gc = _paper_gain_check(model)
    assert isinstance(gc, GainCheck)
    for i in range(9):
        for j in range(9):
            eig = np.linalg.eigvals(inv.A_bar[i] - K[i] @ inv.C[j])
            assert gc.max_real[i, j] == pytest.approx(np.max(eig.real), abs=1e-9)
            assert bool(gc.hurwitz[i, j]) == bool(np.max(eig.real) < 0)
    assert gc.all_hurwitz == bool(np.all(gc.hurwitz))
    assert gc.diagonal_hurwitz == bool(np.all(np.diag(gc.hurwitz)))
    if gc.common_P:
        assert np.min(np.linalg.eigvalsh(gc.P)) > 0
        assert np.all(independent_blocks(gc.P, inv.A_bar, inv.C, K, 0.0) < 0)
    text = gc.summary()
    assert "Hurwitz" in text and "common Lyapunov matrix" in text
    assert ("yes" if gc.common_P else "no") in text


def test_check_gains_reports_bad_gains():
    A_bar = np.array([[[0.0, 1.0], [0.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]]])
    C = np.array([[1.0, 0.0]])
    K = np.zeros((2, 2, 1))
    gc = check_gains(A_bar, C, K)
    assert not gc.diagonal_hurwitz and not gc.all_hurwitz and not gc.common_P
    assert gc.lmi_bound >= 0
    assert "no" in gc.summary()
    # Hurwitz rules whose blend is not quadratically stable: the classic switching pair
    A1 = np.array([[-0.1, 1.0], [-10.0, -0.1]])
    A2 = np.array([[-0.1, 10.0], [-1.0, -0.1]])
    gc2 = check_gains(np.array([A1, A2]), np.zeros((1, 2)), np.zeros((2, 2, 1)))
    assert gc2.diagonal_hurwitz and not gc2.common_P


def test_layering_inverse_does_not_import_design_or_cvxpy():
    for path in (SRC / "inverse").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(
                    ("cvxpy", "tsfault.design", "tsfault.estimators", "tsfault.sim")
                ), f"{path.name} imports {name}"
