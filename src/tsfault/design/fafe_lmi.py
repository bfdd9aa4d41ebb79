"""LMI design of the fast adaptive fault estimator (FAFE, Zhang, Jiang & Shi 2009), and the
structure checks it shares with the sliding-mode observer of :mod:`tsfault.design.smo_eoi_lmi`.

Error system of the T–S observer ``x̂' = Σ h_i [A_i x̂ + B_i (u + f̂) − L_i e_y]`` with
``e = x̂ − x``, ``f̃ = f̂ − f`` (constant ``f``) and the fault law ``f̂' = −Γ F (e_y' + σ e_y)``:
``e' = Σ h_i [(A_i − L_i C) e + B_i f̃]``. With ``B_i = b_i B`` (``B = B_1``, ``b_i > 0``; one
constant ``F`` is what lets the law integrate to ``f̂ = f̂(0) − Γ F [e_y − e_y(0) + σ ∫ e_y]``)
and the equality ``Bᵀ P = F C`` (so ``B_iᵀ P = b_i F C``), ``V = eᵀ P e + f̃ᵀ Γ⁻¹ f̃`` has
``V' = Σ h_i [e; f̃]ᵀ Φ_i [e; f̃] − 2 α eᵀ P e`` with, for ``W_i = P L_i``,

    Φ_i = [[He(P A_i − W_i C) + 2αP,  (b_i − σ) P B − A_iᵀ P B + Cᵀ W_iᵀ B],
           [∗,                        −2 b_i Bᵀ P B                        ]]  ≺ 0.

For ``b_i = 1`` this is the block of the method brief (b); for ``b_i ≠ 1`` (Example 1:
``B_2 = 0.65 B_1``) the printed block does not follow from this ``V`` with one ``F``, the one
above does (docs/methods/fafe.md). Γ does not enter: any Γ ≻ 0 keeps the certificate.

The equality is imposed exactly: ``(P, F)`` is parametrised over a numerical basis of the
subspace ``{Bᵀ P = F C}`` (:func:`equality_subspace`), so its residual is rounding only; it is
re-checked (residual in balanced units relative to its terms ≤ :data:`EQUALITY_TOL`, else
DesignError: :func:`equality_residual`). cvxpy
is imported inside the solve only.

Units. The LMI is solved on the balanced model (:mod:`tsfault.model.scaling`:
``Ã = D_x⁻¹ A D_x``, ``B̃ = D_x⁻¹ B D_u``, ``C̃ = D_y⁻¹ C D_x``), which is the same in any units
of the states, inputs and outputs; the solution is mapped back exactly (``L = D_x L̃ D_y⁻¹``,
``P = D_x⁻¹ P̃ D_x⁻¹``, ``F = D_u⁻¹ F̃ D_y⁻¹``: the blocks are congruent, ``Φ = T Φ̃ T`` with
``T = diag(D_x⁻¹, D_u⁻¹)``) and re-checked in the plant's own units. ``(P, W_i, F)`` is defined
up to a common factor; it is fixed by ``max_i ‖F C B_i‖₂ = 1`` (``F C B_1 = B_1ᵀ P B_1 ≻ 0``),
which is units-free for one input: the fault loop ``−Γ F C B_i`` then has the rate ``Γ`` in
1/s whatever the units (with several inputs in unlike units the scalar Γ still mixes them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tsfault._validate import freeze
from tsfault._validate import positive as positive_number
from tsfault.design.lmi import (
    SOLVER,
    check_alpha,
    scaled_max_eig,
    solve,
    sym,
    undetectable_modes,
)
from tsfault.errors import DesignError, NotApplicableError
from tsfault.model.scaling import balance_model, equilibrate, relative_rank
from tsfault.model.ts_model import TSModel

#: Largest accepted residual of an equality constraint, in balanced units relative to the sizes
#: of its terms (:func:`equality_residual`).
EQUALITY_TOL = 1e-8
#: Relative tolerance of the structure tests (ranks, input directions).
STRUCTURE_TOL = 1e-9


# -- structure ------------------------------------------------------------------------------


def output_matrix(model: TSModel) -> np.ndarray:
    """The common output matrix ``C`` (p, n); NotApplicableError if the ``C_i`` differ (the
    equalities ``Bᵀ P = F C`` / ``P B_i = Cᵀ F_iᵀ`` need one ``C``)."""
    C = model.C
    for i in range(1, C.shape[0]):
        if not np.array_equal(C[i], C[0]):
            raise NotApplicableError(
                f"the output matrices differ between rules (C_{i + 1} != C_1); this estimator "
                "needs one output matrix C for every rule (its equality constraint ties P to C)"
            )
    return np.array(C[0])


def cb_rank(C: np.ndarray, B: np.ndarray) -> int:
    """Rank of ``C B`` with its rows and columns equilibrated (units-free)."""
    return relative_rank(equilibrate(C @ B), STRUCTURE_TOL)


def invariant_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Invariant zeros of ``(A, B, C)`` when ``rank(C B) = rank(B)``: the modes of
    ``A₀ = A − B (C B)⁺ C A`` that ``C`` does not see (the zero dynamics: ``y ≡ 0`` forces
    ``u = −(C B)⁺ C A x`` on ``ker C``); complex array, possibly empty."""
    A0 = A - B @ np.linalg.pinv(C @ B) @ C @ A
    return np.array([lam for lam, _s, _r in undetectable_modes(A0, C, threshold=-math.inf)])


