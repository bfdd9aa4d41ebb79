"""The unknown-input observer (UIO) of a T–S model: structure, conditions and gain LMI.

Structure (Chen, Patton & Zhang 1996, in the T–S form of Chadli, Ichalal and coworkers; the
notes' section (d)): with the fault directions of every rule ``R̄ = [B_1 … B_L]`` (n, L m)
and one output matrix ``C`` (p, n),

    H = R̄ (C R̄)^+,    T = I − H C,

so that ``T B_i = 0`` for every rule **iff** ``rank(C R̄) = rank(R̄)`` (then ``H C R̄ = R̄``).
The observer ``ζ' = Σ h_i [N_i ζ + L_i y]``, ``x̂ = ζ + H y`` with

    N_i = T A_i − K_i C,    L_i = K_i (I − C H) + T A_i H

has the error ``e = x − x̂``, ``e' = Σ h_i N_i e`` on the T–S model, whatever the fault.

Gain LMI (common ``P``): ``P ≥ I``, ``P ≤ s I``,
``He(P T A_i − W_i C) + 2 α P ≤ −margin I`` for every rule (``C`` is common, so the vertex
conditions give the blend), ``[[κ I, W_iᵀ], [W_i, I]] ≥ 0`` (``‖W_i‖ ≤ √κ``), minimising
``κ + cond_weight · s``; ``K_i = P^-1 W_i``.

The modes of ``T A_i`` that ``C`` does not see (PBH) are not moved by any ``K_i``: with
``rank(C R̄) = rank(R̄)`` they are the invariant zeros of ``(A_i, R̄, C)`` (Darouach, Zasadzinski
& Xu 1994, Thm 1; Chen & Patton 1999, §3.2). An unstable one means no UIO exists; a stable one
caps the decay rate (``α < −Re λ``).

cvxpy is imported only inside :func:`design_uio_gains`; every solution is re-checked in numpy
(:func:`check_uio_gains`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from tsfault._validate import freeze as _freeze
from tsfault.design.lmi import SOLVER, check_alpha, solve, sym, undetectable_modes
from tsfault.errors import DesignError, InvalidValueError, NotApplicableError, ShapeError
from tsfault.model.ts_model import TSModel

__all__ = [
    "UIODesign",
    "UIOStructure",
    "check_uio_gains",
    "design_uio_gains",
    "observer_matrices",
    "uio_structure",
]

#: Relative tolerance of the rank tests (singular values above ``tol * largest``).
RANK_TOL = 1e-9


def _rank(M: np.ndarray, tol: float = RANK_TOL) -> int:
    if M.size == 0:
        return 0
    sv = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(sv > tol * max(float(sv[0]), 1e-300))) if sv[0] > 0 else 0


@dataclass(frozen=True, eq=False)
class UIOStructure:
    """``H`` (n, p), ``T`` (n, n), ``R̄`` (n, L m), ``C`` (p, n), ``TA`` (L, n, n) of a model,
    the ranks, the residuals ``max ‖T B_i‖`` and ``‖H C R̄ − R̄‖``, and per rule the modes
    of ``T A_i`` that ``C`` does not see (the invariant zeros of ``(A_i, R̄, C)``)."""

    H: np.ndarray
    T: np.ndarray
    R: np.ndarray
    C: np.ndarray
    TA: np.ndarray
    rank_R: int
    rank_CR: int
    decoupling_residual: float
    zeros: tuple[tuple[complex, ...], ...]

    @property
    def slowest_zero(self) -> float:
        """Largest real part over the zeros of every rule (``-inf`` without zeros)."""
        re = [z.real for zs in self.zeros for z in zs]
        return max(re) if re else -math.inf


def uio_structure(model: TSModel) -> UIOStructure:
    """The UIO matrices of ``model``; NotApplicableError with the reason if no UIO exists.

    Refused: output matrices that differ by rule (``H`` needs one ``C``);
    ``rank(C R̄) < rank(R̄)`` (the fault cannot be decoupled: e.g. a robot whose ``C B = 0``);
    an unstable invariant zero (a mode of some ``T A_i`` with ``Re λ ≥ 0`` that ``C`` does not
    see); a fault that reaches no output (``R̄ = 0``).
    """
    if not isinstance(model, TSModel):
        raise InvalidValueError(f"model is {type(model).__name__}; expected a TSModel")
    name = model.name or "T–S model"
    C = np.asarray(model.C[0])
    spread = float(np.max(np.abs(model.C - C[None])))
    if spread > RANK_TOL * float(np.max(np.abs(C))):
        raise NotApplicableError(
            f"{name}: the unknown-input observer needs one output matrix C for every rule "
            f"(H = R̄ (C R̄)^+ and T = I − H C); the C_i differ by up to {spread:.3g}"
        )
    L, n, _m = model.B.shape
    R = np.concatenate(list(model.B), axis=1)  # (n, L m)
    CR = C @ R
    rank_R, rank_CR = _rank(R), _rank(CR)
    if rank_R == 0:
        raise NotApplicableError(f"{name}: every B_i is zero: no fault to estimate")
    if rank_CR != rank_R:
        cb = ", ".join(
            f"C B_{i + 1} = {np.round(C @ model.B[i], 6).tolist()}" for i in range(min(L, 2))
        )
        cb += ", …" if L > 2 else ""
        raise NotApplicableError(
            f"{name}: the unknown-input observer needs rank(C R̄) = rank(R̄) with R̄ = [B_1 … "
            f"B_{L}] (the fault must show in y' so that T = I − H C can remove it); here "
            f"rank(C R̄) = {rank_CR} < rank(R̄) = {rank_R} ({cb}). A fault of relative degree "
            "> 1 needs strategy 2 (kind 's2') or a PI observer"
        )
    H = R @ np.linalg.pinv(CR)
    T = np.eye(n) - H @ C
    resid = max(
        float(np.linalg.norm(H @ CR - R)),
        *(float(np.linalg.norm(T @ model.B[i])) for i in range(L)),
    ) / max(1.0, float(np.linalg.norm(R)))
    TA = np.stack([T @ model.A[i] for i in range(L)])
    zeros = tuple(
        tuple(lam for lam, _s, _r in undetectable_modes(TA[i], C, threshold=-np.inf))
        for i in range(L)
    )
    for i, zs in enumerate(zeros):
        bad = ", ".join(f"{z:.6g}" for z in zs if z.real >= 0.0)
        if bad:
            raise NotApplicableError(
                f"{name}: rule {i + 1} has the invariant zero(s) {bad} "
                f"of (A_{i + 1}, R̄, C) in the closed right half-plane: T A_{i + 1} has a mode C "
                "does not see that no gain K_i moves, so no unknown-input observer exists "
                "(the plant is non-minimum phase from the fault to y)"
            )
    return UIOStructure(
        H=_freeze(H), T=_freeze(T), R=_freeze(R), C=_freeze(C), TA=_freeze(TA),
        rank_R=rank_R, rank_CR=rank_CR, decoupling_residual=resid, zeros=zeros,
    )  # fmt: skip


def observer_matrices(st: UIOStructure, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``N_i = T A_i − K_i C`` (L, n, n) and ``L_i = K_i (I − C H) + T A_i H`` (L, n, p)."""
    p = st.C.shape[0]
    N = np.stack([st.TA[i] - K[i] @ st.C for i in range(K.shape[0])])
    Lg = np.stack([K[i] @ (np.eye(p) - st.C @ st.H) + st.TA[i] @ st.H for i in range(K.shape[0])])
    return _freeze(N), _freeze(Lg)


