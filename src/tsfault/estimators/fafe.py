"""Fast adaptive fault estimation (FAFE), Zhang, Jiang & Shi (2009), on a T–S model.

Observer, in two forms (``form``):

* ``"nonlinear"`` (default; the plant is known): ``x̂' = f(x̂, u + f̂) − Σ h_i L_i e_y`` with
  ``e_y = h(x̂) − y`` (the nonlinear predictor of Remark 4);
* ``"ts"``: ``x̂' = Σ h_i [A_i x̂ + B_i (u + f̂) − L_i e_y]`` with ``e_y = C x̂ − y``.

Fault law ``f̂' = −Γ F (e_y' + σ e_y)``, implemented in its integrated form (no
differentiator):

    f̂ = f̂(0) − Γ F [e_y − e_y(0) + σ ζ],   ζ' = e_y,   f̂(0) = 0,

with the estimator states ``[x̂ (n), ζ = ∫ e_y (p), e_y(0) (p, held: derivative 0)]``;
``e_y(0)`` is set by :meth:`initial_state` from ``x̂(0)`` and the noise-free ``h(x(0))``.

Gains ``L_i``, ``F`` from :func:`tsfault.design.fafe_lmi.design_fafe` (``Bᵀ P = F C``,
``max_i ‖F C B_i‖₂ = 1``, so that the default Γ is a rate in 1/s whatever the units).
Explicit integration: the fault loop has a mode near ``−Γ F C B_i``; a build
with ``dt · Γ · max_i ‖F C B_i‖ ≥ 2`` (``dt`` the step the estimator is built for, default
1e-4 = the scenario default) is refused with InvalidValueError, and :meth:`check_step`
gives the same refusal for a run's actual step and method (docs/methods/fafe.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal, cast

import numpy as np

from tsfault._validate import check_matrix
from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.estimators.base import Design, Dims, Estimator, Names, Param
from tsfault.estimators.luenberger import (
    PremiseSource,
    default_design,
    emit_gain_injection,
    emit_ts_observer,
    init_observer,
    positive,
    with_choice,
)
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

Form = Literal["nonlinear", "ts"]
FORMS = ("nonlinear", "ts")
#: Default σ (the method brief: 1..5) and the cap of the default Γ (1e3 on Example 1).
DEFAULT_SIGMA = 2.0
DEFAULT_GAMMA = 1e3
#: Decay-rate cap of the default designs; the default α is also at most half the slowest
#: invariant zero's decay (which the equality constraint cannot move).
DEFAULT_ALPHA = 5.0
#: The step the explicit-stability checks assume unless ``dt`` is given (the Scenario default).
DEFAULT_DT = 1e-4
#: Real-axis stability limits ``|dt λ|`` of the fixed-step methods (for :meth:`check_step`).
STEP_LIMIT = MappingProxyType({"euler": 2.0, "rk4": 2.785293563405282})

FORM_PARAM = Param("choice", "nonlinear", choices=FORMS,
                   help="nonlinear predictor f(x̂, u + f̂) or the T–S blend")  # fmt: skip
DT_PARAM = Param("number", DEFAULT_DT, positive=True,
                 help="integration step the explicit-stability check is made for, s")  # fmt: skip
#: ``[estimator.design]`` of both LMI designs (FAFE and SMO-EOI).
DESIGN_OPTIONS = MappingProxyType(
    {
        "alpha": Param("number", 0.5, minimum=0.0, help="decay rate of the e-block"),
        "margin": Param("number", 1e-3, positive=True),
        "cond_weight": Param("number", 1e-3, positive=True),
        "max_gain_norm": Param("number", positive=True),
    }
)


def check_form(form: str) -> None:
    if form not in FORMS:
        raise InvalidValueError(f"form = {form!r}; expected one of {FORMS}")


def plant_mismatch(own: NonlinearPlant, plant) -> str | None:
    """Why the estimator's own model ``own`` does not describe ``plant`` (None if it does)."""
    if (own.state_names, own.input_names, own.n_outputs) != (
        plant.state_names,
        plant.input_names,
        plant.n_outputs,
    ):
        return (
            f"the estimator's model {own.name!r} has states {own.state_names}, inputs "
            f"{own.input_names} and {own.n_outputs} output(s); the plant {plant.name!r} has "
            f"{plant.state_names}, {plant.input_names} and {plant.n_outputs}"
        )
    return None


