"""Theorem 1 of the paper (§3.1) checked for given gains ``K_i``, ``F_i``.

See :mod:`tsfault.design.smo_gains` for the structural facts it reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsfault.design.smo_structure import (
    Theorem1Partition,
    _fmt_eigs,
    _freeze,
    _model,
    _nonneg,
    _row_space_residual,
    _stack,
    _structure,
    equivalent_dynamics,
    lyapunov_rate_matrix,
    theorem1_partition,
)
from tsfault.model.ts_model import TSModel

# --------------------------------------------------------------------------------------------
# the check
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Theorem1Rule:
    """Theorem 1's conditions for one rule (1-based ``rule``).

    Attributes
    ----------
    rule : int
    A0 : array (n, n)
        ``A_i^0 = A_i - K_i C_i`` (original coordinates).
    A0_eigs : complex array (n,)
    A0_hurwitz : bool
    M : array (q, n)
        ``M_i = F_i C_i`` (23), original coordinates.
    M1, M2 : arrays (q, n1), (q, m) or None
        Blocks of ``M_i`` in the reordered coordinates (27).
    M2_cond : float
        Condition number of ``M_i2`` (``inf`` if not square or singular).
    AM : array (n1, n1) or None
        ``A_i^M`` (28); ``None`` if the partition does not exist or ``M_i2`` is not square or
        not invertible (``AM_reason`` says which).
    AM_eigs : complex array or None
    AM_hurwitz : bool or None
    AM_reason : str
    As : array (n, n)
        ``A_i^s`` (29), original coordinates (its eigenvalues do not depend on the ordering).
    As_eigs : array (n,)
        Ascending.
    As_max : float
        ``λ_max(A_i^s)``.
    As_max_normalised : float
        ``λ_max(A_i^s) / ||M_i||²`` (``A^s`` scales with ``F²``; this number does not).
    As_ok : bool
        ``λ_max(A_i^s) <= tol * ||M_i||² ||A_i^0||`` (the condition can only hold with
        equality when ``rank M_i < n``, so it is tested with a relative tolerance).
    invariance_residual : float
        ``min_Λ ||M_i A_i^0 + Λ M_i||_F / (||M_i|| ||A_i^0||)``: 0 iff ``ker M_i`` is
        ``A_i^0``-invariant, which ``λ_max(A_i^s) <= 0`` needs when ``rank M_i < n``.
    Lambda : array (q, q)
        The least-squares ``Λ`` of ``M_i A_i^0 ≈ -Λ M_i``.
    structural_residual : float
        ``||F_i C_i A_i (I - C_i^+ C_i)||_F / ||F_i C_i A_i||_F``: 0 iff some ``K_i`` gives an
        invariant ``ker M_i`` with this ``F_i`` (independent of ``K_i``).
    gain_can_fix_As : bool
        Some ``K_i`` makes ``λ_max(A_i^s) <= 0`` with this ``F_i``.
    some_F_can_fix_As : bool
        Some ``F_i`` (with ``M_i B_i`` invertible) and ``K_i`` make ``λ_max(A_i^s) <= 0``.
    CA_fit_residual : float
        ``||C_i A_i - Γ C_i||_F / ||C_i A_i||_F`` at the least-squares ``Γ`` (for ``p = m``
        this 0 is necessary and sufficient for ``some_F_can_fix_As``).
    failures : tuple of str
    """

    rule: int
    A0: np.ndarray
    A0_eigs: np.ndarray
    A0_hurwitz: bool
    M: np.ndarray
    M1: np.ndarray | None
    M2: np.ndarray | None
    M2_cond: float
    AM: np.ndarray | None
    AM_eigs: np.ndarray | None
    AM_hurwitz: bool | None
    AM_reason: str
    As: np.ndarray
    As_eigs: np.ndarray
    As_max: float
    As_max_normalised: float
    As_ok: bool
    invariance_residual: float
    Lambda: np.ndarray
    structural_residual: float
    gain_can_fix_As: bool
    some_F_can_fix_As: bool
    CA_fit_residual: float
    failures: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class Theorem1Check:
    """Theorem 1's hypotheses for given ``K_i``, ``F_i``; see :func:`check_theorem1`.

    Attributes
    ----------
    holds : bool
        Every condition of Theorem 1 holds for every rule.
    rules : tuple of Theorem1Rule
    partition : Theorem1Partition
    failures : tuple of str
        Each failed condition, with its equation number and rule.
    tol : float
    structural_note : str
        The left-invariance analysis (why ``λ_max(A^s) <= 0`` fails, and whether any gain
        could fix it).
    message : str
    """

    holds: bool
    rules: tuple[Theorem1Rule, ...]
    partition: Theorem1Partition
    failures: tuple[str, ...]
    tol: float
    structural_note: str
    message: str

    @property
    def A0_max_real(self) -> np.ndarray:
        """Largest real part of ``eig(A_i^0)`` per rule; (L,)."""
        return np.array([float(np.max(r.A0_eigs.real)) for r in self.rules])

    @property
    def AM_max_real(self) -> np.ndarray:
        """Largest real part of ``eig(A_i^M)`` per rule (NaN if undefined); (L,)."""
        return np.array(
            [
                float(np.max(r.AM_eigs.real))
                if r.AM_eigs is not None and r.AM_eigs.size
                else math.nan
                for r in self.rules
            ]
        )

    @property
    def As_max(self) -> np.ndarray:
        """``λ_max(A_i^s)`` per rule; (L,)."""
        return np.array([r.As_max for r in self.rules])

    def summary(self) -> str:
        """A short text report: the three conditions per rule, the verdict, the structure."""
        p = self.partition
        lines = [
            f"Theorem 1 check ({len(self.rules)} rules): partition: {p.message}",
        ]
        for r in self.rules:
            am = _fmt_eigs(r.AM_eigs) if r.AM_eigs is not None else f"undefined ({r.AM_reason})"
            lines += [
                f"  rule {r.rule}: eig(A^0) = {_fmt_eigs(r.A0_eigs)} "
                f"[{'Hurwitz' if r.A0_hurwitz else 'NOT Hurwitz'}]",
                f"          eig(A^M) = {am}"
                + (
                    f" [{'Hurwitz' if r.AM_hurwitz else 'NOT Hurwitz'}]"
                    if r.AM_hurwitz is not None
                    else ""
                ),
                f"          λ_max(A^s) = {r.As_max:.6g} (/||M||² = {r.As_max_normalised:.4g}) "
                f"[{'<= 0' if r.As_ok else '> 0'}]; left-invariance residual "
                f"{r.invariance_residual:.3g}; C A ≈ Γ C residual {r.CA_fit_residual:.3g}",
            ]
        lines.append(
            "  verdict: Theorem 1's hypotheses "
            + ("HOLD" if self.holds else "do NOT hold: " + "; ".join(self.failures))
        )
        if self.structural_note:
            lines.append("  structure: " + self.structural_note)
        return "\n".join(lines)


def _rule_check(
    i: int,
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    K: np.ndarray,
    F: np.ndarray,
    part: Theorem1Partition,
    tol: float,
) -> Theorem1Rule:
    m = B.shape[1]
    lab = i + 1
    fails: list[str] = []
    A0 = A - K @ C
    a0_eigs = np.linalg.eigvals(A0)
    a0_ok = bool(np.max(a0_eigs.real) < 0.0)
    if not a0_ok:
        worst = a0_eigs[int(np.argmax(a0_eigs.real))]
        fails.append(
            f"(22) A_{lab}^0 = A_{lab} - K_{lab} C_{lab} is not Hurwitz "
            f"(eigenvalue {_fmt_eigs([worst])[1:-1]})"
        )
    M = F @ C
    # (27)-(28) in reordered coordinates
    M1 = M2 = AM = am_eigs = None
    am_ok: bool | None = None
    m2_cond = math.inf
    reason = ""
    if not part.exists:
        reason = "the partition (25)-(26) does not exist"
        fails.append(f"(25)-(26) rule {lab}: {part.message}")
    else:
        assert part.perms is not None  # the partition exists, so it has its permutations
        perm = part.perms[i]
        n1 = part.n1
        Mr = M[:, perm]
        A0r = A0[perm][:, perm]
        M1, M2 = Mr[:, :n1], Mr[:, n1:]
        if M2.shape[0] != M2.shape[1]:
            reason = (
                f"M_{lab}2 has shape {M2.shape}; expected square ({m}, {m}): F_{lab} needs {m} rows"
            )
            fails.append(f"(27) {reason}")
        else:
            m2_cond = float(np.linalg.cond(M2))
            if not (m2_cond < 1.0 / max(tol, 1e-300)):
                reason = (
                    f"M_{lab}2 = {np.array2string(M2, precision=4)} is singular "
                    f"(cond {m2_cond:.3g})"
                )
                fails.append(f"(27)-(28) {reason}")
            else:
                AM = equivalent_dynamics(A0r, Mr, n1)
                am_eigs = np.linalg.eigvals(AM) if AM.size else np.zeros(0, dtype=np.complex128)
                am_ok = bool(am_eigs.size == 0 or np.max(am_eigs.real) < 0.0)
                if not am_ok:
                    fails.append(
                        f"(28) A_{lab}^M is not Hurwitz (eigenvalues {_fmt_eigs(am_eigs)})"
                    )
    # (29)
    As = lyapunov_rate_matrix(M, A0)
    as_eigs = np.linalg.eigvalsh(As)
    as_max = float(as_eigs[-1])
    m_norm2 = float(np.linalg.norm(M, 2)) ** 2
    scale = max(m_norm2 * float(np.linalg.norm(A0, 2)), 1e-300)
    as_ok = bool(as_max <= tol * scale)
    # left invariance of ker M under A0
    MA0 = M @ A0
    Lam_neg, R = _row_space_residual(MA0, M)
    inv_res = float(np.linalg.norm(R)) / max(
        float(np.linalg.norm(M, 2) * np.linalg.norm(A0, 2)), 1e-300
    )
    FCA = F @ C @ A
    _, Rs = _row_space_residual(FCA, C)
    s_res = float(np.linalg.norm(Rs)) / max(float(np.linalg.norm(FCA)), 1e-300)
    st = _structure(A, B, C, tol)
    gain_ok = s_res <= tol * max(1.0, float(np.linalg.cond(C)))
    if not as_ok:
        why = (
            f"(29) λ_max(A_{lab}^s) = {as_max:.6g} > 0 "
            f"(normalised {as_max / max(m_norm2, 1e-300):.4g}); "
            f"ker M_{lab} is not A_{lab}^0-invariant (left-invariance residual {inv_res:.3g})"
        )
        if not gain_ok:
            why += f"; no K_{lab} can fix it with this F_{lab}"
            why += "" if st.F is not None else f", nor any F_{lab} ({st.reason})"
        fails.append(why)
    return Theorem1Rule(
        rule=lab,
        A0=_freeze(A0),
        A0_eigs=_freeze(a0_eigs),
        A0_hurwitz=a0_ok,
        M=_freeze(M),
        M1=_freeze(M1),
        M2=_freeze(M2),
        M2_cond=m2_cond,
        AM=_freeze(AM),
        AM_eigs=_freeze(am_eigs),
        AM_hurwitz=am_ok,
        AM_reason=reason,
        As=_freeze(As),
        As_eigs=_freeze(as_eigs),
        As_max=as_max,
        As_max_normalised=as_max / max(m_norm2, 1e-300),
        As_ok=as_ok,
        invariance_residual=inv_res,
        Lambda=_freeze(-Lam_neg),
        structural_residual=s_res,
        gain_can_fix_As=bool(gain_ok),
        some_F_can_fix_As=st.F is not None,
        CA_fit_residual=st.residual,
        failures=tuple(fails),
    )


def _structural_note(model: TSModel, rules: tuple[Theorem1Rule, ...], tol: float) -> str:
    m, p = model.n_inputs, model.n_outputs
    impossible = [r for r in rules if not r.some_F_can_fix_As]
    if not impossible:
        return ""
    parts = []
    for r in impossible:
        i = r.rule - 1
        A, C = model.A[i], model.C[i]
        G, R = _row_space_residual(C @ A, C)
        parts.append(
            f"rule {r.rule}: C A = {np.array2string(C @ A, precision=4)}, best fit Γ C with "
            f"Γ = {np.array2string(G, precision=4)} leaves {np.array2string(R, precision=4)} "
            f"(relative residual {r.CA_fit_residual:.3g})"
        )
    head = (
        "λ_max(A_i^s) <= 0 with rank M_i < n needs M_i A_i^0 = -Λ M_i (ker M_i A_i^0-invariant, "
        "sym Λ >= 0), i.e. F_i C_i A_i = (F_i C_i K_i - Λ F_i) C_i: the rows of F_i C_i A_i in the "
        "row space of C_i, whatever K_i. "
    )
    if p == m:
        head += (
            f"With p = m = {m} (F_i invertible) this is C_i A_i = Γ C_i: ker C_i would be "
            "A_i-invariant, i.e. unobservable, contradicting Assumption 1. Theorem 1 cannot be "
            "satisfied by any K_i, F_i: "
        )
        if p == 1:
            head += (
                "(for p = 1, λ_max(A^s) = ½(m·w + |m||w|) > 0, w = A^0^T m; its infimum over "
                "K_i is 0, approached only as C K_i -> +∞) "
            )
    else:
        head += "No F_i (with M_i B_i invertible) satisfies it for: "
    return head + "; ".join(parts)


def check_theorem1(model: TSModel, K, F, *, tol: float = 1e-9) -> Theorem1Check:
    """Theorem 1's hypotheses for observer gains ``K`` and sliding matrices ``F``.

    ``K`` (L, n, p) or (n, p): the ``K_i`` of (20); ``F`` (L, q, p) or (q, p): ``M_i = F_i C_i``
    of (23) (``q = m`` is needed for ``M_i2`` square). Per rule: ``A_i^0`` Hurwitz (strictly,
    by its eigenvalues), ``A_i^M`` (28) in the coordinates of :func:`theorem1_partition`
    Hurwitz (``M_i2`` must be square and invertible, condition number ``< 1/tol``), and
    ``λ_max(A_i^s) <= tol ||M_i||² ||A_i^0||`` (29). Also the left-invariance residual of
    ``ker M_i`` under ``A_i^0`` and whether any ``K_i`` / any ``F_i`` could satisfy (29) at all
    (module docstring, facts 1–2). Nothing raises for a failed condition: it is reported.

    For Example 1 (``p = m = 1``, ``C = [3, 2]``): ``C A_1 = [6, 1.87]`` is not a multiple of
    ``[3, 2]``, so ``λ_max(A_i^s) > 0`` for every ``K_i``, ``F_i`` (``structural_note``).
    """
    model = _model(model)
    tol = _nonneg("tol", tol, positive=True)
    L, n, p = model.n_rules, model.n_states, model.n_outputs
    k = _stack("K", K, L, (n, p))
    f = _stack("F", F, L, (None, p))
    part = theorem1_partition(model.B)
    rules = tuple(
        _rule_check(i, model.A[i], model.B[i], model.C[i], k[i], f[i], part, tol) for i in range(L)
    )
    fails = tuple(x for r in rules for x in r.failures)
    holds = not fails
    note = _structural_note(model, rules, tol)
    msg = (
        "Theorem 1's hypotheses hold for every rule"
        if holds
        else f"Theorem 1's hypotheses fail: {len(fails)} condition(s)"
    )
    return Theorem1Check(
        holds=holds,
        rules=rules,
        partition=part,
        failures=fails,
        tol=tol,
        structural_note=note,
        message=msg,
    )
