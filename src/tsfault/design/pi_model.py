"""The augmented model of the proportional-integral (PI) observer: the fault's exo-model
``f = H ξ``, ``ξ' = S ξ`` (:func:`exo_model`), the rows the fault enters (:func:`fault_rows`),
the augmented matrices (:func:`augment`)::

    Ā_i = [[A_i, E_i H], [0, S]],   B̄_i = [B_i; 0],   C̄_i = [C_i, 0],

the conditions for an observer of it to exist (:func:`pi_conditions`), and the invariant zeros
that cap its decay rate (:func:`slowest_zero_rate`). The LMIs are in
:mod:`tsfault.design.pi_lmi`.
"""

from __future__ import annotations

import math

import numpy as np

from tsfault.design.lmi import undetectable_modes
from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.scaling import equilibrate, relative_rank

__all__ = [
    "EXO_MODELS",
    "augment",
    "exo_disturbance",
    "exo_model",
    "fault_rows",
    "invariant_zeros",
    "pi_conditions",
    "slowest_zero_rate",
]

#: The exo-models of the fault (TOML ``exo``).
EXO_MODELS = ("constant", "polynomial", "sinusoid", "harmonic")


def exo_model(exo: str, m: int, *, order: int = 1, omega: float | None = None):
    """``(S, H)`` of the fault model ``f = H ξ``, ``ξ' = S ξ`` for ``m`` channels.

    ``"constant"``: ``S = 0``, ``H = I_m``. ``"polynomial"``: per channel a nilpotent Jordan
    chain ``ξ = (f, f', …, f^(order))`` of ``order + 1`` states, ``H`` picks ``f``.
    ``"sinusoid"``: per channel ``[[0, ω], [−ω, 0]]``, ``H`` picks the first state.
    ``"harmonic"``: per channel a bias and a sinusoid, ``blkdiag(0, [[0, ω], [−ω, 0]])``,
    ``f = ξ_bias + ξ_sin``.
    """
    if exo == "constant":
        return np.zeros((m, m)), np.eye(m)
    if exo == "polynomial":
        k = int(order)
        if k != order or k < 0:
            raise InvalidValueError(f"exo_order = {order!r}; expected an integer >= 0")
        blk = np.eye(k + 1, k=1)
        h = np.zeros((1, k + 1))
        h[0, 0] = 1.0
    elif exo in ("sinusoid", "harmonic"):
        if omega is None or not (math.isfinite(float(omega)) and float(omega) > 0):
            raise InvalidValueError(
                f"exo = {exo!r} needs omega, a finite frequency > 0 rad/s; found {omega!r}"
            )
        w = float(omega)
        rot = np.array([[0.0, w], [-w, 0.0]])
        if exo == "sinusoid":
            blk, h = rot, np.array([[1.0, 0.0]])
        else:
            blk = np.zeros((3, 3))
            blk[1:, 1:] = rot
            h = np.array([[1.0, 1.0, 0.0]])
    else:
        raise InvalidValueError(f"exo = {exo!r}; expected one of {', '.join(EXO_MODELS)}")
    S = np.kron(np.eye(m), blk)
    H = np.kron(np.eye(m), h)
    return S, H


def exo_disturbance(exo: str, m: int, *, order: int = 1) -> np.ndarray:
    """``N_ξ`` (q, k): where the part ``w`` of ``ξ'`` the exo-model misses enters, for the
    robust design: the fault's derivative for ``"constant"``, the last state of each chain
    (``f^(order+1)``) for ``"polynomial"``, every state for ``"sinusoid"``/``"harmonic"``."""
    if exo == "polynomial":
        k = int(order) + 1
        last = np.zeros((k, 1))
        last[-1, 0] = 1.0
        return np.kron(np.eye(m), last)
    q = {"constant": 1, "sinusoid": 2, "harmonic": 3}[exo] * m
    return np.eye(q)


def fault_rows(B: np.ndarray, tol: float = 1e-12):
    """Acceleration coordinates: the rows ``R`` of the states the fault drives, if the ``B_i``
    (L, n, m) are zero outside exactly ``m`` common rows and every ``G_i = B_i[R]`` is
    invertible; then ``B_i = E G_i`` with ``E = I[:, R]`` and the fault is estimated as
    ``φ = G μ``. Returns ``(R, G (L, m, m))``, or ``(None, reason)``."""
    B = np.asarray(B, float)
    L, n, m = B.shape
    scale = float(np.max(np.abs(B)))
    rows = [r for r in range(n) if np.any(np.abs(B[:, r, :]) > tol * scale)]
    if len(rows) != m:
        return None, (
            f"the B_i have nonzero entries in {len(rows)} row(s) {[r + 1 for r in rows]}; "
            f"acceleration coordinates need exactly m = {m} rows that every B_i shares"
        )
    G = B[:, rows, :]
    for i in range(L):
        c = np.linalg.cond(G[i])
        if not np.isfinite(c) or c > 1e10:
            return None, f"B_{i + 1} restricted to rows {[r + 1 for r in rows]} is singular"
    return tuple(rows), G


