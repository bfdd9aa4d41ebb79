"""Observer gains ``K_i`` for the error system (56) of strategy 2, and checks of given gains.

:func:`design_observer_gains` finds ``K_i`` (L, n, p) such that (56),
``x~' = sum_i sum_j h_i h_j (Ā_i - K_i C_j) x~``, is quadratically stable with decay rate
``alpha``: one ``P = P^T >= I`` and ``Y_i = P K_i`` with

    Φ_ii <= -margin I,   Φ_ij + Φ_ji <= -margin I  (i < j),
    Φ_ij = He(P Ā_i - Y_i C_j) + 2 alpha P,
    [[κ I, Y_i^T], [Y_i, I]] >= 0   (||Y_i|| <= sqrt κ, hence ||K_i|| <= sqrt κ as P >= I),
    P <= s I,

minimising ``κ + cond_weight * s`` (moderate gains, and a well-conditioned ``P``). The paper
only asks for ``Ā_i - K_i C_i`` Hurwitz (after (56), Remark 5); that does not make the blended
system (56) stable, the common ``P`` does.

Before solving, every ``(Ā_i, C_i)`` is PBH-tested: a mode of ``Ā_i`` that ``C_i`` does not
see cannot be moved by ``K_i``. For ``Ā_i = A_i - B_i D_i^-1 Γ_i`` these modes are the
invariant zeros of ``(A_i, B_i, C_i)`` (the zero dynamics): an unstable one (a non-minimum-
phase plant) makes (56) impossible to stabilise, contrary to Remark 5.

:func:`check_gains` evaluates given gains (e.g. the paper's ``L_i`` of Example 2).

A certified design is stored on disk (:mod:`tsfault.design.cache`); a later call with the same
inputs loads ``P``, ``K_i`` and ``κ`` and runs on them the numpy re-check a fresh solution
gets, solving afresh if it fails. cvxpy is imported only when an LMI is solved.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from tsfault.design import cache as design_cache
from tsfault.design.lmi import (
    SOLVER,
    as_stacks,
    block_max_eigs,
    certified_decay,
    check_alpha,
    closed_loop_eigs,
    solve,
    sym,
    undetectable_modes,
)
from tsfault.errors import DesignError, InvalidValueError
from tsfault.inverse.linear import TSInverse, ts_inverse
from tsfault.model.ts_model import TSModel

__all__ = [
    "DesignResult",
    "GainCheck",
    "check_gains",
    "design_for_inverse",
    "design_observer_gains",
]


def _freeze(arr: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(arr)
    out.setflags(write=False)
    return out


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is {value!r}; expected a positive number") from None
    if not (np.isfinite(v) and v > 0.0):
        raise InvalidValueError(f"{name} is {value!r}; expected a finite number > 0")
    return v


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Certified observer gains for (56).

    Attributes
    ----------
    status : str
        ``"certified"``: the solver said optimal and the numpy re-check passed.
    gains : array (L, n, p)
        ``K_i = P^-1 Y_i``.
    P : array (n, n)
        The common Lyapunov matrix (symmetrised numeric solution).
    alpha : float
        Certified decay rate of ``V = x~^T P x~`` (``V' <= -2 alpha V``).
    block_max_eig : array (L, L)
        Numpy-recomputed ``λ_max(Φ_ii)`` on the diagonal, ``λ_max(Φ_ij + Φ_ji)`` off it; all
        ``< 0``.
    P_min_eig : float
        Smallest eigenvalue of ``P`` (``> 0``).
    closed_loop_eigs : complex array (L, L, n)
        Eigenvalues of every ``Ā_i - K_i C_j``.
    gain_norms : array (L,)
        Spectral norms ``||K_i||``.
    kappa : float
        Optimal bound ``κ`` (``||K_i|| <= sqrt κ``).
    P_cond : float
        Condition number of ``P`` (transient bound ``sqrt(P_cond) e^(-alpha t)``).
    decay_of_P : float
        Largest decay rate this ``P`` certifies for these gains (``>= alpha``).
    solver, solver_status : str
        ``"CLARABEL"`` and ``"optimal"``.
    message : str
        One-line summary.
    cached : bool
        ``True`` if ``P``, ``K_i`` and ``κ`` were loaded from the design cache
        (:mod:`tsfault.design.cache`) instead of solved in this call; they passed the same
        numpy re-check as a fresh solution and are bit-identical to the solve that stored
        them (whose solver and status the fields above give).
    """

    status: str
    gains: np.ndarray
    P: np.ndarray
    alpha: float
    block_max_eig: np.ndarray
    P_min_eig: float
    closed_loop_eigs: np.ndarray
    gain_norms: np.ndarray
    kappa: float
    P_cond: float
    decay_of_P: float
    solver: str
    solver_status: str
    message: str
    cached: bool = False

    @property
    def max_real_part(self) -> float:
        """Largest real part over the eigenvalues of all ``Ā_i - K_i C_j``."""
        return float(np.max(self.closed_loop_eigs.real))


