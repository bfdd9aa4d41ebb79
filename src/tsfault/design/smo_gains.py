"""Theorem 1 of the paper (§3.1): the robust sliding-mode observer (20)–(24), checked and designed.

Per rule ``i`` the observer (20)–(21) has the error system (22)::

    e_i' = A_i^0 e_i - h_i B_i ΔF_i + h_i B_i ν,     A_i^0 = A_i - K_i C_i,

the sliding surface (23) ``s_i = M_i e_i`` with ``M_i = F_i C_i`` and the switching law (24).
For the proof the state is split as ``e_i = [e_i^1; e_i^2]`` so that ``B_i = [0; B_i2]``
(25)–(26); ``M_i = [M_i1, M_i2]`` (27). Theorem 1 asks, for every rule,

* ``A_i^0`` Hurwitz;
* ``A_i^M = A^0_i11 - A^0_i12 M_i2^-1 M_i1`` (28) Hurwitz (the sliding motion (33): on
  ``s_i = 0``, ``e_i^2 = -M_i2^-1 M_i1 e_i^1``; the OCR of the proof drops that minus sign,
  (28) has it);
* ``λ_max(A_i^s) <= 0`` with ``A_i^s = ½ (M_i^T M_i A_i^0 + A_i^0^T M_i^T M_i)`` (29)
  (used in (31) to drop the term ``e^T A_i^s e`` of ``V' = s^T s'``, ``V = ½ s^T s`` (30)).

Structural facts (proved here, checked in tests/test_smo_gains.py)
-----------------------------------------------------------------

1. **λ_max(A^s) <= 0 forces an invariant surface.** ``M`` (q, n) with rank q < n: for
   ``x`` in ``ker M``, ``x^T A^s x = 0``; a negative semidefinite matrix with ``x^T S x = 0``
   has ``S x = 0``, i.e. ``½ M^T M A^0 x = 0``, i.e. ``M A^0 x = 0``. So ``ker M`` must be
   ``A^0``-invariant: the row space of ``M`` is left-invariant, ``M A^0 = -Λ M`` for some
   ``Λ`` (q, q), and then ``A^s = -M^T sym(Λ) M``; ``λ_max(A^s) <= 0`` iff
   ``sym(Λ) >= 0`` (on the range of ``M``). Equality ``λ_max(A^s) = 0`` is then forced (the
   kernel of ``M`` is in the kernel of ``A^s``): the condition is non-strict, it can only hold
   with equality, and it is tested with a relative tolerance.

   For ``p = 1`` (``M = m^T``, ``w = A^0^T m``): ``A^s = ½ (m w^T + w m^T)`` has the nonzero
   eigenvalues ``½ (m·w ± |m||w|)`` on ``span{m, w}`` (and 0 on its orthogonal complement), so
   ``λ_max(A^s) >= 0`` with equality iff ``w = -c m``, ``c >= 0``.

2. **With p = m, Theorem 1 contradicts Assumption 1.** ``M A^0 = -Λ M`` with
   ``M = F C`` gives ``F C A = (F C K - Λ F) C``: the rows of ``F C A`` must lie in the row
   space of ``C`` -- independent of ``K``. If ``F`` is square and invertible (``p = m``, needed
   for ``M_i2`` invertible) this is ``C A = Γ C``: ``ker C`` is ``A``-invariant, hence
   unobservable. So for ``p = m < n`` **no** ``K_i, F_i`` satisfy Theorem 1 for an observable
   ``(A_i, C_i)`` (Assumption 1). For ``p = 1`` the infimum of ``λ_max(A^s)`` over ``K`` is
   0, approached only as ``C K -> +∞`` and never attained when ``C A`` is not a multiple of
   ``C``. For ``p > m`` the condition restricts ``F_i``: its rows must lie in the left null
   space of ``C A (I - C^+ C)``.

3. **With p = m, F_i and K_i cancel in (28).** ``M_i2^-1 M_i1 = C_2^-1 F^-1 F C_1 = C_2^-1 C_1``
   and the ``K_1`` terms of ``A^0_11`` and ``A^0_12`` cancel: ``A_i^M = A_11 - A_12 C_2^-1 C_1``,
   the zero dynamics of ``(A_i, B_i, C_i)`` (its invariant zeros). No gain or sliding matrix
   moves it; Example 1 has ``A_i^M = -1.89`` in both rules (the zero of ``3 s + 5.67``). In
   general ``A^M`` is the equivalent-control dynamics ``(I - B (M B)^-1 M) A^0`` restricted to
   ``ker M``, so ``M_i2`` invertible iff ``M_i B_i`` invertible (``B_i2`` invertible).

4. Under ``M A^0 = -Λ M`` the spectrum of ``A^0`` is ``eig(A^M) ∪ eig(-Λ)`` (block
   triangular in a basis adapted to ``ker M``), which :func:`design_theorem1` uses.

Public functions: :func:`theorem1_partition` (25)–(26), :func:`equivalent_dynamics` (28),
:func:`lyapunov_rate_matrix` (29), :func:`check_theorem1`, :func:`design_theorem1` (where the
structure allows it), :func:`design_relaxed` (a stated deviation from Theorem 1).

Conventions: a permutation ``perm`` (n,) maps the original state ``x`` to the reordered one
``z = x[perm]``; then ``A' = A[perm][:, perm]``, ``B' = B[perm]``, ``C' = C[:, perm]``,
``K' = K[perm]``. Rule indices in messages are 1-based as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from tsfault.design.lmi import undetectable_modes
from tsfault.design.observer_gains import DesignResult, design_observer_gains
from tsfault.design.smo_structure import (
    Theorem1Partition,
    _fmt_eigs,
    _freeze,
    _model,
    _nonneg,
    _row_space_residual,
    _stack,
    _Structure,
    _structure,
    equivalent_dynamics,
    lyapunov_rate_matrix,
    theorem1_partition,
)
from tsfault.design.theorem1_check import Theorem1Check, Theorem1Rule, check_theorem1
from tsfault.errors import DesignError, NotApplicableError
from tsfault.model.ts_model import TSModel

__all__ = [
    "RelaxedDesign",
    "Theorem1Check",
    "Theorem1Design",
    "Theorem1Partition",
    "Theorem1Rule",
    "check_theorem1",
    "design_relaxed",
    "design_theorem1",
    "equivalent_dynamics",
    "lyapunov_rate_matrix",
    "theorem1_partition",
]


# --------------------------------------------------------------------------------------------
# design by Theorem 1 (where the structure allows it)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Theorem1Design:
    """Gains satisfying Theorem 1, re-checked in numpy.

    Attributes
    ----------
    status : str
        ``"certified"``.
    gains : array (L, n, p)
        ``K_i`` (original coordinates).
    F : array (L, m, p)
        ``F_i`` (normalised so that ``M_i B_i = F_i C_i B_i = I``).
    Lambda : array (L, m, m)
        ``Λ_i = sliding_rate I``: ``M_i A_i^0 = -Λ_i M_i``, so ``s_i' = -Λ_i s_i + M_i h_i B_i
        (ν - ΔF_i)`` and ``A_i^s = -sliding_rate M_i^T M_i``.
    invariance_residual : array (L,)
        Numpy ``||M_i A_i^0 + Λ_i M_i||_F / (||M_i|| ||A_i^0||)``.
    AM_certificates : tuple of DesignResult or None
        Per rule, the LMI certificate of ``A_i^M``'s decay rate when ``K_i`` moves it
        (``p > m``); ``None`` when ``A_i^M`` is fixed (``p = m``: the plant's zero dynamics).
    check : Theorem1Check
        :func:`check_theorem1` on the result (``check.holds`` is True).
    alpha, sliding_rate : float
        Decay rates required of ``A_i^M`` and of ``s_i``
        (``eig A_i^0 = eig A_i^M ∪ {-sliding_rate}``).
    partition : Theorem1Partition
    message : str
    """

    status: str
    gains: np.ndarray
    F: np.ndarray
    Lambda: np.ndarray
    invariance_residual: np.ndarray
    AM_certificates: tuple[DesignResult | None, ...]
    check: Theorem1Check
    alpha: float
    sliding_rate: float
    partition: Theorem1Partition
    message: str


def _require_rank_cb(model: TSModel, name: str) -> None:
    """``rank(C_i B_i) = m`` for every rule, else :class:`NotApplicableError`."""
    m = model.n_inputs
    for i in range(model.n_rules):
        r = int(np.linalg.matrix_rank(model.C[i] @ model.B[i]))
        if r < m:
            raise NotApplicableError(
                f"{name}: rank(C_{i + 1} B_{i + 1}) = {r}; expected m = {m}: every F_{i + 1} "
                f"gives a singular M_{i + 1} B_{i + 1} = F C B, so M_{i + 1}2 is singular and the "
                "sliding motion (28) is undefined; strategy 1 does not apply"
            )


def _impossible_message(model: TSModel, bad: list[tuple[int, _Structure, float | None]]) -> str:
    """Why Theorem 1 is impossible in the rules ``bad`` = [(i, structure, given-F residual)]."""
    n, m, p = model.n_states, model.n_inputs, model.n_outputs
    labs = ", ".join(str(i + 1) for i, _, _ in bad)
    text = (
        f"design_theorem1 for {model.name or 'the model'}: Theorem 1 cannot be satisfied in "
        f"rule(s) {labs}: λ_max(A_i^s) <= 0 (29) with rank M_i < n = {n} needs the "
        "left-invariance M_i A_i^0 = -Λ M_i (ker M_i invariant under A_i^0 = A_i - K_i C_i, "
        "sym Λ >= 0), i.e. F_i C_i A_i = (F_i C_i K_i - Λ F_i) C_i: the rows of F_i C_i A_i must "
        "lie in the row space of C_i, whatever K_i. "
    )
    if p == m:
        text += (
            f"With p = m = {m} (F_i square, and invertible for M_i2) this is C_i A_i = Γ C_i for "
            "some Γ; adding -(C_i K_i) C_i only adds a multiple of C_i, so no K_i, F_i make "
            "λ_max(A_i^s) <= 0 (and C_i A_i = Γ C_i would make ker C_i A_i-invariant, i.e. "
            "(A_i, C_i) unobservable, contrary to Assumption 1)."
        )
        if p == 1:
            text += (
                " For p = 1, λ_max(A^s) = ½(m·w + |m||w|) >= 0 with m = M^T, w = A^0^T m, "
                "= 0 iff w = -c m (c >= 0); its infimum over K is 0, approached only as "
                "C K -> +∞, never attained."
            )
    details = []
    for i, st, given in bad:
        lab = i + 1
        A, C = model.A[i], model.C[i]
        CA = C @ A
        G, R = _row_space_residual(CA, C)
        d = (
            f"rule {lab}: C A = {np.array2string(CA, precision=4)}, best least-squares "
            f"Γ = {np.array2string(G, precision=4)}, residual C A - Γ C = "
            f"{np.array2string(R, precision=4)} (relative {st.residual:.3g})"
        )
        if given is not None:
            d += f"; with the given F_{lab}: ||F C A (I - C^+ C)||/||F C A|| = {given:.3g}"
        elif p != m:
            d += f"; no F_{lab}: {st.reason}"
        details.append(d)
    return (
        text
        + " "
        + "; ".join(details)
        + ". design_relaxed() gives a stated deviation from Theorem 1."
    )


def design_theorem1(
    model: TSModel,
    *,
    alpha: float = 0.5,
    sliding_rate: float | None = None,
    F=None,
    tol: float = 1e-9,
    pbh_tol: float = 1e-6,
    margin: float = 1e-3,
) -> Theorem1Design:
    """``K_i``, ``F_i`` satisfying Theorem 1, by direct construction (plus an LMI if p > m).

    Construction per rule, in the coordinates of :func:`theorem1_partition`:

    1. ``F_i`` (m, p): rows in the left null space ``Z`` of ``C A (I - C^+ C)`` (necessary,
       module docstring fact 2), ``F_i = (Z^T C B)^+ Z^T`` so that ``M_i B_i = I``; or the
       given ``F`` (checked). For ``p = m`` this is ``F_i = (C_i B_i)^-1`` and requires
       ``C_i A_i = Γ C_i``.
    2. ``Q = F C K = (F C A + Λ F C) C^+`` with ``Λ = sliding_rate I`` gives
       ``M A^0 = -Λ M`` exactly, hence ``A^s = -sliding_rate M^T M <= 0``.
    3. ``A^M = Ā - K_1 H`` with ``Ā = A_11 - A_12 G C_1``, ``H = (I - C_2 G) C_1``,
       ``G = M_2^-1 F``: for ``p = m``, ``H = 0`` and ``A^M`` is fixed (the zero dynamics);
       otherwise ``K_1`` comes from :func:`~tsfault.design.observer_gains.design_observer_gains`
       on ``(Ā, H)`` with decay ``alpha``. ``K_2 = M_2^-1 (Q - F C_1 K_1)``.
    4. Numpy re-check: :func:`check_theorem1` must hold, ``||M A^0 + Λ M||`` ~ 0,
       ``max Re eig A^M <= -alpha``, ``max Re eig A^0 < 0``.

    ``alpha >= 0`` is the decay rate asked of ``A_i^M``; ``sliding_rate > 0`` (default
    ``max(alpha, 1)``) that of ``s_i``. ``F`` (L, m, p) or (m, p) optionally fixes ``F_i``.

    Raises
    ------
    DesignError
        Theorem 1 is impossible (left-invariance fails for every ``F_i``, with the numbers;
        Example 1 is such a case), ``A_i^M`` is fixed and not fast enough, or the re-check
        fails.
    NotApplicableError
        The partition (25)–(26) does not exist, or ``rank(C_i B_i) < m`` (then ``M_i2`` is
        singular for every ``F_i``; Example 2).
    """
    model = _model(model)
    alpha = _nonneg("alpha", alpha)
    rate = (
        max(alpha, 1.0)
        if sliding_rate is None
        else _nonneg("sliding_rate", sliding_rate, positive=True)
    )
    tol = _nonneg("tol", tol, positive=True)
    L, n, p, m = model.n_rules, model.n_states, model.n_outputs, model.n_inputs
    name = f"design_theorem1 for {model.name or 'the model'}"
    part = theorem1_partition(model.B)
    if not part.exists:
        raise NotApplicableError(f"{name}: {part.message}")
    assert part.perms is not None  # the partition exists, so it has its permutations
    f_given = None if F is None else _stack("F", F, L, (m, p))
    _require_rank_cb(model, name)
    n1 = part.n1
    K_all = np.zeros((L, n, p))
    F_all = np.zeros((L, m, p))
    certs: list[DesignResult | None] = []
    F_pick: list[np.ndarray] = []
    bad: list[tuple[int, _Structure, float | None]] = []
    for i in range(L):
        A, B, C = model.A[i], model.B[i], model.C[i]
        st = _structure(A, B, C, tol)
        if f_given is None:
            if st.F is None:
                bad.append((i, st, None))
            F_pick.append(cast(np.ndarray, st.F))  # a None here is in bad, which raises
        else:
            FCA = f_given[i] @ C @ A
            _, R = _row_space_residual(FCA, C)
            rel = float(np.linalg.norm(R)) / max(float(np.linalg.norm(FCA)), 1e-300)
            if rel > tol * max(1.0, float(np.linalg.cond(C))):
                bad.append((i, st, rel))
            F_pick.append(f_given[i])
    if bad:
        raise DesignError(_impossible_message(model, bad))
    for i in range(L):
        lab = i + 1
        A, C = model.A[i], model.C[i]
        Fi = F_pick[i]
        perm = part.perms[i]
        Ar, Cr = A[perm][:, perm], C[:, perm]
        C1, C2 = Cr[:, :n1], Cr[:, n1:]
        M2 = Fi @ C2
        if not (np.linalg.cond(M2) < 1.0 / tol):
            raise DesignError(
                f"{name}: M_{lab}2 = F_{lab} C_{lab}2 = {np.array2string(M2, precision=4)} is "
                f"singular; expected invertible for (28) (M_{lab} B_{lab} must be invertible)"
            )
        G = np.linalg.solve(M2, Fi)  # (m, p)
        Abar = Ar[:n1, :n1] - Ar[:n1, n1:] @ G @ C1
        H = C1 - C2 @ (G @ C1)
        Lam = rate * np.eye(m)
        Q = (Fi @ C @ A + Lam @ Fi @ C) @ np.linalg.pinv(C)
        hscale = max(1.0, float(np.linalg.norm(C1, 2)))
        if n1 == 0 or float(np.linalg.norm(H, 2)) <= tol * hscale:
            eigs = np.linalg.eigvals(Abar) if n1 else np.zeros(0)
            worst = float(np.max(eigs.real)) if n1 else -math.inf
            if worst > -alpha:
                raise DesignError(
                    f"{name}: A_{lab}^M = A_11 - A_12 C_2^-1 C_1 (28) is fixed (with p = m the "
                    f"K_{lab} and F_{lab} terms cancel: it is the zero dynamics of (A_{lab}, "
                    f"B_{lab}, C_{lab}), here also the unobservable modes) and has eigenvalues "
                    f"{_fmt_eigs(eigs)}; expected real parts <= -alpha = {-alpha:g}"
                    + (f": choose alpha < {-worst:.6g}" if worst < 0 else "")
                )
            K1 = np.zeros((n1, p))
            certs.append(None)
        else:
            modes = undetectable_modes(Abar, H, threshold=-alpha - 1e-12, tol=pbh_tol)
            if modes:
                lam = max(modes, key=lambda t: t[0].real)[0]
                raise DesignError(
                    f"{name}: A_{lab}^M = Ā - K_{lab},1 H (28) has the mode λ = {lam:.6g} that "
                    f"no K_{lab},1 moves (PBH on (Ā, H) with H = (I - C_2 M_2^-1 F) C_1); "
                    f"expected Re λ < -alpha = {-alpha:g}"
                )
            cert = design_observer_gains(
                Abar[None],
                H[None],
                alpha=alpha,
                margin=margin,
                pbh_tol=pbh_tol,
                name=f"{name}: A_{lab}^M (28) by K_{lab},1",
            )
            K1 = np.asarray(cert.gains[0])
            certs.append(cert)
        K2 = np.linalg.solve(M2, Q - Fi @ C1 @ K1)
        Kr = np.vstack([K1, K2])
        Ki = np.empty_like(Kr)
        Ki[perm] = Kr
        K_all[i] = Ki
        F_all[i] = Fi

    # numpy re-check -------------------------------------------------------------------------
    chk = check_theorem1(model, K_all, F_all, tol=tol)
    inv = np.zeros(L)
    for i in range(L):
        M = F_all[i] @ model.C[i]
        A0 = model.A[i] - K_all[i] @ model.C[i]
        inv[i] = float(np.linalg.norm(M @ A0 + rate * M)) / max(
            float(np.linalg.norm(M, 2) * np.linalg.norm(A0, 2)), 1e-300
        )
    am_worst = np.nan_to_num(chk.AM_max_real, nan=-math.inf)
    ok = (
        chk.holds
        and bool(np.all(inv <= 1e3 * tol))
        and bool(np.all(am_worst <= -alpha + 1e-7 * max(1.0, alpha)))
        and bool(np.all(np.isfinite(K_all)))
    )
    if not ok:
        raise DesignError(
            f"{name}: the numpy re-check failed: {chk.message}; invariance residuals "
            f"{np.array2string(inv, precision=3)}; max Re eig A_i^M "
            f"{np.array2string(am_worst, precision=4)}"
            + (f"; {'; '.join(chk.failures)}" if chk.failures else "")
        )
    msg = (
        f"{name}: Theorem 1 holds in all {L} rules (numpy re-check): max Re eig A_i^0 = "
        f"{float(np.max(chk.A0_max_real)):.4g}, max Re eig A_i^M = {float(np.max(am_worst)):.4g} "
        f"(<= -alpha = {-alpha:g}), λ_max(A_i^s) = -{rate:g}·λ(M^T M) so max = "
        f"{float(np.max(chk.As_max)):.2e} (0 up to rounding, forced by rank M < n)"
    )
    return Theorem1Design(
        status="certified",
        gains=_freeze(K_all),
        F=_freeze(F_all),
        Lambda=_freeze(np.repeat((rate * np.eye(m))[None], L, axis=0)),
        invariance_residual=_freeze(inv),
        AM_certificates=tuple(certs),
        check=chk,
        alpha=alpha,
        sliding_rate=rate,
        partition=part,
        message=msg,
    )


# --------------------------------------------------------------------------------------------
# the relaxed design (a deviation from Theorem 1)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RelaxedDesign:
    """Gains for a working RSMO that do NOT satisfy Theorem 1 (a stated deviation).

    Attributes
    ----------
    gains : array (L, n, p)
        ``K_i`` from the common-``P`` LMI: ``Σ h_i h_j (A_i - K_i C_j)`` quadratically stable
        with decay ``alpha`` (replaces "``A_i^0`` Hurwitz" by a stronger, blended condition).
    F : array (L, m, p)
        ``F_i = (C_i B_i)^+`` (``M_i B_i = I``) unless given.
    lmi : DesignResult
        The certificate of :func:`~tsfault.design.observer_gains.design_observer_gains`.
    check : Theorem1Check
        Theorem 1 on these gains; ``check.failures`` lists what is not met (``λ_max(A^s) > 0``).
    theorem1_holds : bool
    alpha : float
    deviation : str
        What is given up, in words.
    message : str
    """

    gains: np.ndarray
    F: np.ndarray
    lmi: DesignResult
    check: Theorem1Check
    theorem1_holds: bool
    alpha: float
    deviation: str
    message: str


def design_relaxed(
    model: TSModel,
    *,
    alpha: float = 0.5,
    F=None,
    margin: float = 1e-3,
    max_gain_norm: float | None = None,
    pbh_tol: float = 1e-6,
    tol: float = 1e-9,
) -> RelaxedDesign:
    """A DEVIATION from Theorem 1: quadratically stable ``A_i - K_i C_j``, Hurwitz ``A_i^M``.

    * ``K_i``: :func:`~tsfault.design.observer_gains.design_observer_gains` with ``A_i`` in
      place of ``Ā_i`` (one ``P``, decay ``alpha``, Clarabel, numpy re-check). With a common
      ``C`` every ``A_i - K_i C_j = A_i^0`` is Hurwitz with ``Re λ <= -alpha``.
    * ``F_i``: for ``p = m``, ``A_i^M`` does not depend on ``F_i`` or ``K_i`` (module
      docstring fact 3: it is the zero dynamics; Example 1: -1.89), and the sign of ``F_i``
      does not matter to (24) either (``s^T M B ν = -||s^T M B|| (...)`` for either sign); only
      its scale matters, through ``ρ ||s|| ||M B||`` and ``Δ ∝ ||s||^(2β)``. We normalise
      ``M_i B_i = F_i C_i B_i = I``: ``F_i = (C_i B_i)^+`` (Example 1: ``1/3``, ``1/1.95``).
      For ``p > m`` that choice also fixes ``A_i^M``; it is checked, not optimised.
    * What is given up: ``λ_max(A_i^s) <= 0`` (29), impossible for observable ``(A_i, C_i)``
      with ``p = m``; reported in ``check``. Without it the reaching argument (31)–(32) needs
      ``ρ_i`` to dominate ``||M_i A_i^0 e_i|| / ||M_i B_i||`` as well, which decays with
      ``e_i`` (``A_i^0`` Hurwitz) but is not covered by ``ρ_i >= ||ΔF_i||``.

    Raises
    ------
    NotApplicableError
        ``rank(C_i B_i) < m`` (no ``F_i`` makes ``M_i B_i``, hence ``M_i2``, invertible; e.g.
        Example 2 with ``C B = 0``), or the partition does not exist.
    DesignError
        An unobservable mode of ``(A_i, C_i)`` with ``Re λ >= -alpha``; the LMI fails;
        ``A_i^M`` is not Hurwitz (for ``p = m`` the plant is non-minimum phase: no choice
        helps).
    """
    model = _model(model)
    alpha = _nonneg("alpha", alpha)
    tol = _nonneg("tol", tol, positive=True)
    L, p, m = model.n_rules, model.n_outputs, model.n_inputs
    name = f"design_relaxed for {model.name or 'the model'} (deviation from Theorem 1)"
    part = theorem1_partition(model.B)
    if not part.exists:
        raise NotApplicableError(f"{name}: {part.message}")
    _require_rank_cb(model, name)
    if F is None:
        F_all = np.stack([np.linalg.pinv(model.C[i] @ model.B[i]) for i in range(L)])
    else:
        F_all = _stack("F", F, L, (m, p))
    for i in range(L):
        modes = undetectable_modes(model.A[i], model.C[i], threshold=-alpha - 1e-12, tol=pbh_tol)
        if modes:
            lam = max(modes, key=lambda t: t[0].real)[0]
            raise DesignError(
                f"{name}: (A_{i + 1}, C_{i + 1}) has the mode λ = {lam:.6g} that C_{i + 1} does "
                f"not see (PBH); no K_{i + 1} moves it; expected Re λ < -alpha = {-alpha:g}"
            )
    lmi = design_observer_gains(
        model.A,
        model.C,
        alpha=alpha,
        margin=margin,
        max_gain_norm=max_gain_norm,
        pbh_tol=pbh_tol,
        name=f"{name}: common P for A_i - K_i C_j",
    )
    K = np.asarray(lmi.gains)
    chk = check_theorem1(model, K, F_all, tol=tol)
    for r in chk.rules:
        if r.AM_hurwitz is not True:
            what = (
                "for p = m it is the zero dynamics A_11 - A_12 C_2^-1 C_1 of the plant "
                "(non-minimum phase): no K_i, F_i changes it"
                if p == m
                else "try another F"
            )
            raise DesignError(
                f"{name}: A_{r.rule}^M (28) is not Hurwitz: eigenvalues {_fmt_eigs(r.AM_eigs)}"
                f"{' (' + r.AM_reason + ')' if r.AM_reason else ''}; {what}"
            )
    if not bool(np.all(chk.A0_max_real < 0.0)):
        raise DesignError(  # pragma: no cover - implied by the re-checked LMI
            f"{name}: numpy re-check failed: max Re eig A_i^0 = {chk.A0_max_real}"
        )
    failed = list(chk.failures)
    deviation = (
        "deviation from Theorem 1: λ_max(A_i^s) <= 0 (29) is not required"
        + (" and fails: " + "; ".join(failed) if failed else " (it happens to hold)")
        + "; A_i^0 Hurwitz is replaced by quadratic stability of Σ h_i h_j (A_i - K_i C_j) "
        f"with decay {alpha:g}"
    )
    msg = (
        f"{lmi.message}; A_i^M eigenvalues "
        + ", ".join(_fmt_eigs(r.AM_eigs) for r in chk.rules)
        + "; λ_max(A_i^s) = "
        + ", ".join(f"{r.As_max:.4g}" for r in chk.rules)
    )
    return RelaxedDesign(
        gains=_freeze(K),
        F=_freeze(F_all),
        lmi=lmi,
        check=chk,
        theorem1_holds=chk.holds,
        alpha=alpha,
        deviation=deviation,
        message=msg,
    )