def zeros_by_rule(model: TSModel) -> list[np.ndarray]:
    C = output_matrix(model)
    return [invariant_zeros(model.A[i], model.B[i], C) for i in range(model.n_rules)]


def relative_degree_reason(model: TSModel, *, need_full_rank: bool, who: str) -> str | None:
    """``None`` if every ``C B_i`` has rank ``m`` (``need_full_rank``) or ``rank(B_i)``;
    else why ``who`` does not apply."""
    try:
        C = output_matrix(model)
    except NotApplicableError as exc:
        return f"{who}: {exc}"
    m = model.n_inputs
    for i in range(model.n_rules):
        r = cb_rank(C, model.B[i])
        want = m if need_full_rank else int(np.linalg.matrix_rank(model.B[i]))
        if r < want:
            what = "m" if need_full_rank else "rank(B_i)"
            return (
                f"{who} needs rank(C B_i) = {what} = {want} (relative degree 1 in every "
                f"input); rule {i + 1} of {model.name or 'the T–S model'} has rank(C B_"
                f"{i + 1}) = {r} (C B_{i + 1} = {np.array2string(C @ model.B[i], precision=4)})"
                ": the fault does not reach the output error directly (e.g. a robot with "
                "measured positions, whose C B = 0), so no equality ties the fault input to "
                "the output; use an estimator without this assumption (PI/augmented observer "
                "or strategy 2)"
            )
    return None


def minimum_phase_reason(model: TSModel, who: str) -> str | None:
    """``None`` if every rule's invariant zeros are stable, else why ``who`` does not apply."""
    for i, zs in enumerate(zeros_by_rule(model)):
        bad = [z for z in zs if z.real >= 0.0]
        if bad:
            return (
                f"{who} needs a minimum-phase plant (stable invariant zeros of (A_i, B_i, C)); "
                f"rule {i + 1} has the zero(s) {', '.join(f'{z:.4g}' for z in bad)}: the "
                "equality constraint makes these zeros poles of the estimation error"
            )
    return None


def slowest_zero_rate(model: TSModel) -> float:
    """``min −Re z`` over the invariant zeros of all rules (``inf`` without zeros): a
    decay rate no common-P design with the equality can reach."""
    rates = [-z.real for zs in zeros_by_rule(model) for z in zs]
    return min(rates) if rates else math.inf


def input_direction(model: TSModel) -> np.ndarray:
    """``b`` (L,) with ``B_i = b_i B_1``, ``b_i > 0``; NotApplicableError otherwise (one
    constant ``F`` in FAFE's integrated fault law needs a common input direction)."""
    B = model.B
    ref = B[0]
    norm2 = float(np.sum(ref * ref))
    b = np.empty(model.n_rules)
    for i in range(model.n_rules):
        bi = float(np.sum(B[i] * ref)) / norm2 if norm2 > 0 else 0.0
        resid = float(np.linalg.norm(B[i] - bi * ref))
        if not bi > 0.0 or resid > STRUCTURE_TOL * float(np.linalg.norm(B[i])):
            raise NotApplicableError(
                "FAFE's integrated fault law f̂ = f̂(0) − Γ F [e_y − e_y(0) + σ ∫e_y] needs one "
                "constant F, hence input matrices B_i = b_i B_1 with b_i > 0; rule "
                f"{i + 1} has B_{i + 1} = {np.array2string(B[i], precision=4)} (best b = "
                f"{bi:.4g}, residual {resid:.2e})"
            )
        b[i] = bi
    return b