def _pbh_gate(a: np.ndarray, c: np.ndarray, alpha: float, tol: float, name: str) -> None:
    for i in range(a.shape[0]):
        modes = undetectable_modes(a[i], c[i], threshold=-alpha - 1e-12, tol=tol)
        if not modes:
            continue
        lam, smin, rank = max(modes, key=lambda t: t[0].real)
        n = a.shape[1]
        if lam.real >= 0.0:
            what = (
                f"an unstable mode λ = {lam:.6g} that C_{i + 1} does not see (PBH: rank "
                f"[λI - Ā_{i + 1}; C_{i + 1}] = {rank} < n = {n}, smallest singular value "
                f"{smin:.2e}). With Ā_i = A_i - B_i D_i^-1 Γ_i of (56) such a mode is an "
                f"invariant zero of (A_{i + 1}, B_{i + 1}, C_{i + 1}): the plant has unstable "
                "zero dynamics (it is non-minimum phase), and no K_i makes Ā_i - K_i C_i "
                "Hurwitz. Strategy 2 does need a minimum-phase plant, contrary to Remark 5"
            )
        else:
            what = (
                f"the mode λ = {lam:.6g} that C_{i + 1} does not see (PBH: rank "
                f"[λI - Ā_{i + 1}; C_{i + 1}] = {rank} < n = {n}); for Ā_i of (56) it is a zero "
                f"of the plant (stable zero dynamics), but it is slower than the requested "
                f"decay rate alpha = {alpha:g}: no K_i moves it; choose alpha < {-lam.real:.6g}"
            )
        raise DesignError(f"{name}: observer design for (56) impossible: Ā_{i + 1} has {what}")


#: Kind of design in the cache (:mod:`tsfault.design.cache`).
_CACHE_KIND = "observer56"


def design_observer_gains(
    A_bar,
    C,
    *,
    alpha: float = 0.5,
    margin: float = 1e-3,
    max_gain_norm: float | None = None,
    cond_weight: float = 1e-3,
    pbh_tol: float = 1e-6,
    name: str = "observer design",
    cache: bool = True,
) -> DesignResult:
    """Gains ``K_i`` making (56) quadratically stable with decay rate ``alpha``.

    ``A_bar`` (L, n, n) are the ``Ā_i`` of (56); ``C`` (L, p, n) or (p, n). ``margin`` is the
    strictness of the block inequalities (``P >= I`` fixes the scale); ``max_gain_norm``
    optionally caps ``||K_i||`` (constraint ``κ <= max_gain_norm²``). The objective is
    ``κ + cond_weight * s`` with ``I <= P <= s I``: the gain bound plus a small weight on the
    condition number of ``P`` (which bounds the transient,
    ``||x~(t)|| <= sqrt(cond P) e^(-alpha t) ||x~(0)||``). Without it the infimum of ``κ`` is
    approached only as ``P`` becomes unbounded (e.g. Example 1, whose zero at -1.89 cannot be
    moved) and Clarabel ends with ``optimal_inaccurate``.

    With ``cache`` (and unless ``TSFAULT_DESIGN_CACHE=0``) a design certified before with the
    same inputs and options is loaded from disk (:mod:`tsfault.design.cache`) and re-checked in
    numpy exactly as a fresh solution is; if that check fails it is solved again. A new
    certified design is stored.

    Raises
    ------
    DesignError
        An undetectable mode with ``Re λ >= -alpha`` (the unstable or slow zero dynamics are
        named); Clarabel status other than ``"optimal"``; the numpy re-check of the numeric
        solution fails.
    """
    a, c, _ = as_stacks(A_bar, C)
    alpha = check_alpha(alpha)
    margin = _positive("margin", margin)
    pbh_tol = _positive("pbh_tol", pbh_tol)
    cond_weight = _positive("cond_weight", cond_weight)
    if max_gain_norm is not None:
        max_gain_norm = _positive("max_gain_norm", max_gain_norm)
    _pbh_gate(a, c, alpha, pbh_tol, name)

    inputs = {"A_bar": a, "C": c}
    options = {
        "alpha": alpha,
        "margin": margin,
        "max_gain_norm": max_gain_norm,
        "cond_weight": cond_weight,
        "pbh_tol": pbh_tol,
    }
    use_cache = bool(cache) and design_cache.enabled()
    if use_cache:
        stored = design_cache.load(_CACHE_KIND, inputs, options)
        if stored is not None:
            result = _from_cache(stored, a, c, alpha, name)
            if result is not None:
                return result

    Pn, K, kappa, status = _solve_design(a, c, alpha, margin, max_gain_norm, cond_weight, name)
    result = _certify(Pn, K, kappa, a, c, alpha, name, status)
    if use_cache:
        design_cache.store(
            _CACHE_KIND,
            inputs,
            options,
            {"P": Pn, "K": K},
            {"kappa": kappa, "solver": SOLVER, "solver_status": status},
        )
    return result


