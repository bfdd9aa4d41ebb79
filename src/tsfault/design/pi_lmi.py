"""LMI gains of the proportional-integral (PI) observer with an exo-model of the fault.

The augmented state ``x̄ = [x; ξ]`` carries the fault ``f = H ξ`` with ``ξ' = S ξ``; with
``E_i`` the fault's input matrix (``B_i`` in input coordinates, a constant ``E`` in
acceleration coordinates, see :func:`~tsfault.design.pi_model.fault_rows`)::

    Ā_i = [[A_i, E_i H], [0, S]],   B̄_i = [B_i; 0],   C̄_i = [C_i, 0].

The error ``e = x̄ − x̄̂`` of ``x̄̂' = Σ h_i [Ā_i x̄̂ + B̄_i u + L_i (y − Σ h_j C̄_j x̄̂)]`` obeys
``e' = Σ_i Σ_j h_i h_j (Ā_i − L_i C̄_j) e + N̄ w`` (``w`` the part of ``ξ'`` the exo-model
misses). With ``W_i = P L_i`` and ``Φ_ij = He(P Ā_i − W_i C̄_j) + 2 α P``, for the blocks
``(i, i)`` and, when the ``C_i`` differ, the pair sums ``(i, j)``, ``i < j``:

* ``method = "decay"``: ``P ≻ 0``, ``Φ_ii ≺ 0``, ``Φ_ij + Φ_ji ≺ 0``; minimise
  ``κ + cond_weight · s`` with ``‖W_i‖² ≤ κ``, ``I ≼ P ≼ s I`` (as
  :mod:`tsfault.design.observer_gains`), in the rescaled coordinates below.
* ``method = "robust"``: the bounded-real LMI ``[[Φ_ii + C_fᵀ C_f, P N̄], [∗, −γ² I]] ≺ 0``
  (pairs summed); minimise ``γ² + cond_weight · s``: ``‖C_f e‖₂ ≤ γ ‖w‖₂`` with decay ``α``.
  This block is not homogeneous in ``P``, so ``margin I ≼ P ≼ s I`` (``P ≽ I`` would cut the
  optimum: on Example 1 it gave γ 3 to 5 times too large).
  ``C_f`` and ``N̄`` are arguments (default ``[0, I]`` and ``[0; I]``); the PI observer passes
  ``C_f = [0, H]`` (the fault error) and ``N̄ = [0; N_ξ]``
  (:func:`~tsfault.design.pi_model.exo_disturbance`).
* ``max_rate = r`` (either method) adds the pole disk ``[[−r P, P M_ij], [∗, −r P]] ≺ 0``
  (``M_ij = Ā_i − L_i C̄_j``, pairs summed), same ``P``: every eigenvalue of every blended
  error matrix in ``|s| ≤ r``. Without it the robust optimum lies at unbounded gains.

Every strict ``≺ 0`` is ``≼ −margin I`` in the solver's coordinates. Rescaling before solving
(:func:`_solve_scaled`): first the units-free balancing of ``(Ā_i, C̄_i)``
(:func:`tsfault.model.scaling.balance`: states ``D_x``, outputs ``D_y``; the same solver input
in any units of the plant's states, inputs and outputs, so the same gains once mapped back),
then time by ``ω₀``, each state by ``ω₀`` to the power of its distance
from the outputs (:func:`scaling`), then the congruence ``T₂`` that makes the Lyapunov matrix
of a Kalman-type observer of the mean model the identity (:func:`nominal_transform`); exact, so
``γ`` and ``α`` keep their meaning, but Clarabel's answers become reliable on the robot (in raw
units it reports false infeasibility or ``optimal_inaccurate``). Only the status ``"optimal"``
is accepted: any other status is refused; the solve is retried at the time scales
:data:`TIME_SCALES` and then, with ``backoff = k``, at ``α/2``, …, ``α/2^k``; the result's
message says what was refused and which α was certified. The gains ``L_i = P⁻¹ W_i`` are
mapped back and every block is rebuilt and checked in numpy in the original coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsfault.design.lmi import SOLVER, check_alpha, scaled_max_eig, solve, sym
from tsfault.errors import DesignError, InvalidValueError, ShapeError
from tsfault.model.scaling import balance

__all__ = ["PIDesignResult", "check_pi_blocks", "design_pi_gains", "scaling"]


def scaling(Ab: np.ndarray, Cb: np.ndarray, omega0: float) -> np.ndarray:
    """Diagonal state scaling ``D``: state ``k`` gets ``ω₀^d_k`` with ``d_k`` its distance from
    the outputs in the graph of ``Σ |Ā_i|`` (0 for a state some output sees, 1 for a state that
    drives such a state, …); with time scaled by ``ω₀`` a chain of integrators observed at its
    end then has O(1) entries and O(1) gains."""
    N = Ab.shape[1]
    G = np.sum(np.abs(Ab), axis=0) > 0
    seen = np.sum(np.abs(Cb), axis=(0, 1)) > 0
    level = np.full(N, -1)
    level[seen] = 0
    d = 0
    while np.any(level < 0) and d < N:
        front = level == d
        if not front.any():
            break
        drives = np.any(G[front, :], axis=0) & (level < 0)
        level[drives] = d + 1
        d += 1
    level[level < 0] = d
    return omega0 ** level.astype(float)


@dataclass(frozen=True, eq=False)
class PIDesignResult:
    """Certified PI observer gains ``L_i`` (L, N, p), re-checked in numpy.

    ``P`` (N, N) the common Lyapunov matrix (original coordinates); ``alpha`` the certified
    decay rate (after any back-off from ``requested_alpha``); ``gamma`` the robust design's
    bound (its blocks re-checked at this ``γ``; ``None`` for ``"decay"``); ``max_rate`` the
    pole disk; ``block_max_eig`` (L, L) largest eigenvalues of the rebuilt blocks, the larger
    of the decay/robust and the disk block per entry (all < 0; NaN for pairs not required);
    ``closed_loop_eigs`` (L, L, N) eigenvalues of ``Ā_i − L_i C̄_j``; ``refused`` the
    ``(α, reason)`` of the solves refused first; ``scale`` the diagonal state scaling and
    ``omega0`` the time scale of the solve that was certified.
    """

    status: str
    method: str
    gains: np.ndarray
    P: np.ndarray
    alpha: float
    requested_alpha: float
    gamma: float | None
    max_rate: float | None
    block_max_eig: np.ndarray
    P_min_eig: float
    P_cond: float
    closed_loop_eigs: np.ndarray
    gain_norms: np.ndarray
    refused: tuple[tuple[float, str], ...]
    scale: np.ndarray
    omega0: float
    solver: str
    solver_status: str
    message: str

    @property
    def max_real_part(self) -> float:
        return float(np.max(self.closed_loop_eigs.real))


def _pairs(Cb: np.ndarray) -> list[tuple[int, int]]:
    L = Cb.shape[0]
    same = all(np.array_equal(Cb[0], Cb[i]) for i in range(L))
    return [(i, i) for i in range(L)] + (
        [] if same else [(i, j) for i in range(L) for j in range(i + 1, L)]
    )


def check_pi_blocks(P, Ab, Cb, K, alpha, *, Nb=None, Cf=None, gamma=None, rate=None):
    """Largest eigenvalues (L, L) of the rebuilt blocks in numpy, each after its unit-diagonal
    congruence (:func:`~tsfault.design.lmi.scaled_max_eig`: the same sign): ``Φ_ii`` (or the robust
    ``[[Φ_ii + C_fᵀC_f, P N̄], [∗, −γ² I]]``) on the diagonal, the pair sums off it (NaN where a
    pair is not required); with ``rate`` also the pole-disk blocks
    ``[[−r P, P M], [∗, −r P]]`` (the larger of the two per entry)."""
    L = Ab.shape[0]
    Ps = 0.5 * (P + P.T)
    out = np.full((L, L), np.nan)
    for i, j in _pairs(Cb):
        k = 1.0 if i == j else 2.0
        X = Ps @ (Ab[i] - K[i] @ Cb[j])
        if i != j:
            X = X + Ps @ (Ab[j] - K[j] @ Cb[i])
        blk = X + X.T + 2.0 * k * alpha * Ps
        if gamma is not None:
            PN = Ps @ Nb
            blk = np.block(
                [[blk + k * Cf.T @ Cf, k * PN], [k * PN.T, -k * gamma**2 * np.eye(Nb.shape[1])]]
            )
        ev = scaled_max_eig(blk)  # the sign of λ_max, units-free (lmi.scaled_max_eig)
        if rate is not None:
            disk = np.block([[-k * rate * Ps, X], [X.T, -k * rate * Ps]])
            ev = max(ev, scaled_max_eig(disk))
        out[i, j] = out[j, i] = ev
    return out


def _solve(Abs, Cbs, alpha_s, rate_s, method, margin, cond_weight, Nbs, Cfs, name):
    """One Clarabel solve in scaled coordinates: ``(P_s, K_s, γ² or None, status)``."""
    import cvxpy as cp

    L, p, N = Cbs.shape
    P = cp.Variable((N, N), symmetric=True)
    W = [cp.Variable((N, p)) for _ in range(L)]
    s_max = cp.Variable(nonneg=True)
    eye = np.eye(N)
    g2 = cp.Variable(nonneg=True) if method == "robust" else None
    # P ≽ I fixes the scale of the homogeneous decay LMIs; the bounded-real block is not
    # homogeneous in P (C_fᵀ C_f), so there P ≽ margin I only (P ≽ I would cut the optimum).
    lo = 1.0 if g2 is None else margin
    cons = [sym(P) - lo * eye >> 0, s_max * eye - sym(P) >> 0]
    for i, j in _pairs(Cbs):
        k = 1.0 if i == j else 2.0
        X = P @ Abs[i] - W[i] @ Cbs[j]
        if i != j:
            X = X + P @ Abs[j] - W[j] @ Cbs[i]
        phi = X + X.T + 2.0 * k * alpha_s * P
        if rate_s is not None:
            disk = cp.bmat([[-k * rate_s * P, X], [X.T, -k * rate_s * P]])
            cons.append(-sym(disk) - margin * np.eye(2 * N) >> 0)
        if g2 is None:
            cons.append(-sym(phi) - margin * eye >> 0)
            continue
        q = Nbs.shape[1]
        PN = P @ Nbs
        blk = cp.bmat([[phi + k * Cfs.T @ Cfs, k * PN], [k * PN.T, -k * g2 * np.eye(q)]])
        cons.append(-sym(blk) - margin * np.eye(N + q) >> 0)
    # κ bounds ‖W_i‖² (the decay design's objective). The robust design does not minimise it,
    # but keeps the constraint: without it Clarabel ends 'optimal_inaccurate' far more often
    # (12 of 30 robot designs against 3 of 30, docs/methods/pi.md).
    kappa = cp.Variable(nonneg=True)
    for i in range(L):
        cons.append(sym(cp.bmat([[kappa * np.eye(p), W[i].T], [W[i], eye]])) >> 0)
    main = kappa if g2 is None else g2
    problem = cp.Problem(cp.Minimize(main + cond_weight * s_max), cons)
    status = solve(problem, name)
    Pn = 0.5 * (P.value + P.value.T)
    K = np.stack([np.linalg.solve(Pn, Wi.value) for Wi in W])
    return Pn, K, (None if g2 is None else float(g2.value)), status


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} is {value!r}; expected a number > 0") from None
    if not (math.isfinite(v) and v > 0):
        raise InvalidValueError(f"{name} is {value!r}; expected a finite number > 0")
    return v


#: Time scales ``ω₀ = c · α`` (c in this order) tried before α is backed off: the rescaling
#: is only a numerical device, but Clarabel's accuracy depends on it.
TIME_SCALES = (3.0, 1.0, 6.0)


@dataclass(frozen=True)
class _Spec:
    """The settings of one design (original coordinates)."""

    method: str
    margin: float
    cond_weight: float
    rate: float | None
    Nb: np.ndarray
    Cf: np.ndarray
    name: str


def design_pi_gains(
    Ab,
    Cb,
    *,
    method: str = "robust",
    alpha: float = 1.0,
    margin: float = 1e-3,
    cond_weight: float = 1e-3,
    max_rate: float | None = None,
    backoff: int = 0,
    n_plant: int | None = None,
    Nb=None,
    Cf=None,
    omega0: float | None = None,
    name: str = "PI observer",
) -> PIDesignResult:
    """Gains ``L_i`` (L, N, p) of the PI observer for ``Ā_i`` (L, N, N), ``C̄_i`` (L, p, N).

    ``n_plant`` is ``n`` (the first ``n`` states are the plant's, the rest ``ξ``: the
    default ``C_f = [0, I]``, ``N̄ = [0; I]`` of the robust design); ``Nb`` (N, k) and ``Cf``
    (k', N) replace them. ``max_rate`` puts every eigenvalue of every ``Ā_i − L_i C̄_j`` in
    the disk ``|s| ≤ max_rate`` (same ``P``): the bandwidth cap that keeps noise out.
    ``omega0`` fixes the time scale of the rescaling (default: the :data:`TIME_SCALES` times
    α in turn). ``backoff``: how many times α may be halved after refused solves.
    Raises DesignError naming what failed (every refused solve and its status).
    """
    Ab = np.asarray(Ab, float)
    Cb = np.asarray(Cb, float)
    if Ab.ndim != 3 or Ab.shape[1] != Ab.shape[2] or Cb.shape[::2] != Ab.shape[:2]:
        raise ShapeError(
            f"Ā has shape {Ab.shape} and C̄ {Cb.shape}; expected (L, N, N) and (L, p, N)"
        )
    if method not in ("decay", "robust"):
        raise InvalidValueError(f"method = {method!r}; expected 'decay' or 'robust'")
    alpha0 = check_alpha(alpha)
    N = Ab.shape[1]
    n = N if n_plant is None else int(n_plant)
    I0 = np.vstack([np.zeros((n, N - n)), np.eye(N - n)])
    Nb = I0 if Nb is None else np.asarray(Nb, float)
    Cf = I0.T if Cf is None else np.asarray(Cf, float)
    if Nb.shape[0] != N or Cf.shape[1] != N:
        raise ShapeError(f"N̄ has shape {Nb.shape} and C_f {Cf.shape}; expected ({N}, k), (k, {N})")
    spec = _Spec(
        method,
        _positive("margin", margin),
        _positive("cond_weight", cond_weight),
        None if max_rate is None else _positive("max_rate", max_rate),
        Nb,
        Cf,
        name,
    )
    if spec.rate is not None and spec.rate <= alpha0:
        raise InvalidValueError(
            f"max_rate = {spec.rate:g} must exceed alpha = {alpha0:g} (poles in the disk "
            "|s| <= max_rate with real part <= -alpha)"
        )
    refused: list[tuple[float, str]] = []
    a = alpha0
    for attempt in range(int(backoff) + 1):
        scales = TIME_SCALES if omega0 is None else (None,)
        for c in scales:
            w0 = max(1.0, c * a) if c is not None else _positive("omega0", omega0)
            try:
                P, K, gamma, status = _solve_scaled(Ab, Cb, a, w0, spec)
                return _certify(P, K, Ab, Cb, a, alpha0, gamma, spec, refused, w0, status)
            except DesignError as exc:
                refused.append((a, f"time scale {w0:g} 1/s: {exc}"))
        if attempt == int(backoff):
            tried = "; ".join(f"alpha = {x:g}, {why}" for x, why in refused)
            raise DesignError(
                f"{name}: no PI observer gains ({method} design): {tried}. Lower alpha or "
                "margin, raise max_rate, or allow backoff"
            )
        a = a / 2.0
    raise AssertionError("unreachable")  # pragma: no cover


def nominal_transform(Abs, Cbs, alpha_s: float) -> np.ndarray:
    """``T`` with ``Tᵀ X T = I`` for the Lyapunov matrix ``X = Π⁻¹`` of the Kalman-type
    observer of the mean model (``Π`` from the Riccati equation of ``(Ā₀ + α I, C̄₀)`` with unit
    weights): in ``x̄ = T x̄_t`` a common ``P`` near ``I`` exists for rules near the mean, which
    keeps the SDP well conditioned. Identity if the Riccati solve fails."""
    from scipy.linalg import solve_continuous_are

    N = Abs.shape[1]
    A0 = Abs.mean(axis=0) + alpha_s * np.eye(N)
    C0 = Cbs.mean(axis=0)
    try:
        Pi = solve_continuous_are(A0.T, C0.T, np.eye(N), np.eye(C0.shape[0]))
        X = np.linalg.inv(0.5 * (Pi + Pi.T))
        U = np.linalg.cholesky(0.5 * (X + X.T)).T  # X = Uᵀ U
        T = np.linalg.inv(U)
    except (np.linalg.LinAlgError, ValueError):
        return np.eye(N)
    return T if np.all(np.isfinite(T)) else np.eye(N)


def _solve_scaled(Ab, Cb, a: float, w0: float, spec: _Spec):
    """Rescale, solve, map back: ``(P, L_i, γ or None, status)``.

    ``x̄ = T x̄_s``, ``t = t_s / ω₀``, ``y = D_y y_s`` with ``T = diag(D_x D) T₂`` (the balancing
    ``D_x``, ``D_y``, then :func:`scaling` and :func:`nominal_transform`):
    ``Ā_s = T⁻¹ Ā T / ω₀``, ``C̄_s = D_y⁻¹ C̄ T``, ``α_s = α / ω₀``,
    ``N̄_s = T⁻¹ N̄ / √ω₀``, ``C_f,s = C_f T / √ω₀`` (the same γ, the performance channels
    then normalised to unit norm); back: ``P = T⁻ᵀ P_s T⁻¹``, ``L = ω₀ T L_s``."""
    bal = balance(Ab, None, Cb)  # units first: x̄ = D_x x̄_b, y = D_y y_b
    D = scaling(bal.A(Ab), bal.C(Cb), w0)
    Abs = bal.A(Ab) * (D[None, None, :] / D[None, :, None]) / w0
    Cbs = bal.C(Cb) * D[None, None, :]
    T2 = nominal_transform(Abs, Cbs, a / w0)
    Abs = np.einsum("ab,lbc,cd->lad", np.linalg.inv(T2), Abs, T2)
    Cbs = Cbs @ T2
    T = np.diag(bal.x * D) @ T2
    Ti = np.linalg.inv(T)
    Nbs = Ti @ spec.Nb / math.sqrt(w0)
    Cfs = spec.Cf @ T / math.sqrt(w0)
    cn, nn = float(np.linalg.norm(Cfs, 2)), float(np.linalg.norm(Nbs, 2))
    Nbs, Cfs = Nbs / nn, Cfs / cn  # unit performance channels: γ = cn · nn · γ_s
    rate_s = None if spec.rate is None else spec.rate / w0
    Ps, Ks, g2, status = _solve(Abs, Cbs, a / w0, rate_s, spec.method, spec.margin,
                                spec.cond_weight, Nbs, Cfs,
                                f"{spec.name} at alpha = {a:g}")  # fmt: skip
    P = Ti.T @ Ps @ Ti
    P = 0.5 * (P + P.T)
    K = w0 * np.einsum("ab,lbc->lac", T, Ks) / bal.y[None, None, :]
    if g2 is None:
        return P, K, None, status
    # the scaled LMI holds for (P_s, γ_s) iff the unnormalised one holds for (cn² P_s, γ)
    return cn**2 * P, K, cn * nn * math.sqrt(g2), status


def state_scaling(Ab, Cb, w0: float) -> np.ndarray:
    """The diagonal part ``D_x D`` of the solve's state change (:func:`_solve_scaled`)."""
    bal = balance(Ab, None, Cb)
    return bal.x * scaling(bal.A(Ab), bal.C(Cb), w0)


def _frozen(arr) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def _certify(P, K, Ab, Cb, a, alpha0, gamma, spec: _Spec, refused, w0, status):
    """The numpy re-check in the original coordinates, and the report."""
    L, name = Ab.shape[0], spec.name
    gam = None if gamma is None else gamma * (1.0 + 1e-9)
    blocks = check_pi_blocks(P, Ab, Cb, K, a, Nb=spec.Nb, Cf=spec.Cf, gamma=gam, rate=spec.rate)
    p_min = -scaled_max_eig(-P)
    worst = float(np.nanmax(blocks))
    if not (np.all(np.isfinite(K)) and worst < 0.0 and p_min > 0.0):
        raise DesignError(
            f"{name}: {SOLVER} reported 'optimal' at alpha = {a:g} but the numpy re-check in "
            f"the original coordinates failed: largest block eigenvalue {worst:.3e}, "
            f"λ_min(P) = {p_min:.3e}; expected every block < 0 and P > 0"
        )
    eigs = np.zeros((L, L, Ab.shape[1]), complex)
    for i in range(L):
        for j in range(L):
            eigs[i, j] = np.linalg.eigvals(Ab[i] - K[i] @ Cb[j])
    norms = np.array([np.linalg.norm(K[i], 2) for i in range(L)])
    back = "" if a == alpha0 else f"; alpha backed off from {alpha0:g}"
    if refused:
        back += f"; {len(refused)} solve(s) refused first (last: {refused[-1][1]})"
    msg = (
        f"{name}: {spec.method} design certified, decay rate alpha = {a:g}"
        + ("" if gamma is None else f", gamma = {gamma:.4g}")
        + ("" if spec.rate is None else f", poles in |s| <= {spec.rate:g}")
        + f" (common P, {L} rule(s), largest block eigenvalue {worst:.3e}); max ||L_i|| = "
        f"{float(np.max(norms)):.4g}; max Re eig(Ā_i - L_i C̄_j) = {float(np.max(eigs.real)):.4g}"
        + back
    )
    return PIDesignResult(
        status="certified",
        method=spec.method,
        gains=_frozen(K),
        P=_frozen(P),
        alpha=a,
        requested_alpha=alpha0,
        gamma=gamma,
        max_rate=spec.rate,
        block_max_eig=_frozen(blocks),
        P_min_eig=p_min,
        P_cond=float(np.linalg.cond(P)),
        closed_loop_eigs=_frozen(eigs),
        gain_norms=_frozen(norms),
        refused=tuple(refused),
        scale=_frozen(state_scaling(Ab, Cb, w0)),
        omega0=w0,
        solver=SOLVER,
        solver_status=status,
        message=msg,
    )