def fafe_reason(model: TSModel) -> str | None:
    """``None`` if FAFE applies to ``model``, else the reason."""
    who = "FAFE (fast adaptive fault estimation)"
    reason = relative_degree_reason(model, need_full_rank=True, who=who)
    if reason is None:
        reason = minimum_phase_reason(model, who)
    if reason is None:
        try:
            input_direction(model)
        except NotApplicableError as exc:
            reason = str(exc)
    return reason


# -- the exact equality subspace --------------------------------------------------------------


def equality_subspace(
    n: int, shapes: Sequence[tuple[int, int]], residual: Callable
) -> tuple[np.ndarray, list[np.ndarray]]:
    """A basis of ``{(P = Pᵀ, G_1, …) : residual(P, [G_k]) = 0}`` for a linear ``residual``.

    Returns ``(Pb (d, n, n), [Gb_k (d, *shape_k)])``: every solution is ``Σ θ_j (Pb_j, Gb_j)``.
    The map is evaluated on unit vectors (``P`` by its upper triangle) and its null space taken
    from the SVD (relative rank tolerance 1e-12).
    """
    iu = np.triu_indices(n)
    k_p = iu[0].size
    sizes = [r * c for r, c in shapes]
    total = k_p + sum(sizes)

    def unpack(v: np.ndarray):
        P = np.zeros((n, n))
        P[iu] = v[:k_p]
        P = P + np.triu(P, 1).T
        gs, o = [], k_p
        for (r, c), s in zip(shapes, sizes, strict=True):
            gs.append(v[o : o + s].reshape(r, c))
            o += s
        return P, gs

    cols = []
    for j in range(total):
        v = np.zeros(total)
        v[j] = 1.0
        P, gs = unpack(v)
        cols.append(np.concatenate([np.ravel(r) for r in residual(P, gs)]))
    M = np.stack(cols, axis=1)
    _, s, vt = np.linalg.svd(M)
    rank = int(np.sum(s > 1e-12 * float(s[0]))) if s.size else 0
    basis = vt[rank:]
    if basis.shape[0] == 0:
        raise DesignError("the equality constraint admits only P = 0: no design exists")
    parts = [unpack(v) for v in basis]
    Pb = np.stack([p for p, _ in parts])
    Gb = [np.stack([g[k] for _, g in parts]) for k in range(len(shapes))]
    return Pb, Gb


def combine(theta, basis: np.ndarray):
    """``Σ θ_j basis_j`` for a cvxpy variable (an expression) or a numpy vector."""
    d = basis.shape[0]
    shape = basis.shape[1:]
    flat = basis.reshape(d, -1).T  # (size, d)
    if isinstance(theta, np.ndarray):
        return (flat @ theta).reshape(shape)
    import cvxpy as cp

    return cp.reshape(flat @ theta, shape, order="C")


# -- FAFE design ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FafeDesign:
    """A certified FAFE design: gains ``L_i`` (L, n, p), ``F`` (m, p) with
    ``max_i ‖F C B_i‖₂ = 1``, the Lyapunov matrix ``P`` scaled with it, the block eigenvalues
    rebuilt in numpy (all < 0), the equality residual, and the inputs of the blocks
    (``sigma``, ``alpha``, ``b``)."""

    gains: np.ndarray
    F: np.ndarray
    P: np.ndarray
    sigma: float
    alpha: float
    b: np.ndarray
    block_max_eig: np.ndarray
    P_min_eig: float
    equality_residual: float
    observer_eigs: np.ndarray
    zeros: tuple[np.ndarray, ...]
    solver: str
    solver_status: str
    message: str

    def summary(self) -> str:
        gains = "; ".join(
            f"L_{i + 1} = {np.array2string(g.ravel(), precision=4)}"
            for i, g in enumerate(self.gains)
        )
        return "\n".join(
            [
                f"FAFE design, status certified (solver {self.solver}: {self.solver_status})",
                f"  sigma = {self.sigma:g}, decay rate of the e-block alpha = {self.alpha:g}",
                f"  {gains}",
                f"  F = {np.array2string(self.F, precision=6)} (normalised max_i ||F C B_i|| "
                "= 1); "
                f"B_i = b_i B_1 with b = {np.array2string(self.b, precision=4)}",
                f"  equality B_1^T P = F C: relative residual {self.equality_residual:.2e} "
                f"(<= {EQUALITY_TOL:g} required)",
                "  largest re-checked eigenvalue of Phi_i (unit-diagonal congruence): "
                + ", ".join(f"{v:.3e}" for v in self.block_max_eig)
                + " (< 0 required); lambda_min(P), unit diagonal = "
                + f"{self.P_min_eig:.3e}",
                "  max Re eig(A_i - L_i C) = " + f"{float(np.max(self.observer_eigs.real)):.4g}",
                "  invariant zeros: "
                + "; ".join(
                    f"rule {i + 1}: " + (", ".join(f"{z:.4g}" for z in zs) or "none")
                    for i, zs in enumerate(self.zeros)
                ),
            ]
        )


