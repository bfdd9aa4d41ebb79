"""Tuning of the augmented extended Kalman filter (:mod:`tsfault.estimators.ekf`).

Nothing here is an LMI: the numbers are the fault model's matrices, the noise intensities read
from a scenario, the stationary Kalman–Bucy covariance of the linearisation at a reference
point (the default ``P(0)``), the fault-bandwidth rule for ``Q_f`` and a PBH observability
check of the augmented linearisations. Everything is plain numpy / scipy (no cvxpy).

Augmented state ``z = [x; ξ]`` with the fault ``f = H ξ``, ``ξ' = S ξ + G w_f``:

* ``random-walk``: ``ξ = f`` (m), ``S = 0``, ``G = I``;
* ``integrated-random-walk``: ``ξ = [f; f']`` (2m), ``S = [[0, I], [0, 0]]``, ``G = [0; I]``;
* ``harmonic`` of ``ω``: ``ξ = [f; f']``, ``S = [[0, I], [−ω² I, 0]]``, ``G = [0; I]``
  (the chain with noise on its last state only, the method brief's pitfalls).

The linearisation of the plant ``x' = f(x, u + f)``, ``y = h(x)`` at ``(x, v)`` augments to
``F = [[∂f/∂x, ∂f/∂v H], [0, S]]``, ``C̄ = [∂h/∂x, 0]``. The default ``P(0)`` and the fault
bandwidth use the linearisation at the reference point :func:`reference_point` (the origin
when it lies in the declared region). Every test and every rule runs on the balanced system
(:mod:`tsfault.model.scaling`), so the defaults do not depend on the units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsfault.design.lmi import undetectable_modes
from tsfault.errors import DesignError, InvalidValueError, ShapeError
from tsfault.model.scaling import Scaling, balance, relative_rank

FAULT_MODELS = ("random-walk", "integrated-random-walk", "harmonic")

#: Default fault bandwidth ω_f of the Q_f rule, rad/s (docs/methods/ekf.md).
DEFAULT_FAULT_BANDWIDTH = 20.0
#: Output-noise intensity that stands in for R on every output when the scenario has neither
#: measurement nor process noise (the filter is then invariant to the common scale of Q and R,
#: so only the ratio q_f / R, fixed by the bandwidth rule, matters).
R_NOISE_FREE = 1e-6
#: Error gain at ω_f that defines the fault bandwidth: σ_max(I − T(jω_f)) = 1/√2 (−3 dB).
BANDWIDTH_GAIN = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class FaultModel:
    """The fault exo-model ``ξ' = S ξ + G w_f``, ``f = H ξ`` for ``m`` fault channels."""

    kind: str
    m: int
    omega: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_MODELS:
            raise InvalidValueError(
                f"fault_model = {self.kind!r}; expected one of {', '.join(FAULT_MODELS)}"
            )
        om = float(self.omega)
        if self.kind == "harmonic" and not (math.isfinite(om) and om > 0):
            raise InvalidValueError(
                f"fault_model = 'harmonic' needs omega > 0 (rad/s); got omega = {self.omega!r}"
            )
        object.__setattr__(self, "omega", om)

    @property
    def order(self) -> int:
        """States per fault channel: 1 (random walk) or 2 (the chains)."""
        return 1 if self.kind == "random-walk" else 2

    @property
    def size(self) -> int:
        return self.order * self.m

    def S(self) -> np.ndarray:
        m, k = self.m, self.size
        S = np.zeros((k, k))
        if self.order == 2:
            S[:m, m:] = np.eye(m)
            if self.kind == "harmonic":
                S[m:, :m] = -(self.omega**2) * np.eye(m)
        return S

    def G(self) -> np.ndarray:
        """Noise input (size, m): the last state of each channel's chain."""
        G = np.zeros((self.size, self.m))
        G[self.size - self.m :, :] = np.eye(self.m)
        return G

    def H(self) -> np.ndarray:
        """Fault read-out (m, size): the first state of each chain."""
        H = np.zeros((self.m, self.size))
        H[:, : self.m] = np.eye(self.m)
        return H

    def describe(self) -> str:
        if self.kind == "random-walk":
            return "random walk f' = w_f"
        if self.kind == "integrated-random-walk":
            return "integrated random walk f'' = w_f (chain [f, f'])"
        return f"harmonic f'' = -ω² f + w_f, ω = {self.omega:g} rad/s (chain [f, f'])"


