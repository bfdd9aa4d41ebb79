"""LMI building blocks, the Clarabel call and the numpy re-check.

The quadratic stability of the blended error system (56)::

    x~' = sum_i sum_j h_i h_j (Ā_i - K_i C_j) x~

with ``V = x~^T P x~`` and decay rate ``alpha`` (``V' <= -2 alpha V``) holds if, with
``Φ_ij = He(P (Ā_i - K_i C_j)) + 2 alpha P`` (``He(X) = X + X^T``),

    Φ_ii < 0  (i = 1..L),      Φ_ij + Φ_ji < 0  (i < j)

(the standard relaxation: ``sum_ij h_i h_j Φ_ij = sum_i h_i² Φ_ii + sum_(i<j) h_i h_j
(Φ_ij + Φ_ji)``). With ``Y_i = P K_i`` the blocks are linear in ``(P, Y_i)``.

Rules of this module: the solver is named (``cvxpy.CLARABEL``); every ``>> 0`` is taken on an
explicitly symmetrised expression; only the status ``"optimal"`` is accepted
(``"optimal_inaccurate"`` is rejected); a solution is only used after its blocks were rebuilt
in numpy from the numeric values and their eigenvalues checked.

cvxpy (about a second to import) is imported only when an LMI is built or solved, so that
importing :mod:`tsfault.design`, checking certificates and loading certified designs from the
disk cache (:mod:`tsfault.design.cache`) do not load it.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from tsfault.errors import DesignError, InvalidValueError, ShapeError

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = [
    "SOLVER",
    "as_stacks",
    "block_max_eigs",
    "certified_decay",
    "closed_loop_eigs",
    "he",
    "scaled_max_eig",
    "solve",
    "sym",
    "undetectable_modes",
]

#: The solver every LMI is solved with (cvxpy's default for SDPs, SCS, is not trusted).
SOLVER = "CLARABEL"


def sym(expr):
    """``(X + X^T) / 2`` for a cvxpy expression or numpy array: the symmetric part."""
    return (expr + expr.T) / 2


def he(expr):
    """``He(X) = X + X^T``."""
    return expr + expr.T


def as_stacks(A_bar, C, K=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate ``A_bar`` (L, n, n), ``C`` (L, p, n) or (p, n), ``K`` (L, n, p) or (n, p).

    Returns float64 copies with ``C`` and ``K`` repeated to ``L`` rules if given once.
    """
    a = np.array(A_bar, dtype=np.float64)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise ShapeError(f"A_bar has shape {a.shape}; expected (L, n, n)")
    L, n = a.shape[0], a.shape[1]
    c = np.array(C, dtype=np.float64)
    if c.ndim == 2:
        c = np.repeat(c[None], L, axis=0)
    if c.ndim != 3 or c.shape[0] != L or c.shape[2] != n:
        raise ShapeError(f"C has shape {np.shape(C)}; expected ({L}, p, {n}) or (p, {n})")
    p = c.shape[1]
    k = None
    if K is not None:
        k = np.array(K, dtype=np.float64)
        if k.ndim == 2:
            k = np.repeat(k[None], L, axis=0)
        if k.shape != (L, n, p):
            raise ShapeError(f"K has shape {np.shape(K)}; expected ({L}, {n}, {p}) or ({n}, {p})")
    for label, arr in (("A_bar", a), ("C", c), ("K", k)):
        if arr is not None and not np.all(np.isfinite(arr)):
            raise InvalidValueError(f"{label} has non-finite entries; expected finite numbers")
    return a, c, k


def scaled_max_eig(X: np.ndarray) -> float:
    """``λ_max(S X_s S)`` of the symmetric part ``X_s`` of ``X``, ``S = diag(|X_kk|^(-1/2))``
    (``S_kk = 1`` where ``X_kk = 0``): a congruence, so the same inertia as ``X_s`` and the
    same sign of ``λ_max``, but in units where the diagonal is ``±1``. A block of a plant in SI
    units (entries from 1e-12 to 1e12 in the plant's coordinates) then keeps its small
    eigenvalues above the rounding of its large ones: the sign test is units-free."""
    Xs = 0.5 * (np.asarray(X, dtype=float) + np.asarray(X, dtype=float).T)
    d = np.abs(np.diag(Xs))
    s = np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)
    return float(np.linalg.eigvalsh(Xs * np.outer(s, s))[-1])