@dataclass(frozen=True, eq=False)
class UIODesign:
    """A certified UIO gain design (or the numpy check of given gains, ``P`` then ``None``
    unless given).

    ``gains`` K_i (L, n, p); ``P`` (n, n); ``alpha`` the requested decay rate;
    ``block_max_eig`` (L,) ``λ_max(He(P N_i) + 2αP)``, all ``< 0``; ``decay_of_P`` the largest
    rate this ``P`` certifies; ``N_eigs`` (L, n) eigenvalues of ``N_i``; ``gain_norms`` (L,);
    ``structure`` the :class:`UIOStructure`.
    """

    gains: np.ndarray
    P: np.ndarray | None
    alpha: float
    block_max_eig: np.ndarray | None
    P_min_eig: float | None
    decay_of_P: float | None
    N_eigs: np.ndarray
    gain_norms: np.ndarray
    structure: UIOStructure
    solver_status: str
    message: str

    def summary(self) -> str:
        st = self.structure
        zeros = "; ".join(
            f"rule {i + 1}: {', '.join(f'{z:.4g}' for z in zs) or 'none'}"
            for i, zs in enumerate(st.zeros)
        )
        lines = [
            f"unknown-input observer: rank(C R̄) = rank(R̄) = {st.rank_R}; "
            f"H = {np.array2string(st.H, precision=4, suppress_small=True)}".replace("\n", ""),
            f"  decoupling residual max(‖T B_i‖, ‖H C R̄ − R̄‖)/‖R̄‖ = {st.decoupling_residual:.2e}",
            f"  invariant zeros (modes of T A_i that C does not see): {zeros}",
        ]
        for i, k in enumerate(self.gains):
            ks = np.array2string(k, precision=4, suppress_small=True).replace("\n", " ")
            lines.append(f"  K_{i + 1} = {ks}")
        lines.append(
            f"  max Re eig(N_i) = {float(np.max(self.N_eigs.real)):.4g}; max ||K_i|| = "
            f"{float(np.max(self.gain_norms)):.4g}"
        )
        if self.P is not None:
            lines.append(
                f"  LMI He(P T A_i − W_i C) + 2αP < 0 at alpha = {self.alpha:g}: largest "
                f"re-checked block eigenvalue "
                f"{float(np.max(cast(np.ndarray, self.block_max_eig))):.3g}, "
                f"λ_min(P) = {self.P_min_eig:.4g}, P certifies decay {self.decay_of_P:.4g}"
            )
        lines.append(f"  {self.message}")
        return "\n".join(lines)