def augment(A, B, C, fm: FaultModel) -> tuple[np.ndarray, np.ndarray]:
    """``(F (N, N), C̄ (p, N))`` of the augmented linearisation ``(A, B, C)``."""
    n, k = A.shape[0], fm.size
    F = np.zeros((n + k, n + k))
    F[:n, :n] = A
    F[:n, n:] = B @ fm.H()
    F[n:, n:] = fm.S()
    Cb = np.hstack([C, np.zeros((C.shape[0], k))])
    return F, Cb


def reference_point(plant) -> np.ndarray:
    """The EKF's linearisation point ``x_ref`` (n,), with ``u = 0``: per state 0 if the
    declared bounds contain 0 (or there are none), else the middle of its bounds (the finite
    end of a half-infinite one). A plant with ``1/ω_r`` and ``ω_r ∈ [1, 2.2]`` is linearised
    at ``ω_r = 1.6``, not at the pole ``ω_r = 0``."""
    x = np.zeros(plant.n_states)
    for j, (lo, hi) in enumerate(plant.bounds or ()):
        if lo <= 0.0 <= hi:
            continue
        x[j] = 0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else (
            lo if math.isfinite(lo) else hi
        )
    return x


def _point_text(plant, x) -> str:
    if not np.any(x):
        return "the origin"
    vals = ", ".join(f"{n} = {v:g}" for n, v in zip(plant.state_names, x, strict=True))
    return f"the reference point ({vals}; u = 0)"