def closed_loop_eigs(A_bar: np.ndarray, C: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of every ``Ā_i - K_i C_j``; complex array (L, L, n), entry ``[i, j]``."""
    L, n = A_bar.shape[0], A_bar.shape[1]
    out = np.zeros((L, L, n), dtype=np.complex128)
    for i in range(L):
        for j in range(L):
            out[i, j] = np.linalg.eigvals(A_bar[i] - K[i] @ C[j])
    return out


def block_max_eigs(
    P: np.ndarray, A_bar: np.ndarray, C: np.ndarray, K: np.ndarray, alpha: float
) -> np.ndarray:
    """Largest eigenvalues of the rebuilt blocks, numpy only; array (L, L).

    Entry ``[i, i]``: ``λ_max(Φ_ii)``; entry ``[i, j] = [j, i]`` (``i != j``):
    ``λ_max(Φ_ij + Φ_ji)`` with ``Φ_ij = He(P (Ā_i - K_i C_j)) + 2 alpha P``.
    """
    L = A_bar.shape[0]
    Ps = 0.5 * (P + P.T)
    phi = np.empty((L, L), dtype=object)
    for i in range(L):
        for j in range(L):
            X = Ps @ (A_bar[i] - K[i] @ C[j])
            phi[i, j] = X + X.T + 2.0 * alpha * Ps
    out = np.zeros((L, L))
    for i in range(L):
        out[i, i] = np.linalg.eigvalsh(0.5 * (phi[i, i] + phi[i, i].T))[-1]
        for j in range(i + 1, L):
            s = phi[i, j] + phi[j, i]
            out[i, j] = out[j, i] = np.linalg.eigvalsh(0.5 * (s + s.T))[-1]
    return out


def certified_decay(P: np.ndarray, A_bar: np.ndarray, C: np.ndarray, K: np.ndarray) -> float:
    """Largest decay rate ``alpha`` for which ``P`` (fixed) satisfies every block, numpy only.

    ``Φ_ii = He(P M_ii) + 2 alpha P < 0`` iff ``alpha < -λ_max(S He(P M_ii) S) / 2`` with
    ``S = P^(-1/2)``, ``M_ij = Ā_i - K_i C_j``; for ``Φ_ij + Φ_ji`` the divisor is 4. Returns
    the minimum over the blocks (negative: this ``P`` shows no stability at all).
    """
    Ps = 0.5 * (P + P.T)
    w, V = np.linalg.eigh(Ps)
    if w[0] <= 0.0:
        return -math.inf
    S = V @ np.diag(w**-0.5) @ V.T
    L = A_bar.shape[0]

    def worst(M: np.ndarray) -> float:
        X = Ps @ M
        B = S @ (X + X.T) @ S
        return float(np.linalg.eigvalsh(0.5 * (B + B.T))[-1])

    best = math.inf
    for i in range(L):
        best = min(best, -worst(A_bar[i] - K[i] @ C[i]) / 2.0)
        for j in range(i + 1, L):
            M = A_bar[i] - K[i] @ C[j] + A_bar[j] - K[j] @ C[i]
            best = min(best, -worst(M) / 4.0)
    return best


def undetectable_modes(
    A: np.ndarray, C: np.ndarray, *, threshold: float = 0.0, tol: float = 1e-6
) -> list[tuple[complex, float, int]]:
    """Modes of ``(A, C)`` with ``Re λ >= threshold`` that ``C`` does not see (PBH test).

    For each eigenvalue ``λ`` of ``A`` (n, n) with ``Re λ >= threshold``, the PBH matrix
    ``[λ I - A; C]`` has rank ``< n`` iff ``λ`` is unobservable. The test runs on the balanced
    pair ``(D⁻¹ A D, D_y⁻¹ C D)`` (:func:`tsfault.model.scaling.balance`: the same verdict in
    any units of the states and outputs). Rank deficiency: smallest singular value
    ``<= tol * max(|λ|, ||Ã||, ||C̃||)``. Returns ``(λ, σ_min, rank)`` per such mode (empty
    list: every mode with ``Re λ >= threshold`` is observable).
    """
    from tsfault.model.scaling import balance

    n = A.shape[0]
    sc = balance(A, None, C)
    At, Ct = sc.A(A), sc.C(C)
    base = max(float(np.linalg.norm(At, 2)), float(np.linalg.norm(Ct, 2)) if C.size else 0.0)
    found = []
    for lam in np.linalg.eigvals(A):
        if lam.real < threshold:
            continue
        pbh = np.vstack([lam * np.eye(n) - At, Ct.astype(np.complex128)])
        sv = np.linalg.svd(pbh, compute_uv=False)
        scale = max(base, abs(lam))
        if scale == 0.0 or sv[-1] <= tol * scale:
            rank = int(np.sum(sv > tol * scale))
            found.append((complex(lam), float(sv[-1]), rank))
    return found


def solve(problem: cp.Problem, what: str) -> str:
    """Solve ``problem`` with Clarabel; return the status, which must be ``"optimal"``.

    Raises :class:`DesignError` on a solver failure or any other status (``"infeasible"``,
    ``"unbounded"``, ``"optimal_inaccurate"``, ...), naming ``what``. Warnings cvxpy emits
    during the solve (e.g. "Solution may be inaccurate") are captured and quoted in the error;
    they never escape (the status decides).
    """
    import cvxpy as cp

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            raise DesignError(f"{what}: the solver {SOLVER} failed: {exc}") from None
    status = str(problem.status)
    if status != cp.OPTIMAL:
        notes = "; ".join(sorted({str(w.message) for w in caught}))
        raise DesignError(
            f"{what}: {SOLVER} returned status {status!r}; expected 'optimal' "
            "('optimal_inaccurate' is not accepted)" + (f" [cvxpy: {notes}]" if notes else "")
        )
    return status


def check_alpha(alpha: float) -> float:
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise InvalidValueError(f"alpha is {alpha!r}; expected a number >= 0") from None
    if not (math.isfinite(a) and a >= 0.0):
        raise InvalidValueError(f"alpha is {alpha!r}; expected a finite decay rate >= 0")
    return a