def _from_cache(stored, a: np.ndarray, c: np.ndarray, alpha: float, name: str):
    """The stored design, re-checked as a fresh one; ``None`` if it does not pass."""
    arrays, scalars = stored
    L, p, n = c.shape
    Pn, K = arrays.get("P"), arrays.get("K")
    kappa = scalars.get("kappa")
    if (
        Pn is None
        or K is None
        or Pn.shape != (n, n)
        or K.shape != (L, n, p)
        or not isinstance(kappa, float)
        or scalars.get("solver") != SOLVER
        or scalars.get("solver_status") != "optimal"
    ):
        return None
    try:
        return _certify(Pn, K, kappa, a, c, alpha, name, "optimal", cached=True)
    except DesignError:
        return None


def _solve_design(
    a: np.ndarray,
    c: np.ndarray,
    alpha: float,
    margin: float,
    max_gain_norm: float | None,
    cond_weight: float,
    name: str,
) -> tuple[np.ndarray, np.ndarray, float, str]:
    """The LMI of :func:`design_observer_gains` solved by Clarabel: ``(P, K, κ, status)``."""
    import cvxpy as cp

    L, p, n = c.shape
    P = cp.Variable((n, n), symmetric=True)
    Y = [cp.Variable((n, p)) for _ in range(L)]
    kappa = cp.Variable(nonneg=True)
    s_max = cp.Variable(nonneg=True)
    eye_n, eye_p = np.eye(n), np.eye(p)

    def phi(i: int, j: int):
        X = P @ a[i] - Y[i] @ c[j]
        return X + X.T + 2.0 * alpha * P

    cons = [sym(P) - eye_n >> 0, s_max * eye_n - sym(P) >> 0]
    for i in range(L):
        cons.append(-sym(phi(i, i)) - margin * eye_n >> 0)
        for j in range(i + 1, L):
            cons.append(-sym(phi(i, j) + phi(j, i)) - margin * eye_n >> 0)
        bound = cp.bmat([[kappa * eye_p, Y[i].T], [Y[i], eye_n]])
        cons.append(sym(bound) >> 0)
    if max_gain_norm is not None:
        cons.append(kappa <= max_gain_norm**2)
    problem = cp.Problem(cp.Minimize(kappa + cond_weight * s_max), cons)
    try:
        status = solve(problem, name)
    except DesignError as exc:
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            cap = f" with ||K_i|| <= {max_gain_norm:g}" if max_gain_norm is not None else ""
            raise DesignError(
                f"{exc}. Every (Ā_i, C_i) passed the PBH test, so the rules are detectable one "
                f"by one; no common P >= I{cap} satisfies Φ_ii < 0 and Φ_ij + Φ_ji < 0 at "
                f"alpha = {alpha:g}: try a smaller alpha or margin, or a larger gain cap"
            ) from None
        raise

    Pn = 0.5 * (P.value + cast(np.ndarray, P.value).T)  # solved: solve() raised otherwise
    K = np.stack([np.linalg.solve(Pn, cast(np.ndarray, Yi.value)) for Yi in Y])
    return Pn, K, float(cast(np.ndarray, kappa.value)), status


