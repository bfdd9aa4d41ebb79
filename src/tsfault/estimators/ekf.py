"""The augmented extended Kalman filter, ``kind = "ekf"`` (docs/methods/ekf.md).

State ``z = [x; ξ]`` with the fault ``f = H ξ`` of an exo-model ``ξ' = S ξ + G w_f``
(:class:`~tsfault.design.ekf_tuning.FaultModel`: random walk, integrated random walk, harmonic
of ``ω``), on the NONLINEAR plant ``x' = f(x, u + f)``, ``y = h(x)``, in two forms:

* ``form = "continuous-discrete"`` (the default): prediction with the plant between output
  samples, a Joseph-form update at each sample (every ``sample_time``);
  :mod:`tsfault.estimators.ekf_cd`.
* ``form = "continuous"``: the continuous-time (Kalman–Bucy) EKF, one ODE:

``x̂' = f(x̂, u + H ξ̂) + K_x (y − h(x̂))``,  ``ξ̂' = S ξ̂ + K_ξ (y − h(x̂))``,
``K = P C̄ᵀ R⁻¹``,
``P' = (F − K C̄) P + P (F − K C̄)ᵀ + Q + K R Kᵀ + 2α P``

(the Joseph-form counterpart of the Riccati ODE ``P' = F P + P Fᵀ + Q − P C̄ᵀ R⁻¹ C̄ P``, equal
to it for this ``K``; ``α = 0`` unless a fading memory is asked for), with
``F = [[∂f/∂x, ∂f/∂v H], [0, S]]`` and ``C̄ = [∂h/∂x, 0]`` from the plant's Jacobian tape at
``(x̂, u + f̂)``. ``P`` is part of the estimator's state: its upper triangle, row by row, so it
stays symmetric by construction. ``f̂ = H ξ̂`` is ``μ̂``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import cast

import numba
import numpy as np

from tsfault.design import ekf_tuning as tun
from tsfault.errors import DesignError, InvalidValueError, NotApplicableError
from tsfault.estimators import ekf_cd
from tsfault.estimators.base import (
    Design,
    Dims,
    Estimator,
    Names,
    Param,
    StepCheck,
    enforce_step_check,
)
from tsfault.estimators.luenberger import PremiseSource, check_premise_source
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

PARAMETERS = MappingProxyType(
    {
        "fault_model": Param(
            "choice",
            "random-walk",
            choices=tun.FAULT_MODELS,
            help="fault exo-model: f' = w_f, f'' = w_f, or f'' = -omega^2 f + w_f",
        ),
        "omega": Param("number", positive=True, help="harmonic fault model frequency, rad/s"),
        "Q_x": Param("array", help="process-noise intensity (n, n) or its diagonal (n,)"),
        "Q_f": Param("array", help="fault-noise intensity (m, m) or (m,), on w_f"),
        "R": Param("array", help="output-noise intensity (p, p) or (p,)"),
        "P0": Param("array", help="initial covariance (N, N) of [x; fault states]"),
        "form": Param(
            "choice",
            "continuous-discrete",
            choices=("continuous-discrete", "continuous"),
            help="predict between output samples and update at each sample, or Kalman–Bucy",
        ),
        "sample_time": Param(
            "number",
            positive=True,
            help="s; output sample period of the continuous-discrete form (default: the "
            "scenario's noise sample time, else 1e-3)",
        ),
        "fault_bandwidth": Param(
            "number",
            tun.DEFAULT_FAULT_BANDWIDTH,
            positive=True,
            help="rad/s; sets Q_f when Q_f is not given (docs/methods/ekf.md)",
        ),
    }
)
DESIGN_OPTIONS = MappingProxyType(
    {
        "alpha": Param(
            "number",
            0.0,
            minimum=0.0,
            help="fading memory: P' gets + 2 alpha P (prescribed degree of stability alpha)",
        ),
    }
)


def _frozen(a) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class ExtendedKalmanFilter(Estimator):
    """Augmented EKF on the plant's own ``f``, ``h`` and Jacobians.

    ``Q_x`` (n, n), ``Q_f`` (m, m) (intensity of the noise on the last state of each fault
    channel's chain), ``R`` (p, p) (the output noise's intensity), ``P0`` (N, N) with
    ``N = n + order · m``; ``model`` only supplies the premises the loop evaluates (the EKF
    uses no rule). ``sample_time`` ``T_s``: the continuous–discrete form, updated every
    ``T_s`` with the sample covariance ``R_d = R / T_s``; ``None``: the Kalman–Bucy form.
    """

    plant: NonlinearPlant
    model: TSModel
    Q_x: np.ndarray
    Q_f: np.ndarray
    R: np.ndarray
    P0: np.ndarray
    fault_model: str = "random-walk"
    omega: float = 0.0
    alpha: float = 0.0
    sample_time: float | None = None
    premise_source: PremiseSource = "state"
    name: str = "ekf"
    output_map = "plant"  # predicts y by the plant's h (carries output offsets)
    how: tuple[str, ...] = field(default=(), compare=False)
    tunables = ("Q_x", "Q_f", "R", "P0", "omega", "alpha", "sample_time")
    #: ``tsfault tune``: the fault model, its ω (harmonic) and the bandwidth that sets Q_f
    search_space = MappingProxyType({"fault_model": ("choice", tun.FAULT_MODELS),
        "omega": ("log", 0.1, 100.0, {"fault_model": ("harmonic",)}),
        "fault_bandwidth": ("log", 0.3, 300.0)})  # fmt: skip
    kind = "ekf"
    description = "augmented extended Kalman filter (continuous–discrete or Kalman–Bucy form)"
    linear_reduction = True
    parameters = PARAMETERS
    design_options = DESIGN_OPTIONS

    def __post_init__(self) -> None:
        check_premise_source(self.premise_source)
        n, m, p = self.plant.n_states, self.plant.n_inputs, self.plant.n_outputs
        fm = tun.FaultModel(self.fault_model, m, self.omega)
        object.__setattr__(self, "omega", fm.omega)
        N = n + fm.size
        for key, size, definite in (
            ("Q_x", n, False),
            ("Q_f", m, False),
            ("R", p, True),
            ("P0", N, False),
        ):
            value = tun.psd_matrix(key, getattr(self, key), size, definite=definite)
            object.__setattr__(self, key, _frozen(value))
        a = float(self.alpha)
        if not (np.isfinite(a) and a >= 0):
            raise InvalidValueError(f"alpha = {self.alpha!r}; expected a finite value >= 0")
        object.__setattr__(self, "alpha", a)
        if self.sample_time is not None:
            ts = float(self.sample_time)
            if not (np.isfinite(ts) and ts > 0):
                raise InvalidValueError(
                    f"sample_time = {self.sample_time!r}; expected a finite value > 0 (s)"
                )
            object.__setattr__(self, "sample_time", ts)

    @property
    def form(self) -> str:
        return "continuous" if self.sample_time is None else "continuous-discrete"

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        """Observability of the state augmented with a random-walk fault at the plant's
        reference point and for every rule's local model (PBH; docs/methods/ekf.md)."""
        return tun.observability_reason(plant, model, tun.FaultModel("random-walk", plant.n_inputs))

    def applicability(self, plant) -> str | None:
        own = self.plant
        if (own.state_names, own.input_names, own.n_outputs) != (
            plant.state_names,
            plant.input_names,
            plant.n_outputs,
        ):
            return (
                f"the EKF's model {own.name!r} has states {own.state_names}, inputs "
                f"{own.input_names} and {own.n_outputs} output(s); the plant {plant.name!r} "
                f"has {plant.state_names}, {plant.input_names} and {plant.n_outputs}"
            )
        return tun.observability_reason(plant, self.model, self.fault)

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "", scenario=None) -> Design:
        """No LMI: Q_x, Q_f, R and P0 by :func:`tune`, Q_x and R not given from the
        ``scenario``'s declared noise (noise-free without one). ``gains`` is empty (0, n, p)."""
        reason = tun.observability_reason(
            plant,
            model,
            tun.FaultModel(
                params.get("fault_model", "random-walk"), plant.n_inputs, params.get("omega") or 0.0
            ),
        )
        if reason is not None:
            raise NotApplicableError(reason)
        alpha = float((options or {}).get("alpha", 0.0))
        prior = (params.get("form") or "continuous-discrete") == "continuous-discrete"
        t = tun.tune(plant, model, params, scenario=scenario, alpha=alpha, prior=prior)
        return Design(np.zeros((0, plant.n_states, plant.n_outputs)), t.params(), t)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, scenario=None, **params):
        """The EKF with the given or derived Q_x, Q_f, R, P0 (``scenario``: derive Q_x and R
        from its noise). ``gains`` must be empty: the EKF computes its gain."""
        if gains is not None and np.asarray(gains).size:
            raise InvalidValueError(
                f"the EKF takes no gains (got an array of shape {np.asarray(gains).shape}); give "
                "Q_x, Q_f, R (or none of them) and design = {} instead"
            )
        unknown = sorted(set(params) - set(PARAMETERS) - {"alpha"})
        if unknown:
            raise InvalidValueError(
                f"the EKF has no parameter(s) {unknown}; known: {sorted(PARAMETERS)} and alpha"
            )
        alpha = float(params.pop("alpha", 0.0) or 0.0)
        form = params.pop("form", None) or "continuous-discrete"
        ts = params.pop("sample_time", None)
        if form not in PARAMETERS["form"].choices:
            raise InvalidValueError(
                f"form = {form!r}; expected one of {PARAMETERS['form'].choices}"
            )
        if form == "continuous":
            if ts is not None:
                raise InvalidValueError("sample_time applies to form = 'continuous-discrete' only")
        elif ts is None:
            ts = tun.default_sample_time(scenario)
        prior = form == "continuous-discrete"  # the Kalman–Bucy form keeps P0 stationary
        t = tun.tune(plant, model, params, scenario=scenario, alpha=alpha, prior=prior)
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(
            plant,
            model,
            t.Q_x,
            t.Q_f,
            t.R,
            t.P0,
            fault_model=t.fault.kind,
            omega=t.fault.omega,
            alpha=alpha,
            sample_time=ts,
            premise_source=source,
            name=name,
            how=t.how,
        )

    @classmethod
    def default(cls, plant, model, scenario):
        """Continuous–discrete form at the scenario's noise sample time, random-walk fault, Q_x
        and R from the scenario's noise, Q_f by the fault-bandwidth rule at 20 rad/s, P0
        stationary plus the states' prior from their declared bounds (docs/methods/ekf.md);
        never looks at the fault."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        est = cls.build(
            plant, model, None, name=cls.kind, premise_source="state", scenario=scenario
        )
        enforce_step_check(est.check_step(scenario.dt, scenario.method))
        return est

    def stationary(self) -> tuple[np.ndarray, np.ndarray]:
        """``(P, poles)``: the stationary covariance and filter poles of the reference
        linearisation with this Q, R and α (DesignError if there is none)."""
        A, B, C = tun.reference_linearisation(self.plant)
        F, Cb = tun.augment(A, B, C, self.fault)
        P = tun.stationary_covariance(F, Cb, self.Q(), self.R, self.alpha)
        return P, np.linalg.eigvals(tun.closed_loop(F, Cb, P, self.R))

    def check_step(self, dt: float, method: str) -> StepCheck:
        """``(refusal, None)`` if explicit ``method`` with step ``dt`` is unstable for the
        covariance ODE near the reference point (Euler needs ``dt · rate < 2``, RK4 ``< 2.785``).

        Kalman–Bucy form: the Riccati ODE, whose fastest rate is ``2 max |λ|`` of the
        stationary filter's poles. Continuous–discrete form: the prediction
        ``P' = F P + P Fᵀ + Q``, rate ``2 max |λ(F)|`` of the reference linearisation (the
        fast gains are in the discrete update). Other methods pass."""
        limit = {"euler": 2.0, "rk4": 2.785}.get(method)
        if limit is None:
            return None, None
        if self.sample_time is not None:
            A, B, C = tun.reference_linearisation(self.plant)
            rate = ekf_cd.prediction_rate(tun.augment(A, B, C, self.fault)[0])
            what = "prediction's covariance ODE"
        else:
            try:
                _, poles = self.stationary()
            except DesignError:
                return None, None
            rate = 2.0 * float(np.abs(poles).max())
            what = "Riccati ODE"
        if dt * rate >= limit:
            return (
                f"EKF {self.name!r}: the {what}'s fastest rate near the reference point is "
                f"{rate:.4g} 1/s, so explicit {method} needs dt < {limit / rate:.3g} s "
                f"(dt = {dt:g} s); raise R, lower Q_x / Q_f or the step",
                None,
            )
        return None, None

    # -- sizes and matrices ----------------------------------------------------------------
    @property
    def fault(self) -> tun.FaultModel:
        return tun.FaultModel(self.fault_model, self.plant.n_inputs, self.omega)

    @property
    def n_aug(self) -> int:
        return self.plant.n_states + self.fault.size

    def Q(self) -> np.ndarray:
        fm = self.fault
        return tun.full_q(self.Q_x, fm.G() @ self.Q_f @ fm.G().T)

    def F0(self) -> np.ndarray:
        """The constant part of ``F``: zero rows for ``x`` (the Jacobians are written at run
        time), ``[0, S]`` for the fault states."""
        n, N = self.plant.n_states, self.n_aug
        F = np.zeros((N, N))
        F[n:, n:] = self.fault.S()
        return F

    def certificate(self, result=None) -> str:
        return tun.certificate_text(self, result)

    # -- states ----------------------------------------------------------------------------
    def state_names(self, plant) -> tuple[str, ...]:
        fm, N = self.fault, self.n_aug
        names = [f"estimate of {s}" for s in plant.state_names]
        for k in range(fm.order):
            tick = "'" * k
            names += [f"fault estimate{tick} of {a}" for a in plant.input_names]
        names += [f"EKF covariance P[{i},{j}]" for i in range(N) for j in range(i, N)]
        return tuple(names)

    def initial_state(self, plant, x0, xhat0) -> np.ndarray:
        """``[x̂(0); ξ̂(0) = 0; triu(P0)]``."""
        xh = super().initial_state(plant, x0, xhat0)
        iu = np.triu_indices(self.n_aug)
        return np.concatenate([xh, np.zeros(self.fault.size), self.P0[iu]])

    def estimate(self, states: np.ndarray) -> np.ndarray:
        return states[:, : self.plant.n_states]

    def covariance(self, states: np.ndarray) -> np.ndarray:
        """``P`` (n_t, N, N) from recorded states (n_t, n_states)."""
        N = self.n_aug
        iu = np.triu_indices(N)
        out = np.zeros((states.shape[0], N, N))
        out[:, iu[0], iu[1]] = states[:, N:]
        out[:, iu[1], iu[0]] = states[:, N:]
        return out

    # -- code ------------------------------------------------------------------------------
    def emit_fault_estimate(self, w: CodeWriter, dims: Dims) -> None:
        w.comment("EKF fault estimate f̂ = H ξ̂")
        for a in range(dims.m):
            w.line(f"{w.at(Names.muhat, a)} = {w.at(Names.xs, dims.n + a)}")

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        if self.sample_time is None:
            emit_ekf(w, dims, self)
        else:
            ekf_cd.emit_predict(w, dims, self)

    def emit_update(self, w: CodeWriter, dims: Dims) -> None:
        if self.sample_time is None:  # pragma: no cover - the loop asks only with a sample time
            super().emit_update(w, dims)
        ekf_cd.emit_update(w, dims, self)


@numba.njit(cache=True, error_model="numpy")
def ekf_gain(s, po, wk, jo, wo, pf, fo, ro, rio, n, m, p, N):  # pragma: no cover
    """P, F, the gain and the closed loop into the scratch ``wk[wo:]``
    (``[P | F | A | M]`` (N, N) each, then ``[P C̄ᵀ | K | K R]`` (N, p) each).

    ``s[po:]``: ``triu(P)`` row by row; ``wk[jo:]``: the Jacobian tape's output
    ``[∂f/∂x (n, n) | ∂f/∂v (n, m) | ∂h/∂x (p, n)]``; ``pf`` at ``fo``, ``ro``, ``rio``:
    ``F0`` (N, N), ``R``, ``R⁻¹`` (p, p). ``K = P C̄ᵀ R⁻¹``, ``A = F − K C̄``.
    """
    NN = N * N
    oP, oF, oA = wo, wo + NN, wo + 2 * NN
    oPH, oK, oKR = wo + 4 * NN, wo + 4 * NN + N * p, wo + 4 * NN + 2 * N * p
    oHx = jo + n * n + n * m
    ekf_cd.unpack_covariance(s, po, wk, oP, N)
    ekf_cd.assemble_jacobian(wk, oF, jo, pf, fo, n, m, N)
    for i in range(N):  # P C̄ᵀ, K = P C̄ᵀ R⁻¹, K R
        for j in range(p):
            v = 0.0
            for c in range(n):
                v += wk[oP + i * N + c] * wk[oHx + j * n + c]
            wk[oPH + i * p + j] = v
        for j in range(p):
            v = 0.0
            for c in range(p):
                v += wk[oPH + i * p + c] * pf[rio + c * p + j]
            wk[oK + i * p + j] = v
        for j in range(p):
            v = 0.0
            for c in range(p):
                v += wk[oK + i * p + c] * pf[ro + c * p + j]
            wk[oKR + i * p + j] = v
    for i in range(N):  # A = F − K C̄
        for j in range(N):
            v = wk[oF + i * N + j]
            if j < n:
                for c in range(p):
                    v -= wk[oK + i * p + c] * wk[oHx + c * n + j]
            wk[oA + i * N + j] = v


@numba.njit(cache=True, error_model="numpy")
def ekf_derivative(s, so, ds, wk, eo, wo, pf, fo, qo, ao, n, p, N):  # pragma: no cover
    """``x̂' += K_x e``, ``ξ̂' = S ξ̂ + K_ξ e`` and ``P' = A P + P Aᵀ + Q + K R Kᵀ + 2α P``
    (upper triangle) from the scratch of :func:`ekf_gain`.

    ``s[so:]``: ``[x̂ (n) | ξ̂ (N − n) | triu(P)]``, ``ds[so:]`` its derivative, whose first
    ``n`` entries hold ``f(x̂, u + f̂)`` on entry; ``wk[eo:]``: the innovation ``y − h(x̂)``;
    ``pf`` at ``fo``, ``qo``, ``ao``: ``F0``, ``Q`` (N, N), ``2α``.
    """
    NN = N * N
    oP, oA, oM = wo, wo + 2 * NN, wo + 3 * NN
    oK, oKR = wo + 4 * NN + N * p, wo + 4 * NN + 2 * N * p
    ekf_cd.square_product(wk, oA, oP, oM, N)  # M = A P
    for i in range(N):
        v = ds[so + i] if i < n else 0.0
        if i >= n:
            for c in range(n, N):
                v += pf[fo + i * N + c] * s[so + c]
        for c in range(p):
            v += wk[oK + i * p + c] * wk[eo + c]
        ds[so + i] = v
    po = so + N
    k = 0
    for i in range(N):
        for j in range(i, N):
            v = wk[oM + i * N + j] + wk[oM + j * N + i] + pf[qo + i * N + j]
            v += pf[ao] * wk[oP + i * N + j]
            for c in range(p):
                v += wk[oKR + i * p + c] * wk[oK + j * p + c]
            ds[po + k] = v
            k += 1


def _offset(w: CodeWriter, name: str) -> tuple[str, int]:
    vector, block = w.names[name]
    return vector, block.offset


def emit_ekf(w: CodeWriter, dims: Dims, ekf: ExtendedKalmanFilter) -> None:
    """Source of the EKF's ``dxs``: the plant's tapes inlined (Jacobians, ``h``, ``f``) and
    :func:`ekf_gain` and :func:`ekf_derivative` on the flat vectors."""
    n, m, p, N = dims.n, dims.m, dims.p, ekf.n_aug
    at, xs, dxs = w.at, Names.xs, Names.dxs
    pars = [
        w.param("ekf_F0", ekf.F0()),
        w.param("ekf_Q", ekf.Q()),
        w.param("ekf_R", ekf.R),
        w.param("ekf_Rinv", np.linalg.inv(ekf.R)),
        w.param("ekf_2alpha", [2.0 * ekf.alpha]),
    ]
    J = w.work("ekf_J", n * n + n * m + p * n)
    e = w.work("ekf_e", p)
    scratch = w.work("ekf_work", 4 * N * N + 3 * N * p)
    w.comment("EKF (Kalman–Bucy form): Jacobians df/dx, df/dv, dh/dx at (x̂, v = u + f̂)")
    xin = [at(xs, b) for b in range(n)]
    vin = [f"{at(Names.u, a)} + {at(Names.muhat, a)}" for a in range(m)]
    w.tape(
        ekf.plant._tape("jacobians"),
        "ekfj_",
        xin + vin,
        [at(J, q) for q in range(n * n + n * m + p * n)],
    )
    w.tape(ekf.plant.h_tape(), "ekfh_", xin, [at(e, q) for q in range(p)])
    for q in range(p):
        w.line(f"{at(e, q)} = {at(Names.y, q)} - {at(e, q)}")
    w.tape(ekf.plant.f_tape(), "ekff_", xin + vin, [at(dxs, r) for r in range(n)])
    vs, so = _offset(w, xs)
    vd, do = _offset(w, dxs)
    if so != do:  # pragma: no cover - the loop lays s and ds out alike
        raise ValueError("EKF: the state and its derivative have different layouts")
    jo, eo, wo = (_offset(w, b)[1] for b in (J, e, scratch))
    fo, qo, ro, rio, ao = (_offset(w, b)[1] for b in pars)
    gain, deriv = w.helper(ekf_gain), w.helper(ekf_derivative)
    w.line(f"{gain}({vs}, {so + N}, wk, {jo}, {wo}, pf, {fo}, {ro}, {rio}, {n}, {m}, {p}, {N})")
    w.line(f"{deriv}({vs}, {so}, {vd}, wk, {eo}, {wo}, pf, {fo}, {qo}, {ao}, {n}, {p}, {N})")