def default_alpha_zero(model: TSModel, cap: float = DEFAULT_ALPHA) -> float:
    """``min(cap, ½ · slowest invariant-zero decay)`` (looks at the model only)."""
    from tsfault.design.fafe_lmi import slowest_zero_rate

    return min(cap, 0.5 * slowest_zero_rate(model))


def output_estimate(est, xhat) -> np.ndarray:
    """``ŷ`` of ``x̂`` (n,): ``h(x̂)`` (nonlinear form) or ``C x̂`` (T–S form)."""
    if est.form == "nonlinear":
        return est.plant.output(xhat)
    return est.model.C[0] @ np.asarray(xhat, float)


def emit_output_error(w: CodeWriter, dims: Dims, est, prefix: str) -> str:
    """``{prefix}ey = ŷ − y`` from ``xs[0:n]`` (``h(x̂)`` or ``C x̂``); returns the block."""
    n, p, at = dims.n, dims.p, w.at
    ey = w.work(f"{prefix}ey", p)
    xin = [at(Names.xs, b) for b in range(n)]
    if est.form == "nonlinear":
        w.tape(est.plant.h_tape(), f"{prefix}h_", xin, [at(ey, j) for j in range(p)])
    else:
        C = w.param(f"{prefix}C", est.model.C[0])
        w.line(f"for jj in range({p}):")
        w.line("    acc = 0.0")
        w.line(f"    for b in range({n}):")
        w.line(f"        acc += {at(C, 'jj', 'b')} * {at(Names.xs, 'b')}")
        w.line(f"    {at(ey, 'jj')} = acc")
    w.line(f"for jj in range({p}):")
    w.line(f"    {at(ey, 'jj')} -= {at(Names.y, 'jj')}")
    return ey


def emit_predictor(w: CodeWriter, dims: Dims, est, ey: str, prefix: str) -> None:
    """``dxs[0:n]``: ``f(x̂, u + μ̂) − Σ h_i L_i e_y`` or the T–S observer (52) with ``μ̂``."""
    if est.form == "ts":
        emit_ts_observer(w, dims, est.model, est.gains, with_fault=True)
        return
    n, m, at = dims.n, dims.m, w.at
    K = w.param(f"{prefix}L", est.gains)
    fx = w.work(f"{prefix}fx", n)
    xin = [at(Names.xs, b) for b in range(n)]
    vin = [f"{at(Names.u, a)} + {at(Names.muhat, a)}" for a in range(m)]
    w.tape(est.plant.f_tape(), f"{prefix}f_", xin + vin, [at(fx, r) for r in range(n)])
    emit_gain_injection(w, dims, K, ey, fx)