def _certify(
    Pn: np.ndarray,
    K: np.ndarray,
    kappa: float,
    a: np.ndarray,
    c: np.ndarray,
    alpha: float,
    name: str,
    status: str,
    *,
    cached: bool = False,
) -> DesignResult:
    """The numpy re-check of a solution ``(P, K)`` and its report (fresh or from the cache)."""
    L = c.shape[0]
    blocks = block_max_eigs(Pn, a, c, K, alpha)
    p_min = float(np.linalg.eigvalsh(Pn)[0])
    if not (np.all(np.isfinite(K)) and np.all(blocks < 0.0) and p_min > 0.0):
        worst = np.unravel_index(int(np.argmax(blocks)), blocks.shape)
        raise DesignError(
            f"{name}: {SOLVER} reported 'optimal' but the numpy re-check failed: largest block "
            f"eigenvalue {float(np.max(blocks)):.3e} (block {worst[0] + 1},{worst[1] + 1}), "
            f"λ_min(P) = {p_min:.3e}; expected every block < 0 and P > 0"
        )
    eigs = closed_loop_eigs(a, c, K)
    norms = np.array([np.linalg.norm(K[i], 2) for i in range(L)])
    msg = (
        f"{name}: certified decay rate alpha = {alpha:g} (common P, {L} rules, "
        f"{L * (L + 1) // 2} blocks, largest block eigenvalue {float(np.max(blocks)):.3e}); "
        f"max ||K_i|| = {float(np.max(norms)):.4g}; max Re eig(Ā_i - K_i C_j) = "
        f"{float(np.max(eigs.real)):.4g}"
    )
    return DesignResult(
        status="certified",
        gains=_freeze(K),
        P=_freeze(Pn),
        alpha=alpha,
        block_max_eig=_freeze(blocks),
        P_min_eig=p_min,
        closed_loop_eigs=_freeze(eigs),
        gain_norms=_freeze(norms),
        kappa=kappa,
        P_cond=float(np.linalg.cond(Pn)),
        decay_of_P=certified_decay(Pn, a, c, K),
        solver=SOLVER,
        solver_status=status,
        message=msg,
        cached=cached,
    )


def design_for_inverse(
    system: TSInverse | TSModel,
    *,
    alpha: float = 0.5,
    margin: float = 1e-3,
    max_gain_norm: float | None = None,
    cond_weight: float = 1e-3,
    pbh_tol: float = 1e-6,
    cache: bool = True,
) -> DesignResult:
    """:func:`design_observer_gains` on ``Ā_i``, ``C_i`` of a :class:`TSInverse` (or a model).

    A :class:`TSModel` is first turned into its inverse by
    :func:`~tsfault.inverse.linear.ts_inverse` (which may raise ``NotApplicableError``).
    """
    if isinstance(system, TSModel):
        system = ts_inverse(system)
    if not isinstance(system, TSInverse):
        raise InvalidValueError(
            f"system is {type(system).__name__}; expected a TSInverse or a TSModel"
        )
    return design_observer_gains(
        system.A_bar,
        system.C,
        alpha=alpha,
        margin=margin,
        max_gain_norm=max_gain_norm,
        cond_weight=cond_weight,
        pbh_tol=pbh_tol,
        name=f"observer design for (56) of {system.model_name}",
        cache=cache,
    )


