"""Theorem 1 of the paper (§3.1): the partition (25)–(27), A^M (28), A^s (29) and helpers.

The structural facts behind the check and the design are stated in
:mod:`tsfault.design.smo_gains`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsfault.errors import InvalidValueError, NotApplicableError, ShapeError
from tsfault.model.ts_model import TSModel

# --------------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------------


def _freeze(arr):
    if arr is None:
        return None
    out = np.ascontiguousarray(arr)
    out.setflags(write=False)
    return out


def _nonneg(name: str, value: float, *, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is {value!r}; expected a number") from None
    ok = math.isfinite(v) and (v > 0.0 if positive else v >= 0.0)
    if not ok:
        raise InvalidValueError(
            f"{name} is {value!r}; expected a finite number {'> 0' if positive else '>= 0'}"
        )
    return v


def _stack(name: str, value, L: int, shape_tail: tuple[int | None, int | None]) -> np.ndarray:
    """``value`` as an (L, r, c) float stack; a single (r, c) matrix is repeated."""
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is not a numeric array: {value!r}") from None
    if a.ndim == 2:
        a = np.repeat(a[None], L, axis=0)
    r, c = shape_tail
    exp = f"({L}, {r if r is not None else 'q'}, {c}) or ({r if r is not None else 'q'}, {c})"
    if a.ndim != 3 or a.shape[0] != L:
        raise ShapeError(f"{name} has shape {np.shape(value)}; expected {exp}")
    if (r is not None and a.shape[1] != r) or (c is not None and a.shape[2] != c):
        raise ShapeError(f"{name} has shape {np.shape(value)}; expected {exp}")
    if not np.all(np.isfinite(a)):
        raise InvalidValueError(f"{name} has non-finite entries; expected finite numbers")
    return a


def _model(model) -> TSModel:
    if not isinstance(model, TSModel):
        raise InvalidValueError(f"model is {type(model).__name__}; expected a TSModel")
    return model


def _fmt_eigs(eigs) -> str:
    if eigs is None:
        return "n/a"
    parts = []
    for z in np.sort_complex(np.asarray(eigs, dtype=np.complex128)):
        if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
            parts.append(f"{z.real:.4g}")
        else:
            parts.append(f"{z.real:.4g}{z.imag:+.4g}j")
    return "[" + ", ".join(parts) + "]"


def _row_space_residual(X: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best ``Γ`` with ``X ≈ Γ C`` (least squares) and the residual ``X - Γ C``."""
    Cp = np.linalg.pinv(C)
    G = X @ Cp
    return G, X - G @ C


# --------------------------------------------------------------------------------------------
# the partition (25)-(26)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Theorem1Partition:
    """State reordering that puts ``B_i`` in the form ``[0; B_i2]`` of (25)–(26).

    Attributes
    ----------
    exists : bool
        Every ``B_i`` has at most ``m`` nonzero rows (else no permutation gives ``[0; B_i2]``
        with ``B_i2`` (m, m) and ``M_i2`` of (27) cannot be square).
    perms : int array (L, n) or None
        Per rule, ``z = x[perm]`` puts ``e^1`` (n1 entries) first and ``e^2`` (m entries, the
        rows where ``B_i`` is nonzero, padded with zero rows if fewer) last; ``None`` if the
        partition does not exist. Inside ``e^1`` and ``e^2`` the original order is kept.
    common : bool
        The same permutation serves every rule (the union of the nonzero rows has at most
        ``m`` elements).
    reordered : bool
        Some ``perm`` is not the identity: the paper's coordinates must be reordered.
    n1, n2 : int
        Sizes of ``e^1`` and ``e^2`` (``n2 = m``; ``n1 = n - m``).
    nonzero_rows : tuple of tuples of int
        Per rule, the 0-based rows of ``B_i`` with an entry ``> tol * max(1, max |B|)``.
    B2_rank : tuple of int
        Per rule, ``rank B_i2`` (``m`` for a full-rank ``B_i``, Assumption 1); 0 if the
        partition does not exist.
    message : str
    """

    exists: bool
    perms: np.ndarray | None
    common: bool
    reordered: bool
    n1: int
    n2: int
    nonzero_rows: tuple[tuple[int, ...], ...]
    B2_rank: tuple[int, ...]
    message: str

    @property
    def perm(self) -> np.ndarray:
        """The common permutation (n,); raises if the rules need different ones."""
        if self.perms is None or not self.common:
            raise NotApplicableError(
                f"partition: a common permutation was asked for; found {self.message}"
            )
        return self.perms[0]