@dataclass(frozen=True)
class FastAdaptiveFaultEstimator(Estimator):
    """FAFE: gains ``L_i`` (L, n, p), fault-law matrix ``F`` (m, p), ``gamma`` (Γ > 0, a
    scalar), ``sigma`` (σ > 0), ``form``, and the step ``dt`` the stability check is for."""

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    F: np.ndarray
    gamma: float = DEFAULT_GAMMA
    sigma: float = DEFAULT_SIGMA
    form: Form = "nonlinear"
    dt: float = DEFAULT_DT
    premise_source: PremiseSource = "state"
    name: str = "fafe"
    tunables = ("gains", "F", "gamma", "sigma")
    #: ``tsfault tune``: (kind, low, high) per TOML key (``design.*``: [estimator.design])
    search_space = MappingProxyType({"gamma": ("log", 1.0, 1e5), "sigma": ("log", 0.01, 100.0),
                                     "design.alpha": ("log", 0.05, 20.0)})  # fmt: skip
    kind = "fafe"
    description = "fast adaptive fault estimation (Zhang, Jiang & Shi 2009), integrated law"
    linear_reduction = True
    ts_form = "form"
    parameters = MappingProxyType(
        {
            "gamma": Param("number", DEFAULT_GAMMA, positive=True, help="adaptation gain Γ"),
            "sigma": Param("number", DEFAULT_SIGMA, positive=True, help="σ of the fault law"),
            "form": FORM_PARAM,
            "F": Param("array", help="fault-law matrix F (inputs, outputs)"),
            "dt": DT_PARAM,
        }
    )
    design_options = DESIGN_OPTIONS

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        from tsfault.design.fafe_lmi import fafe_reason

        return fafe_reason(model)

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        """:func:`~tsfault.design.fafe_lmi.design_fafe` at the parameters' σ."""
        from tsfault.design.fafe_lmi import design_fafe

        sigma = params.get("sigma", DEFAULT_SIGMA)
        res = design_fafe(model, sigma=sigma, name=f"{label} FAFE".strip(), **dict(options))
        return Design(res.gains, {"F": res.F}, res)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        if params.get("F") is None:
            raise InvalidValueError(
                "FAFE gets gains but no fault-law matrix F (inputs, outputs); give F, or use "
                "design = {alpha = ...} (which designs L_i and F together)"
            )
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(plant, model, gains, params.pop("F"), premise_source=source,
                   name=name, **params)  # fmt: skip

    @classmethod
    def default(cls, plant, model, scenario):
        """LMI design at σ = 2 and the largest certified α <= ``default_alpha_zero`` (the
        back-off search);
        Γ = min(1e3, 1 / (dt · max_i ‖F C B_i‖)) (half the explicit-Euler bound) for the
        scenario's step; nonlinear form, premises measured."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        from tsfault.design.fafe_lmi import stiffness

        params = {"sigma": DEFAULT_SIGMA}
        d = default_design(lambda o: cls.design(plant, model, params, o, label="default"),
                           default_alpha_zero(model))  # fmt: skip
        dt = float(scenario.dt) if scenario is not None else DEFAULT_DT
        gamma = min(DEFAULT_GAMMA, 1.0 / (dt * stiffness(model, d.params["F"])))
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state",
                        F=d.params["F"], gamma=gamma, sigma=DEFAULT_SIGMA, dt=dt)  # fmt: skip
        return with_choice(est, d)

    def __post_init__(self) -> None:
        from tsfault.design.fafe_lmi import fafe_reason, stiffness

        reason = fafe_reason(self.model)
        if reason is not None:
            raise NotApplicableError(reason)
        init_observer(self)
        m, p = self.model.n_inputs, self.model.n_outputs
        object.__setattr__(self, "F", check_matrix("fault-law matrix F", self.F, (m, p)))
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))
        object.__setattr__(self, "sigma", positive("sigma", self.sigma))
        object.__setattr__(self, "dt", positive("dt", self.dt))
        check_form(self.form)
        k = self.dt * self.gamma * stiffness(self.model, self.F)
        if not k < 2.0:
            raise InvalidValueError(
                f"FAFE with gamma = {self.gamma:g}, dt = {self.dt:g}: dt·Γ·max_i ||F C B_i|| = "
                f"{k:.4g} >= 2, so explicit integration of the fault loop diverges; choose "
                f"gamma < {2.0 / (self.dt * stiffness(self.model, self.F)):.4g} (or a smaller "
                "step, and set dt to it)"
            )

    def applicability(self, plant) -> str | None:
        return plant_mismatch(self.plant, plant) if self.form == "nonlinear" else None

    def step_ratio(self) -> float:
        """``dt · Γ · max_i ‖F C B_i‖`` (explicit Euler needs < 2)."""
        from tsfault.design.fafe_lmi import stiffness

        return self.dt * self.gamma * stiffness(self.model, self.F)

    def check_step(self, dt: float, method: str) -> tuple[str | None, str | None]:
        """``(refusal, None)`` if the fault loop's mode ``−Γ F C B_i`` is unstable under the
        fixed step ``dt`` of ``method`` (``dt·Γ·max‖F C B_i‖`` ≥ 2 Euler, 2.785 RK4); the
        simulate-time twin of the build-time check (same protocol as the derivative
        estimators' ``check_step``)."""
        from tsfault.design.fafe_lmi import stiffness

        limit = STEP_LIMIT.get(method)
        k = float(dt) * self.gamma * stiffness(self.model, self.F)
        if limit is None or k < limit:
            return None, None
        return (
            f"FAFE with gamma = {self.gamma:g}: dt·Γ·max_i ||F C B_i|| = {k:.4g} >= {limit:.4g} "
            f"at dt = {dt:g} ({method}): explicit integration of the fault loop diverges; "
            f"choose gamma < {self.gamma * limit / k:.4g} or a smaller step"
        ), None

    def certificate(self, result=None) -> str:
        from tsfault.design.fafe_lmi import FafeDesign

        C = self.model.C[0]
        eig = max(
            float(np.max(np.linalg.eigvals(self.model.A[i] - self.gains[i] @ C).real))
            for i in range(self.model.n_rules)
        )
        lines = [result.summary()] if isinstance(result, FafeDesign) else [
            "given gains L_i and F: no LMI certificate (design them to get one)"
        ]  # fmt: skip
        lines.append(
            f"  {self.form} form; gamma = {self.gamma:g}, sigma = {self.sigma:g}; max Re eig("
            f"A_i - L_i C) = {eig:.4g}; explicit step check dt·Γ·max||F C B_i|| = "
            f"{self.step_ratio():.3g} < 2 at dt = {self.dt:g}"
        )
        return "\n".join(lines)

    # -- states ---------------------------------------------------------------------------
    def state_names(self, plant) -> tuple[str, ...]:
        outs = self.model.output_names or tuple(f"y{j + 1}" for j in range(plant.n_outputs))
        return (
            *super().state_names(plant),
            *(f"FAFE integral of e_y of {o}" for o in outs),
            *(f"FAFE e_y(0) of {o} (held)" for o in outs),
        )

    def initial_state(self, plant, x0, xhat0) -> np.ndarray:
        """``[x̂(0), ζ(0) = 0, e_y(0) = ŷ(x̂(0)) − h(x(0))]`` (noise-free initial output)."""
        xhat0 = super().initial_state(plant, x0, xhat0)
        ey0 = output_estimate(self, xhat0) - plant.output(np.asarray(x0, float))
        return np.concatenate([xhat0, np.zeros(plant.n_outputs), ey0])

    def estimate(self, states: np.ndarray) -> np.ndarray:
        return states[:, : self.model.n_states]

    def fault_estimate(self, states: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Reference (numpy) ``f̂`` (n_t, m) from recorded states and measured outputs."""
        n, p = self.model.n_states, self.model.n_outputs
        yhat = np.stack([output_estimate(self, s[:n]) for s in states])
        inner = yhat - y - states[:, n + p : n + 2 * p] + self.sigma * states[:, n : n + p]
        return -self.gamma * inner @ self.F.T

    # -- code -----------------------------------------------------------------------------
    def emit_fault_estimate(self, w: CodeWriter, dims: Dims) -> None:
        n, m, p, at = dims.n, dims.m, dims.p, w.at
        ey = emit_output_error(w, dims, self, "fafe_")
        F = w.param("fafe_F", self.F)
        gs = w.param("fafe_gs", [self.gamma, self.sigma])
        w.comment("FAFE fault law, integrated: f̂ = −Γ F [e_y − e_y(0) + σ ∫e_y]")
        w.line(f"for a in range({m}):")
        w.line("    acc = 0.0")
        w.line(f"    for jj in range({p}):")
        w.line(
            f"        acc += {at(F, 'a', 'jj')} * ({at(ey, 'jj')} - "
            f"{at(Names.xs, f'{n + p} + jj')} + {at(gs, 1)} * {at(Names.xs, f'{n} + jj')})"
        )
        w.line(f"    {at(Names.muhat, 'a')} = -{at(gs, 0)} * acc")

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        n, p, at = dims.n, dims.p, w.at
        ey = "fafe_ey"  # written by emit_fault_estimate in the same evaluation
        if ey not in w.names:
            ey = emit_output_error(w, dims, self, "fafe_")
        w.comment(f"FAFE observer, {self.form} form")
        emit_predictor(w, dims, self, ey, "fafe_")
        w.line(f"for jj in range({p}):")
        w.line(f"    {at(Names.dxs, f'{n} + jj')} = {at(ey, 'jj')}")
        w.line(f"    {at(Names.dxs, f'{n + p} + jj')} = 0.0")
