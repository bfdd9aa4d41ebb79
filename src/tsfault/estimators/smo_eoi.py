"""Sliding-mode observer with equivalent output injection (Edwards, Spurgeon & Patton 2000),
Walcott–Zak form on a T–S model.

Observer, in two forms (``form``):

* ``"nonlinear"`` (default; the plant is known): ``x̂' = f(x̂, u + ν) − Σ h_i L_i e_y`` with
  ``e_y = h(x̂) − y``;
* ``"ts"``: ``x̂' = Σ h_i [A_i x̂ + B_i (u + ν) − L_i e_y]`` with ``e_y = C x̂ − y``;

injection ``ν = −ρ F(z) e_y / (‖F(z) e_y‖ + δ)``, ``F(z) = Σ h_i F_i``, and the fault estimate
``f̂ = ν`` (the equivalent output injection; the smoothing ``δ`` is its low-pass).

Gains ``L_i``, ``F_i`` from :func:`tsfault.design.smo_eoi_lmi.design_smo_eoi`
(``P B_i = Cᵀ F_iᵀ``, ``max_i ‖F_i C B_i‖₂ = 1``). Inside the boundary layer ``ν`` is a gain
``ρ/δ`` on ``F(z) e_y``: with ``dt · ρ · max_i ‖F_i C B_i‖ / δ ≥ 2`` (``dt`` the step the
estimator is built for) explicit Euler chatters, and building it emits a :class:`ChatterWarning`;
:meth:`check_step` gives the warning for a run's actual step and method
(docs/methods/smo-eoi.md).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import cast

import numpy as np

from tsfault._validate import check_matrix
from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.estimators.base import Design, Dims, Estimator, Names, Param
from tsfault.estimators.fafe import (
    DEFAULT_DT,
    DESIGN_OPTIONS,
    DT_PARAM,
    FORM_PARAM,
    STEP_LIMIT,
    Form,
    check_form,
    default_alpha_zero,
    emit_output_error,
    emit_predictor,
    plant_mismatch,
)
from tsfault.estimators.luenberger import (
    PremiseSource,
    default_design,
    init_observer,
    positive,
    with_choice,
)
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

#: The prototype's tuning (the method brief, (c)): ρ = 30 > sup ‖f‖ on Example 1, δ = 1e-2.
DEFAULT_RHO = 30.0
DEFAULT_DELTA = 1e-2


class ChatterWarning(RuntimeWarning):
    """The explicit step is too long for the injection's boundary layer (it will chatter)."""


