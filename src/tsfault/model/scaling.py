"""Units-free numerics: one diagonal balancing of states, inputs and outputs, and relative ranks.

A plant in SI units has Jacobian entries of 1e9 next to 1e-3 (a drive train's stiffness
``K = 2.7e9 N·m/rad`` beside ``J_g = 390 kg·m²``). A rank, observability, zero, relative-degree
or residual test with a tolerance relative to ``‖A‖`` then depends on the units: the same plant
in mrad and kN·m gives another verdict. Every such test in tsfault runs on the BALANCED system

``Ã = D_x⁻¹ A D_x``,  ``B̃ = D_x⁻¹ B D_u``,  ``C̃ = D_y⁻¹ C D_x``

(the change of units ``x = D_x x̃``, ``u = D_u ũ``, ``y = D_y ỹ``), with relative tolerances.

The diagonal ``D = diag(D_x, D_u, D_y)`` equilibrates the entries of the square matrix
``M = [[A, B, 0], [0, 0, 0], [C, 0, 0]]`` (rows and columns indexed by ``x, u, y``) in the log
domain: ``δ = log D`` minimises ``Σ (log|M_ij| + δ_j − δ_i)²`` over the non-zero off-diagonal
entries of every given matrix (all rules of a T–S model at once: one scaling for all of them,
as a common Lyapunov matrix needs). A change of units ``M → D₀⁻¹ M D₀`` shifts every term by
``δ₀_j − δ₀_i``, so the optimum shifts by ``δ₀`` and the balanced matrices are the same in any
units (up to rounding): every test below is exactly scale invariant. The optimum is defined up
to a constant on each connected block of the sparsity graph, which changes no entry of ``M̃``
(the minimum-norm solution is taken).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: Relative tolerance of the rank tests on balanced matrices.
RANK_TOL = 1e-9


def _stack(M) -> np.ndarray:
    a = np.asarray(M, dtype=float)
    return a[None] if a.ndim == 2 else a


@dataclass(frozen=True, eq=False)
class Scaling:
    """Units ``D_x`` (n,), ``D_u`` (m,), ``D_y`` (p,): physical ``x = D_x x̃`` and so on."""

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray

    def A(self, A) -> np.ndarray:
        """``D_x⁻¹ A D_x`` (n, n) or a stack (L, n, n)."""
        return np.asarray(A, dtype=float) * (self.x[None, :] / self.x[:, None])

    def B(self, B) -> np.ndarray:
        """``D_x⁻¹ B D_u``."""
        return np.asarray(B, dtype=float) * (self.u[None, :] / self.x[:, None])

    def C(self, C) -> np.ndarray:
        """``D_y⁻¹ C D_x``."""
        return np.asarray(C, dtype=float) * (self.x[None, :] / self.y[:, None])

    def observer_gain(self, L_tilde) -> np.ndarray:
        """Physical gain ``L = D_x L̃ D_y⁻¹`` (n, p) of a balanced observer gain ``L̃``."""
        return np.asarray(L_tilde, dtype=float) * (self.x[:, None] / self.y[None, :])

    def state_matrix(self, P_tilde) -> np.ndarray:
        """Physical covariance ``P = D_x P̃ D_x`` of a balanced one."""
        return np.asarray(P_tilde, dtype=float) * np.outer(self.x, self.x)

    def lyapunov_matrix(self, P_tilde) -> np.ndarray:
        """Physical ``P = D_x⁻¹ P̃ D_x⁻¹`` of a balanced Lyapunov matrix (``eᵀ P e = ẽᵀ P̃ ẽ``)."""
        return np.asarray(P_tilde, dtype=float) / np.outer(self.x, self.x)

    def equality_gain(self, F_tilde) -> np.ndarray:
        """Physical ``F = D_u⁻¹ F̃ D_y⁻¹`` (m, p) or a stack (L, m, p) of a balanced ``F̃`` in an
        equality ``B̃ᵀ P̃ = F̃ C̃``: then ``Bᵀ P = F C`` with :meth:`lyapunov_matrix`'s ``P``."""
        return np.asarray(F_tilde, dtype=float) / np.multiply.outer(self.u, self.y)

    def model(self, model):
        """The T–S model ``model`` in balanced units: ``(Ã_i, B̃_i, C̃_i)``, ``ã_i = D_x⁻¹ a_i``."""
        return replace(model, A=self.A(model.A), B=self.B(model.B), C=self.C(model.C),
                       affine=np.asarray(model.affine, dtype=float) / self.x[None, :])  # fmt: skip

    def state_weight(self, W) -> np.ndarray:
        """Balanced ``W̃ = D_x⁻¹ W D_x⁻¹`` of a physical state covariance or intensity ``W``."""
        return np.asarray(W, dtype=float) / np.outer(self.x, self.x)


