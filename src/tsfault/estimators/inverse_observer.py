"""Strategy 2: the T–S fuzzy observer integrated with the inverse system (paper §4).

Two forms, both with the derivative filter (45) of time constant ``τ`` and order
``a = max r_j``:

* :class:`TSInverseObserver` — Theorem 4, (52)–(53):
  ``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (ŷ − y) + B_i μ̂]``,
  ``μ̂ = Σ h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂) − u`` (with the typo of (53) corrected: the
  printed ``^{-1}`` on the vector of filtered derivatives is a minus sign).
* :class:`NonlinearInverseObserver` — Remark 4: ``x̂' = f(x̂, u + μ̂) − Σ h_i K_i (ŷ − y)``,
  ``μ̂ = g^{-1}(x̂, y, y_e', …, y_e^{(a)}) − u``, with ``g^{-1}`` from the plant's Lie
  derivatives (:func:`tsfault.inverse.nonlinear.nonlinear_inverse`).

The gains ``K_i`` are those of (56): ``Σ_i Σ_j h_i h_j (Ā_i − K_i C_j)`` stable; see
:mod:`tsfault.design.observer_gains`.

With more outputs than inputs (p > m), ``inverse_outputs`` chooses the outputs the inverse
uses (at least m); without a choice the inverse is the left inverse (51+) of every output
(:mod:`tsfault.inverse.linear`). The observer injects every output either way (``K_i`` is
(n, p)).

The disturbance inputs ``d`` of a plant that has some are unknown to both forms (their model
is the plant at ``d = 0``); the nonlinear form takes ``disturbance = "known"`` for a measured
``d``: its observer runs ``f(x̂, v̂, d)`` and its inverse reads ``d``
(:func:`~tsfault.inverse.nonlinear.nonlinear_inverse` with ``known_disturbances``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar, cast

import numpy as np

from tsfault.errors import InvalidValueError, TsfaultError
from tsfault.estimators.base import (
    INVERSE_OUTPUTS,
    INVERSE_OUTPUTS_KEY,
    Design,
    Dims,
    Estimator,
    Names,
    Param,
    inverse_output_indices,
)
from tsfault.estimators.derivative import (
    DERIVATIVE_PARAMS,
    FilteredDerivatives,
    derivative_fields,
)
from tsfault.estimators.luenberger import (
    LMI_DESIGN_OPTIONS,
    PremiseSource,
    check_text,
    default_alpha,
    default_design,
    emit_gain_injection,
    emit_ts_observer,
    init_observer,
    lmi_gains,
    with_choice,
)
from tsfault.estimators.reconstruction import NonlinearReconstruction, TSInverseReconstruction
from tsfault.inverse.linear import TSInverse, ts_inverse
from tsfault.inverse.memo import inverse_of
from tsfault.inverse.nonlinear import NonlinearInverse
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

TAU = MappingProxyType(
    {
        "tau": Param("number", 0.005, positive=True, help="filter (45) time constant, s"),
        **DERIVATIVE_PARAMS,
        INVERSE_OUTPUTS_KEY: INVERSE_OUTPUTS,
    }
)
#: ``disturbance`` of the nonlinear form: are the plant's disturbance inputs known?
KNOWN = MappingProxyType(
    {
        "disturbance": Param(
            "choice",
            "unknown",
            choices=("unknown", "known"),
            help="unknown: the model at d = 0 (default); known: the observer and the inverse "
            "read the measured d(t) (held constant in the Lie derivatives)",
        )
    }
)


def design_56(model: TSModel, options, label: str, outputs=None) -> Design:
    """LMI gains for (56), ``Ā_i − K_i C_j`` with ``Ā_i`` of the T–S inverse (50)-(51) on
    ``outputs`` (every output if ``None``); ``C_j`` has every output (all are injected)."""
    res = lmi_gains(ts_inverse(model, outputs=outputs).A_bar, model.C, options, f"{label} (56)")
    return Design(res.gains, {}, res)


def default_56(cls, plant, model):
    """The default tuning of strategy 2: LMI gains for (56) by
    :func:`~tsfault.estimators.luenberger.default_design` from the
    :func:`~tsfault.estimators.luenberger.default_alpha` of ``(Ā_i, C_i)``, τ = 5 ms, the
    filter (45), premises measured."""
    alpha = default_alpha(ts_inverse(model).A_bar, model.C)
    d = default_design(lambda o: design_56(model, o, "default"), alpha)
    est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state", tau=0.005)
    return with_choice(est, d)


def certificate_56(
    model: TSModel, gains, result, inverse: TSInverse | None = None, outputs=None
) -> str:
    """The T–S inverse's relative degree and conditioning (on ``outputs``, or the inverse's),
    the outputs it uses when it does not use all as a square system, and the (56)
    certificate."""
    try:
        inv = inverse if inverse is not None else ts_inverse(model, outputs=outputs)
    except TsfaultError as exc:
        return f"T–S inverse (47)-(51) does not exist: {exc}"
    used = ""
    if inv.left or len(inv.outputs) < model.n_outputs:
        kind = "left inverse (51+)" if inv.left else "inverse (51)"
        used = f"; {kind} of outputs {[j + 1 for j in inv.outputs]} of {model.n_outputs}"
    head = (
        f"T–S inverse (47)-(51) of {model.name or 'the model'}: vector relative degree "
        f"r = {inv.r}; cond D_i = {', '.join(f'{c:.3g}' for c in inv.cond)}{used}"
    )
    text = check_text(inv.A_bar, model.C, gains, result)
    return head + "\n" + (text if result is not None else "given gains:\n" + text)


class Strategy2Gains:
    """What both forms of strategy 2 share: the parameters, the LMI design for (56) and the
    default tuning."""

    parameters: ClassVar[Mapping[str, Param]] = TAU
    design_options: ClassVar[Mapping[str, Param]] = LMI_DESIGN_OPTIONS
    #: ``tsfault tune``: (kind, low, high) per TOML key (``design.*``: [estimator.design])
    search_space: ClassVar[Mapping[str, tuple]] = MappingProxyType(
        {"tau": ("log", 5e-4, 5e-2), "derivative": ("derivative",),
         "design.alpha": ("log", 0.05, 20.0)}
    )  # fmt: skip

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        return design_56(model, options, label, params.get("inverse_outputs"))

    @classmethod
    def default(cls, plant, model, scenario):
        return default_56(cls, plant, model)


@dataclass(frozen=True)
class TSInverseObserver(Strategy2Gains, FilteredDerivatives, Estimator):
    """Strategy 2 in the T–S form (52)–(53); gains (L, n, p)."""

    model: TSModel
    gains: np.ndarray
    tau: float = 0.005
    inverse: TSInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s2-ts"
    derivative_kind: str = "filter"
    derivative_params: tuple[tuple[str, float], ...] = ()
    inverse_outputs: tuple[int, ...] | None = None
    tunables = ("gains", "tau")
    kind = "s2-ts"
    description = "strategy 2, T–S form (52)-(53)"
    linear_reduction = True
    ts_form = True

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        try:
            ts_inverse(model, outputs=(params or {}).get("inverse_outputs"))
        except TsfaultError as exc:
            return str(exc)
        return None

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        derivative_fields(params)
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(model, gains, premise_source=source, name=name, **params)

    def certificate(self, result=None) -> str:
        return certificate_56(self.model, self.gains, result, self.inverse)

    def __post_init__(self) -> None:
        init_observer(self, with_tau=True)
        self.check_derivative()
        object.__setattr__(self, "inverse_outputs", inverse_output_indices(self.inverse_outputs))
        if self.inverse is None:
            inverse = ts_inverse(self.model, outputs=self.inverse_outputs)
            object.__setattr__(self, "inverse", inverse)

    @property
    def reconstruction(self) -> TSInverseReconstruction:
        # __post_init__ sets the inverse when none was given
        return TSInverseReconstruction(cast(TSInverse, self.inverse))

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        emit_ts_observer(w, dims, self.model, self.gains, with_fault=True)


@dataclass(frozen=True)
class NonlinearInverseObserver(Strategy2Gains, FilteredDerivatives, Estimator):
    """Strategy 2 in the nonlinear form of Remark 4.

    ``model`` supplies the weights ``h_i`` that blend the gains (L, n, p); ``plant`` supplies
    ``f``, ``h`` and the inverse ``g^{-1}``.
    """

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    tau: float = 0.005
    inverse: NonlinearInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s2"
    output_map = "plant"  # predicts y by the plant's h (carries output offsets)
    derivative_kind: str = "filter"
    derivative_params: tuple[tuple[str, float], ...] = ()
    inverse_outputs: tuple[int, ...] | None = None
    disturbance: str = "unknown"
    tunables = ("gains", "tau")
    kind = "s2"
    description = "strategy 2, nonlinear form (Remark 4)"
    linear_reduction = True

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        """The nonlinear inverse (37)-(40) the observer runs."""
        params = params or {}
        try:
            inverse_of(plant, outputs=params.get("inverse_outputs"),
                       known_disturbances=params.get("disturbance") == "known")  # fmt: skip
        except TsfaultError as exc:
            return str(exc)
        return None

    @classmethod
    def design_applies_to(cls, plant, model, params=None) -> str | None:
        """The T–S inverse (47)-(51) whose ``Ā_i`` the gain design (56) needs."""
        try:
            ts_inverse(model, outputs=(params or {}).get("inverse_outputs"))
        except TsfaultError as exc:
            return str(exc)
        return None

    parameters = MappingProxyType({**TAU, **KNOWN})

    @property
    def known_disturbance(self) -> bool:
        """The observer and the inverse read the plant's disturbance inputs ``d(t)``."""
        return self.disturbance == "known"

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        """Raises NotApplicableError (from the nonlinear inverse) if the plant has none."""
        derivative_fields(params)
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(plant, model, gains, premise_source=source, name=name, **params)

    def certificate(self, result=None) -> str:
        return certificate_56(self.model, self.gains, result, outputs=self.inverse_outputs)

    def __post_init__(self) -> None:
        init_observer(self, with_tau=True)
        self.check_derivative()
        object.__setattr__(self, "inverse_outputs", inverse_output_indices(self.inverse_outputs))
        if self.disturbance not in ("unknown", "known"):
            raise InvalidValueError(
                f"disturbance = {self.disturbance!r}; expected 'unknown' or 'known'"
            )
        if self.inverse is None:
            inverse = inverse_of(
                self.plant, outputs=self.inverse_outputs, known_disturbances=self.known_disturbance
            )
            object.__setattr__(self, "inverse", inverse)

    @property
    def reconstruction(self) -> NonlinearReconstruction:
        # __post_init__ sets the inverse when none was given
        return NonlinearReconstruction(cast(NonlinearInverse, self.inverse))

    def applicability(self, plant) -> str | None:
        own = self.plant
        if (own.state_names, own.input_names, own.n_outputs) != (
            plant.state_names,
            plant.input_names,
            plant.n_outputs,
        ):
            return (
                f"the nonlinear observer's model {own.name!r} has states {own.state_names}, "
                f"inputs {own.input_names} and {own.n_outputs} output(s); the plant "
                f"{plant.name!r} has {plant.state_names}, {plant.input_names} and "
                f"{plant.n_outputs}"
            )
        return None

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        """Remark 4: ``x̂' = f(x̂, u + μ̂) − Σ h_i K_i (h(x̂) − y)`` on the estimator's own model
        (``f(x̂, u + μ̂, d)`` with the measured ``d`` for ``disturbance = "known"``)."""
        n, m, p = dims.n, dims.m, dims.p
        at = w.at
        K = w.param("obs_K", self.gains)
        innov = w.work("obs_innov", p)
        fx = w.work("obs_fx", n)
        xin = [at(Names.xs, b) for b in range(n)]
        w.comment("observer of Remark 4 on its own model of f and h")
        w.tape(self.plant.h_tape(), "eh_", xin, [at(innov, j) for j in range(p)])
        for j in range(p):
            w.line(f"{at(innov, j)} -= {at(Names.y, j)}")
        vin = [f"{at(Names.u, a)} + {at(Names.muhat, a)}" for a in range(m)]
        tape = self.plant.f_tape()
        if self.known_disturbance:
            tape = self.plant.f_known_tape()
            vin += [at(Names.dist, k) for k in range(self.plant.n_disturbances)]
        w.tape(tape, "ef_", xin + vin, [at(fx, r) for r in range(n)])
        emit_gain_injection(w, dims, K, innov, fx)