@dataclass(frozen=True)
class EquivalentInjectionObserver(Estimator):
    """SMO-EOI: gains ``L_i`` (L, n, p), ``F`` (L, m, p) (or one (m, p) for every rule),
    ``rho`` (ρ > 0), ``delta`` (δ > 0), ``form``, and the step ``dt`` the chattering check
    is made for."""

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    F: np.ndarray
    rho: float = DEFAULT_RHO
    delta: float = DEFAULT_DELTA
    form: Form = "nonlinear"
    dt: float = DEFAULT_DT
    premise_source: PremiseSource = "state"
    name: str = "smo-eoi"
    tunables = ("gains", "F", "rho", "delta")
    #: ``tsfault tune``: (kind, low, high) per TOML key (``design.*``: [estimator.design])
    search_space = MappingProxyType({"rho": ("log", 0.5, 1000.0), "delta": ("log", 1e-4, 1.0),
                                     "design.alpha": ("log", 0.05, 20.0)})  # fmt: skip
    kind = "smo-eoi"
    description = "sliding-mode observer, equivalent output injection (Edwards et al. 2000)"
    linear_reduction = True
    ts_form = "form"
    parameters = MappingProxyType(
        {
            "rho": Param("number", DEFAULT_RHO, positive=True, help="injection gain ρ > sup|f|"),
            "delta": Param("number", DEFAULT_DELTA, positive=True, help="smoothing δ"),
            "form": FORM_PARAM,
            "F": Param("array", help="output gains F_i (rules, inputs, outputs) or (m, p)"),
            "dt": DT_PARAM,
        }
    )
    design_options = DESIGN_OPTIONS

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        from tsfault.design.smo_eoi_lmi import smo_eoi_reason

        return smo_eoi_reason(model)

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        """:func:`~tsfault.design.smo_eoi_lmi.design_smo_eoi`."""
        from tsfault.design.smo_eoi_lmi import design_smo_eoi

        res = design_smo_eoi(model, name=f"{label} SMO-EOI".strip(), **dict(options))
        return Design(res.gains, {"F": res.F}, res)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        if params.get("F") is None:
            raise InvalidValueError(
                "SMO-EOI gets gains but no output gains F (rules, inputs, outputs); give F, or "
                "use design = {alpha = ...} (which designs L_i and F_i together)"
            )
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(plant, model, gains, params.pop("F"), premise_source=source,
                   name=name, **params)  # fmt: skip

    @classmethod
    def default(cls, plant, model, scenario):
        """LMI design at the largest certified α <= ``default_alpha_zero`` (the back-off
        search); ρ = 30 and
        δ = max(1e-2, dt · ρ · max_i ‖F_i C B_i‖) (chattering ratio ≤ 1 at the scenario's
        step); nonlinear form, premises measured."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        from tsfault.design.smo_eoi_lmi import chatter_ratio

        d = default_design(lambda o: cls.design(plant, model, {}, o, label="default"),
                           default_alpha_zero(model))  # fmt: skip
        dt = float(scenario.dt) if scenario is not None else DEFAULT_DT
        F = d.params["F"]
        delta = max(DEFAULT_DELTA, chatter_ratio(model, F, DEFAULT_RHO, 1.0, dt))
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state", F=F,
                        rho=DEFAULT_RHO, delta=delta, dt=dt)  # fmt: skip
        return with_choice(est, d)

    def __post_init__(self) -> None:
        from tsfault.design.smo_eoi_lmi import smo_eoi_reason

        reason = smo_eoi_reason(self.model)
        if reason is not None:
            raise NotApplicableError(reason)
        init_observer(self)
        L, m, p = self.model.n_rules, self.model.n_inputs, self.model.n_outputs
        F = np.asarray(self.F, dtype=float)
        if F.shape == (m, p):
            F = np.repeat(F[None], L, axis=0)
        object.__setattr__(self, "F", check_matrix("output gains F", F, (L, m, p)))
        object.__setattr__(self, "rho", positive("rho", self.rho))
        object.__setattr__(self, "delta", positive("delta", self.delta))
        object.__setattr__(self, "dt", positive("dt", self.dt))
        check_form(self.form)
        k = self.chatter_ratio()
        if not k < 2.0:
            warnings.warn(
                f"SMO-EOI with rho = {self.rho:g}, delta = {self.delta:g}, dt = {self.dt:g}: "
                f"dt·ρ·max_i ||F_i C B_i|| / δ = {k:.4g} >= 2, so fixed-step explicit "
                f"integration chatters in the boundary layer; use delta >= "
                f"{self.delta * k / 2.0:.4g}, a smaller rho or a smaller step (and set dt to it)",
                ChatterWarning,
                stacklevel=4,
            )

    def chatter_ratio(self) -> float:
        """``dt · ρ · max_i ‖F_i C B_i‖ / δ`` (explicit Euler needs < 2)."""
        from tsfault.design.smo_eoi_lmi import chatter_ratio

        return chatter_ratio(self.model, self.F, self.rho, self.delta, self.dt)

    def check_step(self, dt: float, method: str) -> tuple[str | None, str | None]:
        """``(None, warning)`` if the boundary layer's gain ``ρ/δ`` is unstable under the fixed
        step ``dt`` of ``method`` (ratio ≥ 2 Euler, 2.785 RK4): it chatters rather than
        diverges (ν saturates at ρ), so this warns; the simulate-time twin of the build-time
        check (same protocol as the derivative estimators' ``check_step``)."""
        from tsfault.design.smo_eoi_lmi import chatter_ratio

        limit = STEP_LIMIT.get(method)
        k = chatter_ratio(self.model, self.F, self.rho, self.delta, float(dt))
        if limit is None or k < limit:
            return None, None
        return None, (
            f"SMO-EOI with rho = {self.rho:g}, delta = {self.delta:g}: dt·ρ·max_i ||F_i C B_i|| "
            f"||C B_i|| / δ = {k:.4g} >= {limit:.4g} at dt = {dt:g} ({method}): the injection "
            f"chatters in the boundary layer; use delta >= {self.delta * k / limit:.4g}"
        )

    def applicability(self, plant) -> str | None:
        return plant_mismatch(self.plant, plant) if self.form == "nonlinear" else None

    def certificate(self, result=None) -> str:
        from tsfault.design.smo_eoi_lmi import SmoEoiDesign

        C = self.model.C[0]
        eig = max(
            float(np.max(np.linalg.eigvals(self.model.A[i] - self.gains[i] @ C).real))
            for i in range(self.model.n_rules)
        )
        lines = [result.summary()] if isinstance(result, SmoEoiDesign) else [
            "given gains L_i and F_i: no LMI certificate (design them to get one)"
        ]  # fmt: skip
        k = self.chatter_ratio()
        lines.append(
            f"  {self.form} form; rho = {self.rho:g}, delta = {self.delta:g}; max Re eig(A_i - "
            f"L_i C) = {eig:.4g}; chattering check dt·ρ·max||F_i C B_i||/δ = {k:.3g} "
            f"{'<' if k < 2 else '>='} 2 at dt = {self.dt:g}"
        )
        return "\n".join(lines)

    def injection(self, ey: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Reference (numpy) ``ν`` (m,) for one output error ``e_y`` (p,) and weights ``h``."""
        s = np.tensordot(np.asarray(h, float), self.F, axes=1) @ np.asarray(ey, float)
        return -self.rho * s / (np.linalg.norm(s) + self.delta)

    # -- code -----------------------------------------------------------------------------
    def emit_fault_estimate(self, w: CodeWriter, dims: Dims) -> None:
        m, p, L, at = dims.m, dims.p, dims.L, w.at
        ey = emit_output_error(w, dims, self, "eoi_")
        F = w.param("eoi_F", self.F)
        rd = w.param("eoi_rd", [self.rho, self.delta])
        s = w.work("eoi_s", m)
        h = Names.h
        w.comment("equivalent output injection ν = −ρ F(z) e_y / (‖F(z) e_y‖ + δ), f̂ = ν")
        w.line(f"for a in range({m}):")
        w.line("    acc = 0.0")
        w.line(f"    for i in range({L}):")
        w.line(f"        if {at(h, 'i')} != 0.0:")
        w.line(f"            for jj in range({p}):")
        w.line(f"                acc += {at(h, 'i')} * {at(F, 'i', 'a', 'jj')} * {at(ey, 'jj')}")
        w.line(f"    {at(s, 'a')} = acc")
        w.line("eoi_n2 = 0.0")
        w.line(f"for a in range({m}):")
        w.line(f"    eoi_n2 += {at(s, 'a')} * {at(s, 'a')}")
        w.line(f"eoi_den = math.sqrt(eoi_n2) + {at(rd, 1)}")
        w.line(f"for a in range({m}):")
        w.line(f"    {at(Names.muhat, 'a')} = -{at(rd, 0)} * {at(s, 'a')} / eoi_den")

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        ey = "eoi_ey"  # written by emit_fault_estimate in the same evaluation
        if ey not in w.names:
            ey = emit_output_error(w, dims, self, "eoi_")
        w.comment(f"SMO-EOI observer, {self.form} form")
        emit_predictor(w, dims, self, ey, "eoi_")