def balance(A, B=None, C=None) -> Scaling:
    """The log-domain equilibration (module doc) of ``A`` (n, n), ``B`` (n, m), ``C`` (p, n),
    each a matrix or a stack of rules (L, ., .). ``B`` or ``C`` ``None``: no inputs / outputs."""
    a = _stack(A)
    n = a.shape[-1]
    b = np.zeros((a.shape[0], n, 0)) if B is None else _stack(B)
    c = np.zeros((a.shape[0], 0, n)) if C is None else _stack(C)
    m, p = b.shape[-1], c.shape[-2]
    blocks = ((a, 0, 0), (b, 0, n), (c, n + m, 0))
    rows, cols, vals = [], [], []
    for mats, r0, c0 in blocks:
        with np.errstate(divide="ignore"):
            logs = np.log(np.abs(mats))
        for k, i, j in zip(*np.nonzero(np.isfinite(logs)), strict=True):
            if r0 + i != c0 + j:
                rows.append(r0 + i)
                cols.append(c0 + j)
                vals.append(logs[k, i, j])
    size = n + m + p
    if not rows:
        one = np.ones(size)
        return Scaling(one[:n], one[n : n + m], one[n + m :])
    # equations delta_i - delta_j = log|M_ij| (the duplicates of several rules average)
    E = np.zeros((len(rows), size))
    E[np.arange(len(rows)), rows] = 1.0
    E[np.arange(len(rows)), cols] -= 1.0
    delta = np.linalg.lstsq(E, np.asarray(vals), rcond=None)[0]
    d = np.exp(delta - np.median(delta))
    d.setflags(write=False)
    return Scaling(d[:n], d[n : n + m], d[n + m :])


def balance_model(model) -> Scaling:
    """One scaling for every rule of a T–S model ``(A_i, B_i, C_i)``."""
    return balance(model.A, model.B, model.C)


def relative_rank(M, tol: float = RANK_TOL) -> int:
    """Number of singular values of ``M`` above ``tol · σ_max(M)`` (0 for a zero matrix)."""
    arr = np.asarray(M)
    if arr.size == 0:
        return 0
    sv = np.linalg.svd(arr, compute_uv=False)
    return int(np.sum(sv > tol * sv[0])) if sv[0] > 0 else 0


def balanced_rank(M, rows=None, cols=None, tol: float = RANK_TOL) -> int:
    """Relative rank of ``diag(rows)⁻¹ M diag(cols)`` (``None``: row and column 2-norm
    equilibration of ``M`` itself, iterated; a rank that does not depend on the units of the
    rows and columns)."""
    arr = np.asarray(M, dtype=float)
    if arr.size == 0:
        return 0
    if rows is None and cols is None:
        arr = equilibrate(arr)
    else:
        r = np.ones(arr.shape[0]) if rows is None else np.asarray(rows, dtype=float)
        c = np.ones(arr.shape[1]) if cols is None else np.asarray(cols, dtype=float)
        arr = arr * (c[None, :] / r[:, None])
    return relative_rank(arr, tol)


def equilibrate(M, sweeps: int = 8) -> np.ndarray:
    """``M`` (real or complex) with its rows and columns scaled to unit 2-norm in turn
    (``sweeps`` times); zero rows and columns stay zero."""
    arr = np.array(M, dtype=complex if np.iscomplexobj(M) else float)
    for _ in range(sweeps):
        r = np.linalg.norm(arr, axis=1)
        arr = arr / np.where(r > 0, r, 1.0)[:, None]
        c = np.linalg.norm(arr, axis=0)
        arr = arr / np.where(c > 0, c, 1.0)[None, :]
    return arr