def _decay_of(P: np.ndarray, N: np.ndarray) -> float:
    """Largest ``α`` with ``He(P N_i) + 2αP ≤ 0`` for every rule (numpy)."""
    w, V = np.linalg.eigh(P)
    S = V @ np.diag(w**-0.5) @ V.T
    worst = max(float(np.linalg.eigvalsh(S @ (P @ Ni + Ni.T @ P) @ S)[-1]) for Ni in N)
    return -worst / 2.0


def check_uio_gains(
    st: UIOStructure, K, *, P=None, alpha: float = 0.0, name: str = "UIO gains",
    status: str = "given",
) -> UIODesign:  # fmt: skip
    """The numpy check of gains ``K`` (L, n, p) (and of a Lyapunov matrix ``P`` if given).

    With ``P``: DesignError unless ``P > 0`` and every ``He(P N_i) + 2αP < 0``.
    """
    K = np.asarray(K, dtype=float)
    L, n = st.TA.shape[0], st.TA.shape[1]
    p = st.C.shape[0]
    if K.shape != (L, n, p):
        raise ShapeError(f"UIO gains K have shape {K.shape}; expected ({L}, {n}, {p})")
    N, _ = observer_matrices(st, K)
    eigs = np.stack([np.linalg.eigvals(Ni) for Ni in N])
    norms = np.array([np.linalg.norm(Ki, 2) for Ki in K])
    blocks = p_min = decay = None
    msg = f"{name}: {status} gains, max Re eig(N_i) = {float(np.max(eigs.real)):.4g}"
    if P is not None:
        P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
        blocks = np.array([np.linalg.eigvalsh(P @ Ni + Ni.T @ P + 2.0 * alpha * P)[-1] for Ni in N])
        p_min = float(np.linalg.eigvalsh(P)[0])
        if not (np.all(np.isfinite(K)) and p_min > 0.0 and np.all(blocks < 0.0)):
            raise DesignError(
                f"{name}: {SOLVER} reported 'optimal' but the numpy re-check failed: largest "
                f"block eigenvalue {float(np.max(blocks)):.3e} (rule "
                f"{int(np.argmax(blocks)) + 1}), λ_min(P) = {p_min:.3e}; expected every "
                "He(P N_i) + 2αP < 0 and P > 0"
            )
        decay = _decay_of(P, N)
        msg = (
            f"{name}: certified decay rate alpha = {alpha:g} (common P, {L} rule(s)); "
            f"max Re eig(N_i) = {float(np.max(eigs.real)):.4g}"
        )
    return UIODesign(
        gains=_freeze(K), P=None if P is None else _freeze(P), alpha=float(alpha),
        block_max_eig=None if blocks is None else _freeze(blocks), P_min_eig=p_min,
        decay_of_P=decay, N_eigs=eigs, gain_norms=_freeze(norms), structure=st,
        solver_status=status, message=msg,
    )  # fmt: skip