def fafe_blocks(model: TSModel, P, W, F, b, sigma: float, alpha: float, mod=np):
    """The blocks ``Φ_i`` (module docstring) for numpy arrays or cvxpy expressions."""
    C = output_matrix(model)
    B = model.B[0]
    out = []
    for i in range(model.n_rules):
        A = model.A[i]
        X = P @ A - W[i] @ C
        top = X + X.T + 2.0 * alpha * P
        PB = P @ B
        off = (b[i] - sigma) * PB - A.T @ PB + C.T @ W[i].T @ B
        low = -2.0 * b[i] * (B.T @ PB)
        if mod is np:
            out.append(np.block([[top, off], [off.T, low]]))
        else:
            out.append(mod.bmat([[top, off], [off.T, low]]))
    return out


def check_fafe(model: TSModel, gains, F, P, sigma: float, alpha: float) -> dict:
    """Numpy re-check of ``(L_i, F, P)``: ``{"blocks", "P_min", "residual", "b"}``."""
    C = output_matrix(model)
    b = input_direction(model)
    P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
    W = np.stack([P @ g for g in np.asarray(gains, float)])
    F = np.asarray(F, float)
    blocks = fafe_blocks(model, P, W, F, b, sigma, alpha)
    eig = np.array([scaled_max_eig(X) for X in blocks])
    sc = balance_model(model)
    resid = max(
        equality_residual(model.B[i].T, P, b[i] * F, C, sc) for i in range(model.n_rules)
    )
    return {"blocks": eig, "P_min": positive_definite_margin(P), "residual": resid, "b": b}


def equality_residual(X, P, F, C, sc) -> float:
    """``max |X̃ P̃ − F̃ C̃| / (‖X̃‖ ‖P̃‖ + ‖F̃‖ ‖C̃‖)`` for ``X = Bᵀ`` (m, n): the residual of
    ``Bᵀ P = F C`` after the exact diagonal change to the balanced units ``sc``
    (``X̃ = D_u X D_x⁻¹``, ``P̃ = D_x P D_x``, ``F̃ = D_u F D_y``, ``C̃ = D_y⁻¹ C D_x``;
    :mod:`tsfault.model.scaling`), relative to the sizes of its terms: the same in any units.
    (Componentwise it would not do: an entry the equality makes exactly 0 is rounding-small on
    both sides.)"""
    ux = sc.u[:, None] * sc.x[None, :]
    E = (X @ P - F @ C) * ux
    Xt, Pt = X * (sc.u[:, None] / sc.x[None, :]), P * np.outer(sc.x, sc.x)
    Ft, Ct = F * np.outer(sc.u, sc.y), C * (sc.x[None, :] / sc.y[:, None])
    size = np.linalg.norm(Xt, 2) * np.linalg.norm(Pt, 2) + np.linalg.norm(Ft, 2) * np.linalg.norm(
        Ct, 2
    )
    err = float(np.max(np.abs(E))) if E.size else 0.0
    return err / size if size > 0 else (0.0 if err == 0 else math.inf)


def positive_definite_margin(P) -> float:
    """``λ_min`` of ``P`` after the unit-diagonal congruence (> 0 iff ``P ≻ 0``; units-free)."""
    return -scaled_max_eig(-np.asarray(P, float))