@dataclass(frozen=True, eq=False)
class GainCheck:
    """Report on given gains ``K_i`` for (56).

    Attributes
    ----------
    eigenvalues : complex array (L, L, n)
        Eigenvalues of ``Ā_i - K_i C_j``.
    max_real : array (L, L)
        Their largest real parts.
    hurwitz : bool array (L, L)
        ``max_real < 0``.
    diagonal_hurwitz : bool
        Every ``Ā_i - K_i C_i`` Hurwitz (the paper's condition, Remark 5).
    all_hurwitz : bool
        Every ``Ā_i - K_i C_j`` Hurwitz.
    common_P : bool
        A common Lyapunov matrix was found and re-checked: (56) is quadratically stable with
        decay rate ``alpha``.
    P : array (n, n) or None
        The ``P`` of the LMI (numeric, symmetrised); ``None`` if the solve failed.
    block_max_eig : array (L, L)
        Numpy ``λ_max`` of ``Φ_ii`` / ``Φ_ij + Φ_ji`` at that ``P``.
    lmi_bound : float
        The solver's optimal ``t`` in ``blocks <= t I`` (``< 0`` iff a certificate was found;
        its size depends on the scale of ``P``).
    decay_of_P : float
        Largest decay rate the found ``P`` certifies (:func:`~tsfault.design.lmi.certified_decay`;
        at most the slowest eigenvalue's ``-Re λ``).
    alpha, cond_max : float
        Decay rate tested and the bound ``I <= P <= cond_max I``.
    solver, solver_status, message : str
    """

    eigenvalues: np.ndarray
    max_real: np.ndarray
    hurwitz: np.ndarray
    diagonal_hurwitz: bool
    all_hurwitz: bool
    common_P: bool
    P: np.ndarray | None
    block_max_eig: np.ndarray
    lmi_bound: float
    decay_of_P: float
    alpha: float
    cond_max: float
    solver: str
    solver_status: str
    message: str

    def summary(self) -> str:
        """A short text report."""
        L = self.max_real.shape[0]
        diag = np.diag(self.max_real)
        lines = [
            f"gain check for (56): {L} rules, n = {self.eigenvalues.shape[2]}",
            "  max Re eig(Ā_i - K_i C_i), i = 1..L: " + ", ".join(f"{v:.4g}" for v in diag),
            f"  every Ā_i - K_i C_i Hurwitz: {'yes' if self.diagonal_hurwitz else 'no'}",
            f"  every Ā_i - K_i C_j Hurwitz: {'yes' if self.all_hurwitz else 'no'} "
            f"(largest real part {float(np.max(self.max_real)):.4g})",
            f"  common Lyapunov matrix (alpha = {self.alpha:g}, I <= P <= {self.cond_max:g} I): "
            f"{'yes' if self.common_P else 'no'} (LMI bound t* = {self.lmi_bound:.4g}, "
            f"largest re-checked block eigenvalue {float(np.max(self.block_max_eig)):.4g})",
            f"  decay rate certified by that P: {self.decay_of_P:.4g}",
            f"  {self.message}",
        ]
        return "\n".join(lines)