def _positive(name: str, value) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise InvalidValueError(f"{name} = {value!r}; expected a finite number > 0")
    return v


def design_uio_gains(
    model: TSModel,
    *,
    alpha: float = 0.5,
    margin: float = 1e-3,
    max_gain_norm: float | None = None,
    cond_weight: float = 1e-3,
    name: str = "UIO design",
) -> UIODesign:
    """Gains ``K_i`` with ``He(P T A_i − W_i C) + 2αP ≤ −margin I``, ``K_i = P^-1 W_i``.

    Raises NotApplicableError (no UIO, :func:`uio_structure`), DesignError (a zero slower than
    ``alpha``; Clarabel status other than optimal; the numpy re-check fails).
    """
    st = uio_structure(model)
    alpha = check_alpha(alpha)
    margin = _positive("margin", margin)
    cond_weight = _positive("cond_weight", cond_weight)
    if max_gain_norm is not None:
        max_gain_norm = _positive("max_gain_norm", max_gain_norm)
    if st.slowest_zero >= -alpha:
        raise DesignError(
            f"{name}: the invariant zero at {st.slowest_zero:.6g} of (A_i, R̄, C) is a pole of "
            f"N_i that no gain moves, slower than the requested decay rate alpha = {alpha:g}; "
            f"choose alpha < {-st.slowest_zero:.6g}"
        )
    import cvxpy as cp

    L, n = st.TA.shape[0], st.TA.shape[1]
    p = st.C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    W = [cp.Variable((n, p)) for _ in range(L)]
    kappa, s_max = cp.Variable(nonneg=True), cp.Variable(nonneg=True)
    eye_n, eye_p = np.eye(n), np.eye(p)
    cons = [sym(P) - eye_n >> 0, s_max * eye_n - sym(P) >> 0]
    for i in range(L):
        X = P @ st.TA[i] - W[i] @ st.C
        cons.append(-sym(X + X.T + 2.0 * alpha * P) - margin * eye_n >> 0)
        cons.append(sym(cp.bmat([[kappa * eye_p, W[i].T], [W[i], eye_n]])) >> 0)
    if max_gain_norm is not None:
        cons.append(kappa <= max_gain_norm**2)
    problem = cp.Problem(cp.Minimize(kappa + cond_weight * s_max), cons)
    try:
        status = solve(problem, name)
    except DesignError as exc:
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise DesignError(
                f"{exc}: no common P >= I satisfies He(P T A_i − W_i C) + 2αP < 0 at alpha = "
                f"{alpha:g}; try a smaller alpha or margin, or a larger max_gain_norm"
            ) from None
        raise
    Pn = 0.5 * (P.value + cast(np.ndarray, P.value).T)  # solved: solve() raised otherwise
    K = np.stack([np.linalg.solve(Pn, cast(np.ndarray, Wi.value)) for Wi in W])
    return check_uio_gains(st, K, P=Pn, alpha=alpha, name=name, status=status)