def design_fafe(
    model: TSModel,
    *,
    sigma: float,
    alpha: float = 0.5,
    margin: float = 1e-3,
    cond_weight: float = 1e-3,
    max_gain_norm: float | None = None,
    name: str = "FAFE design",
) -> FafeDesign:
    """``P ≽ I``, ``W_i``, ``F`` with ``Bᵀ P = F C`` (exact) and ``Φ_i ≼ −margin I``,
    minimising ``κ + cond_weight · s`` (``‖W_i‖² ≤ κ``, ``P ≼ s I``); then normalised to
    ``‖F‖₂ = 1`` and re-checked in numpy. DesignError names what failed."""
    import cvxpy as cp

    reason = fafe_reason(model)
    if reason is not None:
        raise NotApplicableError(reason)
    sigma = positive_number("sigma", sigma)
    alpha = check_alpha(alpha)
    margin = positive_number("margin", margin)
    cond_weight = positive_number("cond_weight", cond_weight)
    slow = slowest_zero_rate(model)
    if alpha >= slow:
        raise DesignError(
            f"{name}: alpha = {alpha:g} is not below the slowest invariant zero's decay "
            f"{slow:.4g}, which the equality B^T P = F C leaves in the error dynamics; choose "
            f"alpha < {slow:.4g}"
        )
    sc = balance_model(model)
    bal = sc.model(model)  # the LMI in balanced units (module docstring)
    C, B, b = output_matrix(bal), bal.B[0], input_direction(bal)
    n, m, p, L = model.n_states, model.n_inputs, model.n_outputs, model.n_rules
    Pb, (Fb,) = equality_subspace(n, [(m, p)], lambda P, g: [B.T @ P - g[0] @ C])
    theta = cp.Variable(Pb.shape[0])
    P, F = combine(theta, Pb), combine(theta, Fb)
    W = [cp.Variable((n, p)) for _ in range(L)]
    kappa, s_max = cp.Variable(nonneg=True), cp.Variable(nonneg=True)
    eye = np.eye(n)
    cons = [sym(P) - eye >> 0, s_max * eye - sym(P) >> 0]
    for X in fafe_blocks(bal, P, W, F, b, sigma, alpha, mod=cp):
        cons.append(-sym(X) - margin * np.eye(n + m) >> 0)
    for Wi in W:
        cons.append(sym(cp.bmat([[kappa * np.eye(p), Wi.T], [Wi, eye]])) >> 0)
    if max_gain_norm is not None:
        cons.append(kappa <= positive_number("max_gain_norm", max_gain_norm) ** 2)
    problem = cp.Problem(cp.Minimize(kappa + cond_weight * s_max), cons)
    try:
        status = solve(problem, f"{name} (sigma = {sigma:g}, alpha = {alpha:g})")
    except DesignError as exc:
        raise DesignError(
            f"{exc}; the FAFE LMI (B^T P = F C, Phi_i < 0) has no solution here: try a smaller "
            "alpha or margin, or another sigma"
        ) from None
    th = np.asarray(theta.value, float)
    Pt = combine(th, Pb)
    gains = sc.observer_gain(np.stack([np.linalg.solve(Pt, np.asarray(Wi.value, float))
                                       for Wi in W]))  # fmt: skip
    Pn, Fn = sc.lyapunov_matrix(Pt), sc.equality_gain(combine(th, Fb))
    scale = stiffness(model, Fn)
    if not (math.isfinite(scale) and scale > 0):
        raise DesignError(f"{name}: the solution has F C B_1 = B_1^T P B_1 = 0: not a design")
    return certify_fafe(model, gains, Fn / scale, Pn / scale, sigma, alpha, name, status)


def certify_fafe(model, gains, F, P, sigma, alpha, name, status) -> FafeDesign:
    chk = check_fafe(model, gains, F, P, sigma, alpha)
    ok = np.all(chk["blocks"] < 0.0) and chk["P_min"] > 0.0 and np.all(np.isfinite(gains))
    if not ok or chk["residual"] > EQUALITY_TOL:
        raise DesignError(
            f"{name}: {SOLVER} reported 'optimal' but the numpy re-check failed: block "
            f"eigenvalues {np.array2string(chk['blocks'], precision=3)} (< 0 required), "
            f"lambda_min(P) = {chk['P_min']:.3e}, equality residual {chk['residual']:.2e} "
            f"(<= {EQUALITY_TOL:g} required)"
        )
    C = output_matrix(model)
    eigs = np.stack([np.linalg.eigvals(model.A[i] - gains[i] @ C) for i in range(model.n_rules)])
    return FafeDesign(
        gains=freeze(gains),
        F=freeze(F),
        P=freeze(P),
        sigma=float(sigma),
        alpha=float(alpha),
        b=freeze(chk["b"]),
        block_max_eig=freeze(chk["blocks"]),
        P_min_eig=chk["P_min"],
        equality_residual=chk["residual"],
        observer_eigs=eigs,
        zeros=tuple(zeros_by_rule(model)),
        solver=SOLVER,
        solver_status=status,
        message=f"{name}: certified (sigma = {sigma:g}, alpha = {alpha:g})",
    )


def stiffness(model: TSModel, F) -> float:
    """``max_i ‖F C B_i‖₂``: with gain Γ the fault loop has a mode near ``−Γ F C B_i``, so
    explicit Euler with step ``dt`` is stable only if ``dt · Γ · stiffness < 2``."""
    C = output_matrix(model)
    F = np.asarray(F, float)
    return max(float(np.linalg.norm(F @ C @ model.B[i], 2)) for i in range(model.n_rules))
