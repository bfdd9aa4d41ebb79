"""LMI design of the sliding-mode observer with equivalent output injection (Edwards, Spurgeon
& Patton 2000; the Walcott–Zak form for T–S models).

Find ``P ≻ 0`` (``P ≽ I``), ``W_i`` and ``F_i`` with

    P B_i = Cᵀ F_iᵀ                  (an equality, every rule),
    He(P A_i − W_i C) + 2αP ≼ −margin I,

``L_i = P⁻¹ W_i``. Then ``V = eᵀ P e`` along ``e' = Σ h_i [(A_i − L_i C) e + B_i (ν − f)]``
has ``2 eᵀ P B_i (ν − f) = 2 sᵀ (ν − f)`` summed with ``s = F(z) e_y``, ``F(z) = Σ h_i F_i``:
the injection ``ν = −ρ s / (‖s‖ + δ)`` makes it ``≤ −2‖s‖ (ρ ‖s‖/(‖s‖ + δ) − ‖f‖)``.

As in :mod:`tsfault.design.fafe_lmi`, ``(P, F_1, …, F_L)`` is parametrised over a basis of
the equality subspace (exact to rounding), solved on the balanced model and mapped back to the
plant's units (``L = D_x L̃ D_y⁻¹``, ``P = D_x⁻¹ P̃ D_x⁻¹``, ``F_i = D_u⁻¹ F̃_i D_y⁻¹``),
normalised to ``max_i ‖F_i C B_i‖₂ = 1`` (``F_i C B_i = B_iᵀ P B_i ≻ 0``; for one input
``s = F(z) e_y`` is then in the fault's units, like ``ρ`` and ``δ``, whatever the units of the
states and outputs) and re-checked in numpy in the plant's units (equality residual in
balanced units ≤ :data:`~tsfault.design.fafe_lmi.EQUALITY_TOL`, every block < 0, P ≻ 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsfault._validate import freeze
from tsfault._validate import positive as positive_number
from tsfault.design.fafe_lmi import (
    EQUALITY_TOL,
    combine,
    equality_residual,
    equality_subspace,
    minimum_phase_reason,
    output_matrix,
    positive_definite_margin,
    relative_degree_reason,
    slowest_zero_rate,
    zeros_by_rule,
)
from tsfault.design.lmi import SOLVER, check_alpha, scaled_max_eig, solve, sym
from tsfault.errors import DesignError, NotApplicableError
from tsfault.model.scaling import balance_model
from tsfault.model.ts_model import TSModel


def smo_eoi_reason(model: TSModel) -> str | None:
    """``None`` if the observer applies: common ``C``, ``rank(C B_i) = rank(B_i)``, stable
    invariant zeros; else the reason."""
    who = "the sliding-mode observer with equivalent output injection"
    reason = relative_degree_reason(model, need_full_rank=False, who=who)
    return reason if reason is not None else minimum_phase_reason(model, who)


@dataclass(frozen=True, eq=False)
class SmoEoiDesign:
    """A certified design: gains ``L_i`` (L, n, p), ``F_i`` (L, m, p) with
    ``max_i ‖F_i C B_i‖₂ = 1``,
    ``P``, the numpy block eigenvalues (< 0), the equality residual and the zeros."""

    gains: np.ndarray
    F: np.ndarray
    P: np.ndarray
    alpha: float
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
        fs = "; ".join(
            f"F_{i + 1} = {np.array2string(f, precision=4)}" for i, f in enumerate(self.F)
        )
        return "\n".join(
            [
                f"SMO-EOI design, status certified (solver {self.solver}: {self.solver_status})",
                f"  decay rate alpha = {self.alpha:g}; {gains}",
                f"  {fs} (normalised max_i ||F_i C B_i|| = 1)",
                f"  equality P B_i = C^T F_i^T: relative residual {self.equality_residual:.2e} "
                f"(<= {EQUALITY_TOL:g} required)",
                "  largest re-checked eigenvalue of He(P A_i - W_i C) + 2 alpha P (unit-diagonal "
                "congruence): "
                + ", ".join(f"{v:.3e}" for v in self.block_max_eig)
                + f" (< 0 required); lambda_min(P), unit diagonal = {self.P_min_eig:.3e}",
                "  max Re eig(A_i - L_i C) = " + f"{float(np.max(self.observer_eigs.real)):.4g}",
            ]
        )


def check_smo_eoi(model: TSModel, gains, F, P, alpha: float) -> dict:
    """Numpy re-check of ``(L_i, F_i, P)``: ``{"blocks", "P_min", "residual"}``."""
    C = output_matrix(model)
    P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
    gains, F = np.asarray(gains, float), np.asarray(F, float)
    eig, resid = [], 0.0
    sc = balance_model(model)
    for i in range(model.n_rules):
        X = P @ (model.A[i] - gains[i] @ C)
        blk = X + X.T + 2.0 * alpha * P
        eig.append(scaled_max_eig(blk))
        resid = max(resid, equality_residual(model.B[i].T, P, F[i], C, sc))  # (P B_i − Cᵀ F_iᵀ)ᵀ
    return {"blocks": np.array(eig), "P_min": positive_definite_margin(P), "residual": resid}


def design_smo_eoi(
    model: TSModel,
    *,
    alpha: float = 0.5,
    margin: float = 1e-3,
    cond_weight: float = 1e-3,
    max_gain_norm: float | None = None,
    name: str = "SMO-EOI design",
) -> SmoEoiDesign:
    """The LMI of the module docstring, minimising ``κ + cond_weight · s`` (``‖W_i‖² ≤ κ``,
    ``I ≼ P ≼ s I``); DesignError names what failed."""
    import cvxpy as cp

    reason = smo_eoi_reason(model)
    if reason is not None:
        raise NotApplicableError(reason)
    alpha = check_alpha(alpha)
    margin = positive_number("margin", margin)
    cond_weight = positive_number("cond_weight", cond_weight)
    slow = slowest_zero_rate(model)
    if alpha >= slow:
        raise DesignError(
            f"{name}: alpha = {alpha:g} is not below the slowest invariant zero's decay "
            f"{slow:.4g} (the equality P B_i = C^T F_i^T leaves the zeros in the error "
            f"dynamics); choose alpha < {slow:.4g}"
        )
    sc = balance_model(model)
    bal = sc.model(model)  # the LMI in balanced units (module docstring)
    C = output_matrix(bal)
    n, m, p, L = model.n_states, model.n_inputs, model.n_outputs, model.n_rules
    Pb, Fb = equality_subspace(
        n, [(m, p)] * L, lambda P, g: [P @ bal.B[i] - C.T @ g[i].T for i in range(L)]
    )
    theta = cp.Variable(Pb.shape[0])
    P = combine(theta, Pb)
    W = [cp.Variable((n, p)) for _ in range(L)]
    kappa, s_max = cp.Variable(nonneg=True), cp.Variable(nonneg=True)
    eye = np.eye(n)
    cons = [sym(P) - eye >> 0, s_max * eye - sym(P) >> 0]
    for i in range(L):
        X = P @ bal.A[i] - W[i] @ C
        cons.append(-sym(X + X.T + 2.0 * alpha * P) - margin * eye >> 0)
        cons.append(sym(cp.bmat([[kappa * np.eye(p), W[i].T], [W[i], eye]])) >> 0)
    if max_gain_norm is not None:
        cons.append(kappa <= positive_number("max_gain_norm", max_gain_norm) ** 2)
    problem = cp.Problem(cp.Minimize(kappa + cond_weight * s_max), cons)
    try:
        status = solve(problem, f"{name} (alpha = {alpha:g})")
    except DesignError as exc:
        raise DesignError(
            f"{exc}; no common P with P B_i = C^T F_i^T makes every He(P A_i - W_i C) + "
            "2 alpha P negative definite: try a smaller alpha or margin"
        ) from None
    th = np.asarray(theta.value, float)
    Pt = combine(th, Pb)
    gains = sc.observer_gain(np.stack([np.linalg.solve(Pt, np.asarray(Wi.value, float))
                                       for Wi in W]))  # fmt: skip
    Pn = sc.lyapunov_matrix(Pt)
    Fn = sc.equality_gain(np.stack([combine(th, f) for f in Fb]))
    scale = loop_gain(model, Fn)
    if not (np.isfinite(scale) and scale > 0):
        raise DesignError(f"{name}: the solution has F_i C B_i = B_i^T P B_i = 0: not a design")
    Pn, Fn = Pn / scale, Fn / scale
    C = output_matrix(model)
    chk = check_smo_eoi(model, gains, Fn, Pn, alpha)
    if not (np.all(chk["blocks"] < 0) and chk["P_min"] > 0 and np.all(np.isfinite(gains))) or (
        chk["residual"] > EQUALITY_TOL
    ):
        raise DesignError(
            f"{name}: {SOLVER} reported 'optimal' but the numpy re-check failed: block "
            f"eigenvalues {np.array2string(chk['blocks'], precision=3)} (< 0 required), "
            f"lambda_min(P) = {chk['P_min']:.3e}, equality residual {chk['residual']:.2e} "
            f"(<= {EQUALITY_TOL:g} required)"
        )
    eigs = np.stack([np.linalg.eigvals(model.A[i] - gains[i] @ C) for i in range(L)])
    return SmoEoiDesign(
        gains=freeze(gains),
        F=freeze(Fn),
        P=freeze(Pn),
        alpha=alpha,
        block_max_eig=freeze(chk["blocks"]),
        P_min_eig=chk["P_min"],
        equality_residual=chk["residual"],
        observer_eigs=eigs,
        zeros=tuple(zeros_by_rule(model)),
        solver=SOLVER,
        solver_status=status,
        message=f"{name}: certified (alpha = {alpha:g})",
    )


def loop_gain(model: TSModel, F) -> float:
    """``max_i ‖F_i C B_i‖₂`` (``F`` (L, m, p) or (m, p)): the gain from the injection ``ν`` to
    ``s = F_i e_y`` through ``e_y' = C B_i ν + …``."""
    C = output_matrix(model)
    F = np.asarray(F, float)
    F = np.repeat(F[None], model.n_rules, axis=0) if F.ndim == 2 else F
    return max(float(np.linalg.norm(F[i] @ C @ model.B[i], 2)) for i in range(model.n_rules))


def chatter_ratio(model: TSModel, F, rho: float, delta: float, dt: float) -> float:
    """``dt · ρ · max_i ‖F_i C B_i‖₂ / δ``: inside the boundary layer the injection is a
    gain ``ρ/δ`` on ``s = F(z) e_y``, whose fast loop is ``s' ≈ −(ρ/δ) F_i C B_i s``, so
    explicit Euler chatters unless this is < 2. (``‖F_i C B_i‖``, not ``‖F_i‖ ‖C B_i‖``:
    the loop's gain, the same in any units of the outputs; for one output they are equal.)"""
    return dt * rho * loop_gain(model, F) / delta