def reference_linearisation(plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(∂f/∂x, ∂f/∂v, ∂h/∂x)`` at :func:`reference_point`, ``v = 0``; DesignError if they
    are not finite there."""
    x = reference_point(plant)
    A, B, C = plant.jacobians(x, np.zeros(plant.n_inputs))
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        raise DesignError(
            f"the Jacobians of plant {plant.name!r} are not finite at {_point_text(plant, x)}, "
            "where the EKF's default P(0) and fault bandwidth are computed; give P0 and Q_f, "
            "or declare bounds that exclude the singular point"
        )
    return A, B, C


def observability(plant, model, fm: FaultModel) -> list[tuple[str, list | None]]:
    """PBH check of the augmented linearisations: at the plant's reference point and of every
    rule's local model ``(A_i, B_i, C_i)``; ``[(label, undetectable modes)]`` (modes with
    ``Re λ >= 0`` that ``C̄`` does not see), ``None`` for a linearisation that does not exist
    (its label says why)."""
    out: list[tuple[str, list | None]] = []
    lins = []
    try:
        point = _point_text(plant, reference_point(plant))
        lins.append((f"plant Jacobian at {point}", reference_linearisation(plant)))
    except DesignError as exc:
        out.append((str(exc), None))
    for i in range(model.n_rules):
        lins.append((f"rule {i + 1} local model", (model.A[i], model.B[i], model.C[i])))
    for label, (A, B, C) in lins:
        F, Cb = augment(A, B, C, fm)
        out.append((label, undetectable_modes(F, Cb, threshold=-1e-9)))
    return out


def _modes_text(bad) -> str:
    return ", ".join(f"{complex(lam):.4g}" for lam, *_ in bad)


def observability_reason(plant, model, fm: FaultModel) -> str | None:
    """``None`` if every augmented linearisation of :func:`observability` exists and is
    detectable."""
    for label, bad in observability(plant, model, fm):
        if bad is None:
            return label
        if bad:
            return (
                f"the state augmented with the fault ({fm.describe()}) is not observable from "
                f"the outputs: {label} has the unobservable mode(s) {_modes_text(bad)} "
                "(PBH rank test of [λI − F; C̄] on the balanced system)"
            )
    return None


# -- noise intensities ------------------------------------------------------------------------


#: The output sample period (s) of the continuous–discrete EKF when the scenario has no noise
#: whose sample time could say it: a typical data-acquisition rate.
DEFAULT_SAMPLE_TIME = 1e-3


def default_sample_time(scenario) -> float:
    """The continuous–discrete EKF's output sample period: the scenario's measurement-noise
    sample time, else its process-noise sample time, else :data:`DEFAULT_SAMPLE_TIME`."""
    for spec in (getattr(scenario, "measurement_noise", None),
                 getattr(scenario, "process_noise", None)):  # fmt: skip
        if spec is not None and spec.power > 0 and spec.channels:
            return float(spec.sample_time)
    return DEFAULT_SAMPLE_TIME


def noise_free(scenario) -> bool:
    """True without a scenario, or when it has neither process nor measurement noise."""
    if scenario is None:
        return True
    specs = (scenario.process_noise, scenario.measurement_noise)
    return all(s is None or s.power == 0 or not s.channels for s in specs)


def _spec_diag(spec, width: int) -> np.ndarray:
    """Intensity (PSD) per channel of a NoiseSpec: its power on its channels, else 0."""
    d = np.zeros(width)
    if spec is not None and spec.power > 0:
        d[list(spec.channels)] = spec.channel_powers
    return d


def scenario_noise(plant, scenario) -> tuple[np.ndarray, np.ndarray, str]:
    """``(Q_x (n, n), R (p, p), how)`` from the scenario's noise (docs/methods/ekf.md).

    ``Q_x = diag(power)`` on the process-noise channels: band-limited white noise whose held
    samples have variance ``power / T_s`` has the intensity (two-sided PSD, autocorrelation
    integral) ``(power / T_s) · T_s = power``. ``R`` likewise from the measurement noise; an
    output without measurement noise (exact) gets the regulariser
    ``R_jj = (C Q_x Cᵀ)_jj · T_s²`` (the output channel's filter bandwidth ``1/T_s``, the
    bandwidth up to which the held noise is white), with ``C = ∂h/∂x`` at the reference
    point. Without process noise, R is set in balanced output units ``ỹ = D_y⁻¹ y``
    (:mod:`tsfault.model.scaling`): an exact output gets ``R̃_jj = R_NOISE_FREE`` times the
    smallest balanced measurement-noise intensity (``R_NOISE_FREE`` alone with no noise at
    all), so that the outputs weigh the same in any units.
    """
    n, p = plant.n_states, plant.n_outputs
    pn = None if scenario is None else scenario.process_noise
    mn = None if scenario is None else scenario.measurement_noise
    qd = _spec_diag(pn, n)
    rd = _spec_diag(mn, p)
    exact = rd == 0
    how = [
        f"Q_x = diag(process-noise powers {pn.channel_powers} on channels {pn.channels})"
        if pn is not None and pn.power > 0
        else "Q_x = 0 (no process noise)"
    ]
    if mn is not None and mn.power > 0:
        how.append(f"R = measurement-noise powers {mn.channel_powers} on outputs {mn.channels}")
    if exact.any():
        if qd.any():
            assert pn is not None  # qd is non-zero only for a given process noise
            _, _, C = reference_linearisation(plant)
            cq = np.einsum("jb,b,jb->j", C, qd, C)
            fill = cq[cq > 0].min() if (cq > 0).any() else qd[qd > 0].min()
            reg = np.where(cq > 0, cq, fill) * pn.sample_time**2
            how.append(
                f"exact outputs {tuple(int(j) for j in np.flatnonzero(exact))}: regulariser "
                f"R_jj = (C Q_x Cᵀ)_jj T_s² with T_s = {pn.sample_time:g} s"
            )
        else:
            dy = balance(*reference_linearisation(plant)).y
            noisy = rd[~exact] / dy[~exact] ** 2
            base = R_NOISE_FREE * (noisy.min() if noisy.size else 1.0)
            reg = base * dy**2
            how.append(
                f"exact outputs {tuple(int(j) for j in np.flatnonzero(exact))}: regulariser "
                f"R̃_jj = {base:.3g} in balanced output units (R_jj = {base:.3g} D_y,j²)"
            )
        rd = np.where(exact, reg, rd)
    return np.diag(qd), np.diag(rd), "; ".join(how)


# -- the stationary filter at the reference point and the fault-bandwidth rule -------------


#: Relative residual a stationary covariance must meet, on the balanced Riccati equation.
CARE_RESIDUAL_TOL = 1e-5


def stationary_covariance(F, Cb, Q, R, alpha: float = 0.0) -> np.ndarray:
    """Stabilising solution ``P`` of ``(F + αI) P + P (F + αI)ᵀ + Q − P C̄ᵀ R⁻¹ C̄ P = 0``.

    Solved on the balanced states ``z = D z̃`` (``F̃ = D⁻¹ F D``, ``C̄̃ = C̄ D``,
    ``Q̃ = D⁻¹ Q D⁻¹``, :func:`tsfault.model.scaling.balance`), ``P = D P̃ D``. The residual
    check is relative to the size of the equation's terms at the solution:
    ``‖res‖ <= CARE_RESIDUAL_TOL (2‖F̃ P̃‖ + ‖Q̃‖ + ‖P̃ C̄̃ᵀ R⁻¹ C̄̃ P̃‖)`` (Frobenius norms),
    so a covariance of 1e-20 with a residual of 1e-30 passes, in any units."""
    from scipy.linalg import solve_continuous_are

    N = F.shape[0]
    sc = balance(F, None, Cb)
    Fa = sc.A(F) + alpha * np.eye(N)
    # the common scale of Q and R (free: P scales with it) to R's size, where scipy is accurate
    w = float(np.max(np.abs(np.diag(R)))) if np.size(R) else 1.0
    w = w if w > 0 and math.isfinite(w) else 1.0
    Ct, Qt, R = sc.C(Cb) * sc.y[:, None], sc.state_weight(Q) / w, np.asarray(R, float) / w
    try:
        P = solve_continuous_are(Fa.T, Ct.T, Qt, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the stationary Kalman–Bucy covariance does not exist ({exc}); give P0, or a Q_x "
            "that excites every unstable mode"
        ) from None
    P = 0.5 * (P + P.T)
    FP, PCRCP = Fa @ P, P @ Ct.T @ np.linalg.solve(R, Ct @ P)
    res = float(np.linalg.norm(FP + FP.T + Qt - PCRCP))
    size = 2.0 * np.linalg.norm(FP) + np.linalg.norm(Qt) + np.linalg.norm(PCRCP)
    if not np.all(np.isfinite(P)) or res > CARE_RESIDUAL_TOL * size:
        raise DesignError(
            "the stationary covariance failed the residual check (‖residual‖ = "
            f"{res:.3g}, {res / size if size > 0 else math.inf:.3g} relative to the "
            f"equation's terms, > {CARE_RESIDUAL_TOL:g}); give P0"
        )
    return sc.state_matrix(P) * w


def closed_loop(F, Cb, P, R) -> np.ndarray:
    """``F − P C̄ᵀ R⁻¹ C̄`` (the filter's error dynamics)."""
    return F - P @ Cb.T @ np.linalg.solve(R, Cb)


def error_gain(F, Cb, P, R, n: int, B: np.ndarray, fm: FaultModel, omega: float) -> float:
    """``σ_max(I − T(jω))``, ``T`` the transfer from a true fault to ``f̂`` of the linear
    stationary filter (error coordinates ``[x − x̂; ξ̂]``)."""
    Acl = closed_loop(F, Cb, P, R)
    N = F.shape[0]
    M = Acl.copy()
    M[:n, n:] *= -1.0  # ξ̂ -> −ξ̂: [[A − K_x C, −B H], [K_ξ C, S]]
    M[n:, :n] *= -1.0
    Bin = np.vstack([B, np.zeros((N - n, B.shape[1]))])
    Hout = np.hstack([np.zeros((fm.m, n)), fm.H()])
    T = Hout @ np.linalg.solve(1j * omega * np.eye(N) - M, Bin)
    return float(np.linalg.svd(np.eye(fm.m) - T, compute_uv=False)[0])


def fault_noise_shape(B: np.ndarray, sc: Scaling) -> np.ndarray:
    """``D_u (B̃ᵀ B̃)⁻¹ D_u`` (m, m) with the balanced ``B̃ = D_x⁻¹ B D_u``: a fault whose
    effect on the balanced ``x̃'`` is isotropic (the same in any units of x and u)."""
    Bt = sc.B(B)
    BtB = Bt.T @ Bt
    if relative_rank(Bt) < B.shape[1]:
        raise DesignError(
            f"∂f/∂u at the reference point has rank {relative_rank(Bt)} < {B.shape[1]} inputs "
            "(balanced): the Q_f rule needs every fault channel to act; give Q_f"
        )
    S = np.linalg.inv(BtB) * np.outer(sc.u, sc.u)
    return 0.5 * (S + S.T)


#: Decades the Q_f rule searches on either side of its reference intensity.
BANDWIDTH_DECADES = 40


def bandwidth_rule(plant, fm: FaultModel, Qx, R, omega_f: float, alpha: float = 0.0):
    """``Q_f = q ρ D_u (B̃ᵀ B̃)⁻¹ D_u`` (:func:`fault_noise_shape`, ``ρ`` the mean balanced
    output-noise intensity ``R̃_jj = R_jj / D_y,j²``) with the dimensionless ``q`` that puts
    the fault bandwidth at ``ω_f``: ``σ_max(I − T(jω_f)) = 1/√2`` for the stationary filter of
    the reference linearisation (bracket by decades from ``q = 1``, then bisection on log q).
    Returns ``(Q_f, q, achieved gain)``."""
    if not (math.isfinite(omega_f) and omega_f > 0):
        raise InvalidValueError(f"fault_bandwidth = {omega_f!r}; expected > 0 (rad/s)")
    A, B, C = reference_linearisation(plant)
    F, Cb = augment(A, B, C, fm)
    sc = balance(A, B, C)
    shape = fault_noise_shape(B, sc) * float(np.mean(np.diag(R) / sc.y**2))
    G = fm.G()
    n = A.shape[0]

    def gain(logq: float) -> float:
        Q = full_q(Qx, G @ (10.0**logq * shape) @ G.T)
        try:
            P = stationary_covariance(F, Cb, Q, R, alpha)
        except DesignError as exc:
            raise DesignError(
                f"the Q_f rule for a fault bandwidth of {omega_f:g} rad/s failed at "
                f"q = {10.0**logq:.3g}: {exc}; lower fault_bandwidth or give Q_f"
            ) from None
        return error_gain(F, Cb, P, R, n, B, fm, omega_f)

    step = 1.0 if gain(0.0) > BANDWIDTH_GAIN else -1.0
    lo = hi = 0.0
    while (gain(hi) > BANDWIDTH_GAIN) == (step > 0):
        lo, hi = hi, hi + step
        if abs(hi) > BANDWIDTH_DECADES:
            raise DesignError(
                f"no Q_f within 1e±{BANDWIDTH_DECADES} of the reference intensity puts the "
                f"fault bandwidth at {omega_f:g} rad/s; give Q_f"
            )
    lo, hi = min(lo, hi), max(lo, hi)  # gain(lo) > target >= gain(hi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if gain(mid) > BANDWIDTH_GAIN:
            lo = mid
        else:
            hi = mid
    q = 10.0**hi
    return q * shape, q, gain(hi)


def full_q(Qx, Qxi) -> np.ndarray:
    """``blkdiag(Q_x, Q_ξ)``."""
    n, k = Qx.shape[0], Qxi.shape[0]
    Q = np.zeros((n + k, n + k))
    Q[:n, :n] = Qx
    Q[n:, n:] = Qxi
    return Q


def psd_matrix(name: str, value, size: int, *, definite: bool) -> np.ndarray:
    """A symmetric (semi)definite (size, size) matrix from a matrix or a diagonal vector."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.ndim == 1:
        if arr.shape != (size,):
            raise ShapeError(
                f"{name} has shape {arr.shape}; expected ({size}, {size}) or ({size},)"
            )
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise ShapeError(f"{name} has shape {arr.shape}; expected ({size}, {size}) or ({size},)")
    if not np.all(np.isfinite(arr)):
        raise InvalidValueError(f"{name} has non-finite entries")
    if np.abs(arr - arr.T).max() > 1e-12 * max(1.0, np.abs(arr).max()):
        raise InvalidValueError(f"{name} is not symmetric")
    lam = np.linalg.eigvalsh(arr) if size else np.zeros(0)
    tol = 1e-12 * max(1.0, float(np.abs(arr).max()))
    if size and (lam.min() <= 0 if definite else lam.min() < -tol):
        want = "positive definite" if definite else "positive semidefinite"
        raise InvalidValueError(f"{name} is not {want} (smallest eigenvalue {lam.min():.3g})")
    return np.ascontiguousarray(0.5 * (arr + arr.T))


# -- the whole tuning and its certificate ------------------------------------------------------


@dataclass(frozen=True, eq=False)
class EKFTuning:
    """What :func:`tune` chose and why: the design ``result`` of the EKF."""

    Q_x: np.ndarray
    Q_f: np.ndarray
    R: np.ndarray
    P0: np.ndarray
    alpha: float
    fault: FaultModel
    how: tuple[str, ...]

    def params(self) -> dict[str, Any]:
        return {"Q_x": self.Q_x, "Q_f": self.Q_f, "R": self.R, "P0": self.P0, "alpha": self.alpha}


def bounds_prior(plant) -> np.ndarray:
    """``diag((hi − lo)² / 12)`` (n, n): the covariance of a state known only to lie in its
    declared bounds (uniform on the box); 0 for a state without two finite bounds."""
    var = np.zeros(plant.n_states)
    for j, (lo, hi) in enumerate(plant.bounds or ()):
        if math.isfinite(lo) and math.isfinite(hi):
            var[j] = (hi - lo) ** 2 / 12.0
    return np.diag(var)


def _anchor_to_bounds(plant, Qf, R):
    """No noise: ``(γ Q_f, γ R, note)`` with the common scale ``γ`` (free without noise) set so
    that the smallest ``R_jj / (C Σ Cᵀ)_jj`` is :data:`R_NOISE_FREE`, ``Σ`` the bounds' prior
    (:func:`bounds_prior`), ``C = ∂h/∂x`` at the reference point: the exact outputs are then
    trusted 1e6 times more than the prior in the plant's own units, so the prior and the
    stationary covariance add up the same way in any units. Unchanged (note ``None``) if no
    output spreads over the bounds."""
    _, _, C = reference_linearisation(plant)
    spread = np.einsum("jb,bc,jc->j", C, bounds_prior(plant), C)
    r = np.diag(R)
    ok = spread > 0
    if not ok.any():
        return Qf, R, None
    g = R_NOISE_FREE / float(np.min(r[ok] / spread[ok]))
    note = (f"no noise: Q_f and R scaled by {g:.4g}, so that min_j R_jj / (C Σ Cᵀ)_jj = "
            f"{R_NOISE_FREE:g} (Σ the bounds' prior)")  # fmt: skip
    return g * Qf, g * R, note


def tune(
    plant, model, params, *, scenario=None, alpha: float = 0.0, prior: bool = False
) -> EKFTuning:
    """Q_x, Q_f, R and P0: the given ones, the others by the documented rules
    (:func:`~tsfault.design.ekf_tuning.scenario_noise`, the fault-bandwidth rule, the
    stationary covariance of the reference linearisation; with ``prior`` (the
    continuous–discrete form) plus :func:`bounds_prior` on the states: the stationary
    covariance is what the filter knows after a long run, not what it knows of ``x(0)``)."""
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    fm = FaultModel(params.get("fault_model", "random-walk"), m, params.get("omega") or 0.0)
    N = n + fm.size
    qx0, r0, how = scenario_noise(plant, scenario)
    notes = [] if "Q_x" in params and "R" in params else [how]
    given = {k: params.get(k) is not None for k in ("Q_x", "Q_f", "R", "P0")}
    Qx = psd_matrix("Q_x", params["Q_x"], n, definite=False) if given["Q_x"] else qx0
    R = psd_matrix("R", params["R"], p, definite=True) if given["R"] else r0
    if given["Q_f"]:
        Qf = psd_matrix("Q_f", params["Q_f"], m, definite=False)
    else:
        wf = float(params.get("fault_bandwidth") or DEFAULT_FAULT_BANDWIDTH)
        Qf, q, g = bandwidth_rule(plant, fm, Qx, R, wf, alpha)
        notes.append(
            f"Q_f = q ρ D_u (B̃ᵀ B̃)⁻¹ D_u with B̃ = ∂f/∂u at the reference point, balanced, "
            f"and q = {q:.4g}: fault bandwidth {wf:g} rad/s (σ_max(I − T(jω_f)) = {g:.3f})"
        )
    free = not any(given.values()) and noise_free(scenario)
    if prior and free:
        Qf, R, note = _anchor_to_bounds(plant, Qf, R)
        notes += [note] if note else []
    Q = full_q(Qx, fm.G() @ Qf @ fm.G().T)
    if given["P0"]:
        P0 = psd_matrix("P0", params["P0"], N, definite=False)
    else:
        A, B, C = reference_linearisation(plant)
        F, Cb = augment(A, B, C, fm)
        P0 = stationary_covariance(F, Cb, Q, R, alpha)
        notes.append("P0 = the stationary Kalman–Bucy covariance of the reference linearisation")
        if prior:
            P0 = P0 + full_q(bounds_prior(plant), np.zeros((fm.size, fm.size)))
            notes.append(
                "  + the states' prior from their declared bounds, diag((hi − lo)²/12): x(0) "
                "is known only to lie in them"
            )
        if free:
            # no noise: the filter is invariant to a common scale of Q, R and P; fix it so
            # that P0's largest diagonal entry is 1, the farthest from the run's bound on |P|
            # in any units (a balanced normalisation is not: its common scale is free)
            c = 1.0 / float(np.diag(P0).max())
            Qf, R, P0 = c * Qf, c * R, c * P0
            notes.append(f"no noise: Q_f, R and P0 scaled by {c:.4g} (P0's largest entry 1)")
    return EKFTuning(Qx, Qf, R, P0, float(alpha), fm, tuple(notes))


def certificate_text(ekf, result=None) -> str:
    """Q, R, P0, how they were chosen, the observability check and the stationary filter of
    the reference linearisation (its poles and the explicit-step limit they set)."""
    np_fmt: Any = {"float_kind": lambda v: f"{v:.4g}"}
    fm = ekf.fault
    lines = [f"augmented EKF, fault model: {fm.describe()}; fading memory α = {ekf.alpha:g}"]
    how = result.how if isinstance(result, EKFTuning) else ekf.how
    lines += [f"  {h}" for h in how]
    for key in ("Q_x", "Q_f", "R", "P0"):
        text = np.array2string(getattr(ekf, key), formatter=np_fmt, max_line_width=100)
        lines.append(f"{key} =\n{text}")
    lines.append("observability of [x; fault] (PBH, modes with Re λ >= 0):")
    for label, bad in observability(ekf.plant, ekf.model, fm):
        if bad is None:
            lines.append(f"  {label}")
        else:
            state = "UNOBSERVABLE " + _modes_text(bad) if bad else "observable"
            lines.append(f"  {label}: {state}")
    try:
        Ps, lam = ekf.stationary()
        fast = float(np.abs(lam).max())
        lines.append(
            "stationary filter at the reference point: poles |λ| from "
            f"{np.abs(lam).min():.4g} to {fast:.4g} 1/s; the Riccati ODE's fastest rate is "
            f"≈ {2 * fast:.4g} 1/s: explicit RK4 needs dt < {2.785 / (2 * fast):.3g} s, "
            f"Euler dt < {2.0 / (2 * fast):.3g} s"
        )
        sd = np.sqrt(np.diag(Ps)[ekf.plant.n_states : ekf.plant.n_states + fm.m])
        lines.append(
            "  stationary fault-estimate standard deviation (model's own): "
            + ", ".join(f"{v:.4g}" for v in sd)
        )
    except DesignError as exc:
        lines.append(f"stationary filter at the reference point: {exc}")
    return "\n".join(lines)