def check_gains(
    A_bar,
    C,
    K,
    *,
    alpha: float = 0.0,
    cond_max: float = 1e6,
) -> GainCheck:
    """Check given gains ``K`` (L, n, p) for (56) with ``A_bar`` (L, n, n), ``C`` (L, p, n).

    Eigenvalues of every ``Ā_i - K_i C_j``, and the LMI in ``P`` only: minimise ``t`` subject
    to ``I <= P <= cond_max I``, ``Φ_ii <= t I``, ``Φ_ij + Φ_ji <= t I`` (blocks scaled by the
    largest ``||Ā_i - K_i C_j||`` for conditioning; the sign of ``t`` is unchanged). A common
    ``P`` exists (``common_P``) if the numpy-rebuilt blocks at the solver's ``P`` are all
    negative definite; ``cond_max`` bounds the condition number of the ``P`` searched.

    Raises :class:`DesignError` if Clarabel does not return ``"optimal"``.
    """
    a, c, k = as_stacks(A_bar, C, K)
    if k is None:  # pragma: no cover - K is a required argument
        raise InvalidValueError("K is required")
    alpha = check_alpha(alpha)
    cond_max = _positive("cond_max", cond_max)
    if cond_max <= 1.0:
        raise InvalidValueError(f"cond_max is {cond_max!r}; expected > 1")
    eigs = closed_loop_eigs(a, c, k)
    max_real = eigs.real.max(axis=2)
    hurwitz = max_real < 0.0
    diag_ok = bool(np.all(np.diag(hurwitz)))
    all_ok = bool(np.all(hurwitz))

    P_value, t_value, scale, status = _common_lyapunov(a, c, k, alpha, cond_max)
    Pn = 0.5 * (P_value + P_value.T)
    blocks = block_max_eigs(Pn, a, c, k, alpha)
    p_min = float(np.linalg.eigvalsh(Pn)[0])
    t_star = t_value * scale
    common = bool(np.all(blocks < 0.0) and p_min > 0.0)
    if common:
        msg = (
            f"certified: P with eigenvalues in [{p_min:.3g}, "
            f"{float(np.linalg.eigvalsh(Pn)[-1]):.3g}] makes every block negative definite"
        )
    elif t_star < 0.0:
        msg = (
            f"{SOLVER} found t* = {t_star:.3g} < 0 but the numpy re-check failed (largest block "
            f"eigenvalue {float(np.max(blocks)):.3g}): not certified"
        )
    else:
        msg = (
            f"no common P with I <= P <= {cond_max:g} I: the best P still leaves a block "
            f"eigenvalue t* = {t_star:.4g} >= 0; quadratic stability of (56) with these gains "
            "is not shown"
        )
    return GainCheck(
        eigenvalues=_freeze(eigs),
        max_real=_freeze(max_real),
        hurwitz=_freeze(hurwitz),
        diagonal_hurwitz=diag_ok,
        all_hurwitz=all_ok,
        common_P=common,
        P=_freeze(Pn),
        block_max_eig=_freeze(blocks),
        lmi_bound=t_star,
        decay_of_P=certified_decay(Pn, a, c, k) if common else float("nan"),
        alpha=alpha,
        cond_max=cond_max,
        solver=SOLVER,
        solver_status=status,
        message=msg,
    )


#: Kind of the stored common-P searches of :func:`check_gains` (:mod:`tsfault.design.cache`).
_CHECK_KIND = "check_gains"


def _common_lyapunov(
    a, c, k, alpha: float, cond_max: float
) -> tuple[np.ndarray, float, float, str]:
    """``(P, t, scale, status)`` of the LMI of :func:`check_gains`: the solver's ``P`` and
    ``t`` (blocks scaled by ``scale``). Stored in the design cache (exact float64 bits), so a
    later check of the same gains solves nothing; its certificate is computed from ``P`` in
    numpy either way."""
    L, n = c.shape[0], c.shape[2]
    M = [[a[i] - k[i] @ c[j] for j in range(L)] for i in range(L)]
    scale = max(1.0, max(float(np.linalg.norm(M[i][j], 2)) for i in range(L) for j in range(L)))
    inputs = {"A_bar": a, "C": c, "K": k}
    options = {"alpha": alpha, "cond_max": cond_max}
    if design_cache.enabled():
        stored = design_cache.load(_CHECK_KIND, inputs, options)
        if stored is not None:
            arrays, scalars = stored
            P, t, status = arrays.get("P"), scalars.get("t"), scalars.get("solver_status")
            if (
                P is not None and P.shape == (n, n) and isinstance(t, float)
                and isinstance(status, str)
            ):  # fmt: skip
                return P, t, scale, status
    import cvxpy as cp

    Pv = cp.Variable((n, n), symmetric=True)
    tv = cp.Variable()
    eye = np.eye(n)

    def phi(i: int, j: int):
        X = Pv @ (M[i][j] / scale)
        return X + X.T + (2.0 * alpha / scale) * Pv

    cons = [sym(Pv) - eye >> 0, cond_max * eye - sym(Pv) >> 0]
    for i in range(L):
        cons.append(tv * eye - sym(phi(i, i)) >> 0)
        for j in range(i + 1, L):
            cons.append(tv * eye - sym(phi(i, j) + phi(j, i)) >> 0)
    problem = cp.Problem(cp.Minimize(tv), cons)
    status = solve(problem, "check_gains: common Lyapunov matrix LMI")

    P_value, t_value = np.array(Pv.value, dtype=float), float(cast(np.ndarray, tv.value))
    if design_cache.enabled():
        design_cache.store(
            _CHECK_KIND, inputs, options, {"P": P_value}, {"t": t_value, "solver_status": status}
        )
    return P_value, t_value, scale, status