def augment(A, E, C, S, H):
    """``(Ā (L, N, N), C̄ (L, p, N))`` with ``Ā_i = [[A_i, E_i H], [0, S]]``,
    ``C̄_i = [C_i, 0]``, ``N = n + dim ξ``; ``E`` (L, n, m) or (n, m)."""
    A = np.asarray(A, float)
    C = np.asarray(C, float)
    L, n = A.shape[0], A.shape[1]
    E = np.asarray(E, float)
    if E.ndim == 2:
        E = np.repeat(E[None], L, axis=0)
    if C.ndim == 2:
        C = np.repeat(C[None], L, axis=0)
    q = S.shape[0]
    if E.shape[:2] != (L, n) or H.shape != (E.shape[2], q):
        raise ShapeError(
            f"fault input matrices have shape {E.shape} and H {H.shape}; expected "
            f"({L}, {n}, m) and (m, {q})"
        )
    N = n + q
    Ab = np.zeros((L, N, N))
    Ab[:, :n, :n] = A
    Ab[:, :n, n:] = E @ H
    Ab[:, n:, n:] = S
    Cb = np.zeros((L, C.shape[1], N))
    Cb[:, :, :n] = C
    return Ab, Cb


def pi_conditions(A, E, C, S, H, tol: float = 1e-7) -> str | None:
    """``None`` if every rule has ``(A_i, C_i)`` detectable and
    ``rank [[A_i − λI, E_i H V_λ], [C_i, 0]] = n + dim V_λ`` at every eigenvalue ``λ`` of ``S``,
    ``V_λ`` a basis of ``ker(S − λI)`` (for the constant model ``V = I``: the rank
    ``n + dim ξ`` of the textbook condition); together: ``(Ā_i, C̄_i)`` detectable. Else the
    reason."""
    from scipy.linalg import null_space

    A = np.asarray(A, float)
    L, n = A.shape[0], A.shape[1]
    Ab, Cb = augment(A, E, C, S, H)
    lams: np.ndarray | list[complex] = (
        np.unique(np.round(np.linalg.eigvals(S), 12)) if S.size else []
    )
    for i in range(L):
        bad = undetectable_modes(A[i], Cb[i, :, :n], threshold=0.0, tol=tol)
        if bad:
            lam, _smin, rank = bad[0]
            return (
                f"(A_{i + 1}, C_{i + 1}) is not detectable: the mode λ = {lam:.6g} is unstable "
                f"and C_{i + 1} does not see it (PBH rank {rank} < n = {n})"
            )
        EH = Ab[i, :n, n:]
        for lam in lams:
            V = null_space(S - lam * np.eye(S.shape[0]), rcond=1e-9)
            top = np.hstack([A[i] - lam * np.eye(n), EH @ V])
            bot = np.hstack([Cb[i, :, :n], np.zeros((Cb.shape[1], V.shape[1]))])
            # rows and columns equilibrated: the same rank in any units of x, y and the fault
            rank = relative_rank(equilibrate(np.vstack([top, bot])), tol)
            if rank < n + V.shape[1]:
                return (
                    f"rank [[A_{i + 1} − λI, B_{i + 1} H], [C_{i + 1}, 0]] = {rank} < "
                    f"{n + V.shape[1]} (n + the exo-model modes at λ) at the exo-model "
                    f"eigenvalue λ = {complex(lam):.6g}: the fault model is not observable from "
                    "the outputs (the fault-to-output map has a zero at λ, or there are more "
                    "fault channels than outputs)"
                )
        bad = undetectable_modes(Ab[i], Cb[i], threshold=0.0, tol=tol)
        if bad:  # pragma: no cover - implied by the two tests above
            return f"(Ā_{i + 1}, C̄_{i + 1}) is not detectable at λ = {bad[0][0]:.6g}"
    return None


def invariant_zeros(A, B, C) -> np.ndarray:
    """Finite invariant zeros of ``(A, B, C)`` (n, n), (n, m), (p, n): the finite generalised
    eigenvalues of the Rosenbrock pencil ``[[A, B], [C, 0]] − λ [[I, 0], [0, 0]]``. For
    ``p ≠ m`` the outputs are first squared down to their ``m`` strongest directions (the
    zeros found then include the true ones: a conservative answer)."""
    from scipy.linalg import eigvals

    A, B, C = (np.asarray(v, float) for v in (A, B, C))
    n, m = B.shape
    if C.shape[0] != m:
        u, _s, _vt = np.linalg.svd(C, full_matrices=False)
        C = u[:, :m].T @ C if C.shape[0] > m else C
        if C.shape[0] != m:
            return np.zeros(0, complex)
    top = np.hstack([A, B])
    bot = np.hstack([C, np.zeros((m, m))])
    E = np.zeros((n + m, n + m))
    E[:n, :n] = np.eye(n)
    lam = eigvals(np.vstack([top, bot]), E)
    return lam[np.isfinite(lam) & (np.abs(lam) < 1e8)]


def slowest_zero_rate(A, B, C) -> float | None:
    """Smallest ``−Re z`` over the stable finite invariant zeros ``z`` of every
    ``(A_i, B_i, C_i)``; ``None`` if there is none. A zero is a mode the fault-to-output map
    cannot show: a common-P decay rate above it is out of reach (Example 1: −1.89)."""
    A, B, C = (np.asarray(v, float) for v in (A, B, C))
    if C.ndim == 2:
        C = np.repeat(C[None], A.shape[0], axis=0)
    rates = [
        -float(z.real)
        for i in range(A.shape[0])
        for z in invariant_zeros(A[i], B[i], C[i])
        if z.real < 0
    ]
    return min(rates) if rates else None