def theorem1_partition(B, *, tol: float = 1e-12) -> Theorem1Partition:
    """State reordering for ``B_i = [0; B_i2]`` (25)–(26); ``B`` (L, n, m), (n, m) or a model.

    A row of ``B_i`` counts as nonzero if an entry exceeds ``tol * max(1, max |B|)``. If the
    union over the rules of the nonzero rows has at most ``m`` elements one permutation serves
    all rules (``common``); otherwise each rule gets its own (each local observer (20) is
    analysed on its own in Theorem 1, so per-rule coordinates are legitimate there). A rule
    with more than ``m`` nonzero rows has no such partition (``exists`` False).

    Example 1 (``B_i = [b_i; 0]``): ``perm = (1, 0)``, the reordered state is ``(x2, x1)``.
    """
    if isinstance(B, TSModel):
        B = B.B
    tol = _nonneg("tol", tol)
    try:
        b = np.array(B, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidValueError(f"B is not a numeric array: {B!r}") from None
    if b.ndim == 2:
        b = b[None]
    if b.ndim != 3 or b.shape[1] < 1 or b.shape[2] < 1:
        raise ShapeError(f"B has shape {np.shape(B)}; expected (L, n, m) or (n, m)")
    if not np.all(np.isfinite(b)):
        raise InvalidValueError("B has non-finite entries; expected finite numbers")
    L, n, m = b.shape
    if m > n:
        raise ShapeError(f"B has shape {b.shape}; expected m = {m} <= n = {n} inputs")
    thr = tol * max(1.0, float(np.max(np.abs(b))))
    nz = tuple(
        tuple(int(j) for j in np.flatnonzero(np.max(np.abs(b[i]), axis=1) > thr)) for i in range(L)
    )
    too_many = [i for i in range(L) if len(nz[i]) > m]
    if too_many:
        detail = "; ".join(
            f"B_{i + 1} has {len(nz[i])} nonzero rows {[r + 1 for r in nz[i]]}" for i in too_many
        )
        msg = (
            f"the partition B_i = [0; B_i2] of (25)-(26) does not exist: {detail}; expected at "
            f"most m = {m} (then M_i2 of (27) cannot be square and A_i^M (28) is undefined)"
        )
        return Theorem1Partition(
            exists=False,
            perms=None,
            common=False,
            reordered=False,
            n1=n - m,
            n2=m,
            nonzero_rows=nz,
            B2_rank=(0,) * L,
            message=msg,
        )

    def perm_for(rows: set[int]) -> np.ndarray:
        rows = set(rows)
        rest = [j for j in range(n) if j not in rows]
        while len(rows) < m:  # pad e^2 with zero rows of B, taken from the end
            rows.add(rest.pop())
        return np.array(rest + sorted(rows), dtype=np.int64)

    union = set().union(*map(set, nz))
    common = len(union) <= m
    perms = np.stack([perm_for(union) if common else perm_for(set(nz[i])) for i in range(L)])
    reordered = bool(np.any(perms != np.arange(n)))
    ranks = tuple(int(np.linalg.matrix_rank(b[i][perms[i]][n - m :])) for i in range(L))
    names = [f"x{j + 1}" for j in range(n)]
    if common:
        order = "(" + ", ".join(names[j] for j in perms[0]) + ")"
        msg = (
            f"common partition, state order {order}"
            + (" (reordered)" if reordered else " (no reordering needed)")
            + f"; e^1 has {n - m}, e^2 has {m} entries"
        )
    else:
        msg = "the rules need different permutations: " + "; ".join(
            f"rule {i + 1}: (" + ", ".join(names[j] for j in perms[i]) + ")" for i in range(L)
        )
    if any(r < m for r in ranks):
        msg += "; rank B_i2 = " + ", ".join(map(str, ranks)) + f" (< m = {m} violates Assumption 1)"
    return Theorem1Partition(
        exists=True,
        perms=_freeze(perms),
        common=common,
        reordered=reordered,
        n1=n - m,
        n2=m,
        nonzero_rows=nz,
        B2_rank=ranks,
        message=msg,
    )


# --------------------------------------------------------------------------------------------
# the matrices (28), (29)
# --------------------------------------------------------------------------------------------


def equivalent_dynamics(A0, M, n1: int) -> np.ndarray:
    """``A^M = A^0_11 - A^0_12 M_2^-1 M_1`` (28), in reordered coordinates; array (n1, n1).

    ``A0`` (n, n) and ``M`` (q, n) are already reordered (``e = [e^1; e^2]``, ``e^1`` of size
    ``n1``); ``M_2 = M[:, n1:]`` must be square (``q = n - n1``) and invertible. On the surface
    ``s = M_1 e^1 + M_2 e^2 = 0``, ``e^2 = -M_2^-1 M_1 e^1`` and (25) becomes (33).
    """
    a0 = np.asarray(A0, dtype=np.float64)
    m_ = np.asarray(M, dtype=np.float64)
    n = a0.shape[0]
    if a0.shape != (n, n) or m_.ndim != 2 or m_.shape[1] != n or not (0 <= n1 <= n):
        raise ShapeError(
            f"A0 {a0.shape}, M {m_.shape}, n1 = {n1}; expected (n, n), (q, n), 0 <= n1 <= n"
        )
    M1, M2 = m_[:, :n1], m_[:, n1:]
    if M2.shape[0] != M2.shape[1]:
        raise ShapeError(f"M_2 has shape {M2.shape}; expected a square matrix for (28)")
    if M2.size and np.linalg.cond(M2) > 1e12:
        raise InvalidValueError(
            f"M_2 is singular (condition number {np.linalg.cond(M2):.3g}); expected invertible"
        )
    return a0[:n1, :n1] - a0[:n1, n1:] @ np.linalg.solve(M2, M1)


def lyapunov_rate_matrix(M, A0) -> np.ndarray:
    """``A^s = ½ (M^T M A^0 + A^0^T M^T M)`` (29); ``M`` (q, n), ``A0`` (n, n); array (n, n).

    ``V = ½ s^T s`` (30) along ``e' = A^0 e`` has ``V' = e^T A^s e`` (31).
    """
    m_ = np.asarray(M, dtype=np.float64)
    a0 = np.asarray(A0, dtype=np.float64)
    G = m_.T @ m_
    X = G @ a0
    return 0.5 * (X + X.T)


# --------------------------------------------------------------------------------------------
# structure: which F allow λ_max(A^s) <= 0 at all
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Structure:
    N: np.ndarray  # C A (I - C^+ C), (p, n)
    Gamma: np.ndarray  # least-squares C A ≈ Γ C, (p, p)
    residual: float  # ||N||_F / ||C A||_F (relative)
    F: np.ndarray | None  # a feasible F (m, p) with F C B = I, or None
    dim: int  # dimension of the left null space of N
    reason: str  # why F is None


def _structure(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: float) -> _Structure:
    p = C.shape[0]
    m = B.shape[1]
    CA = C @ A
    Gamma, N = _row_space_residual(CA, C)
    scale = max(float(np.linalg.norm(CA)), 1e-300)
    rel = float(np.linalg.norm(N)) / scale
    U, s, _ = np.linalg.svd(N)
    thr = tol * max(1.0, float(np.linalg.norm(C, 2) * np.linalg.norm(A, 2)))
    rank = int(np.sum(s > thr))
    Z = U[:, rank:]  # (p, d): Z^T N = 0
    d = p - rank
    if d < m:
        return _Structure(
            N,
            Gamma,
            rel,
            None,
            d,
            f"the left null space of C A (I - C^+ C) has dimension {d} < m = {m}",
        )
    ZCB = Z.T @ C @ B
    r = int(np.linalg.matrix_rank(ZCB, tol=thr))
    if r < m:
        return _Structure(
            N,
            Gamma,
            rel,
            None,
            d,
            f"every admissible F gives rank(F C B) <= {r} < m = {m}, so M B and M_2 are singular",
        )
    F = np.linalg.pinv(ZCB) @ Z.T
    return _Structure(N, Gamma, rel, F, d, "")
