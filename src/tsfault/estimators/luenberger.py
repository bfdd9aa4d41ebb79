"""The T–S Luenberger observer, the part both of the paper's strategies share.

``x̂' = Σ_i h_i(z) [A_i x̂ + B_i u − K_i (ŷ − y)]``, ``ŷ = Σ_i h_i(z) C_i x̂`` — (52) without
its fault term ``B_i μ̂``, and the blended form of the local observers (20)–(21) with ``ν = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Literal, cast

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.estimators.affine import emit_blended_constant
from tsfault.estimators.base import Design, Dims, Estimator, Names, Param
from tsfault.model.codegen import CodeWriter
from tsfault.model.ts_model import TSModel

PremiseSource = Literal["state", "estimate"]


def gain_stack(name: str, gains, n_rules: int, rows: int, cols: int) -> np.ndarray:
    """Validate a gain stack of shape (n_rules, rows, cols); a single matrix is repeated."""
    g = np.asarray(gains, dtype=float)
    if g.ndim == 2 and g.shape == (rows, cols):
        g = np.repeat(g[None], n_rules, axis=0)
    if g.shape != (n_rules, rows, cols):
        raise ShapeError(f"{name} has shape {g.shape}; expected ({n_rules}, {rows}, {cols})")
    if not np.all(np.isfinite(g)):
        raise InvalidValueError(f"{name} has non-finite entries")
    g = np.ascontiguousarray(g)
    g.setflags(write=False)
    return g


def check_premise_source(source: str) -> None:
    if source not in ("state", "estimate"):
        raise InvalidValueError(f"premise_source = {source!r}; expected 'state' or 'estimate'")


def positive(name: str, value: float) -> float:
    """``value`` as a float, or InvalidValueError unless it is finite and > 0."""
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InvalidValueError(f"{name} = {value!r}; expected a finite value > 0")
    return v


def init_observer(obs, *, with_tau: bool = False) -> None:
    """Shared checks of the observers' frozen fields: gains (L, n, p), premise source, τ."""
    m = obs.model
    gains = gain_stack("observer gains K", obs.gains, m.n_rules, m.n_states, m.n_outputs)
    object.__setattr__(obs, "gains", gains)
    check_premise_source(obs.premise_source)
    if with_tau:
        object.__setattr__(obs, "tau", positive("filter time constant tau", obs.tau))


#: ``[estimator.design]`` of the LMI designs of ``A_i − K_i C_j`` / (56)
#: (:func:`~tsfault.design.observer_gains.design_observer_gains`).
LMI_DESIGN_OPTIONS = MappingProxyType(
    {
        "alpha": Param("number", 0.5, minimum=0.0, help="decay rate"),
        "margin": Param("number", 1e-3, positive=True),
        "max_gain_norm": Param("number", positive=True),
        "cond_weight": Param("number", 1e-3, positive=True),
    }
)


def lmi_gains(A, C, options, label: str):
    """Gains of a common-Lyapunov LMI design for ``A_i − K_i C_j`` (cvxpy imported lazily)."""
    from tsfault.design.observer_gains import design_observer_gains

    return design_observer_gains(A, C, name=label, **dict(options))


#: Default decay rate of the LMI designs (1/s), capped by :func:`default_alpha`.
DEFAULT_ALPHA = 5.0


def default_alpha(A, C, cap: float = DEFAULT_ALPHA) -> float:
    """The default tuning rule of the LMI designs: decay rate ``cap``, but at most half the
    decay of the slowest mode of any ``(A_i, C_i)`` that no gain moves (a plant zero, for (56)),
    which a common-P design cannot beat. Looks at the model only, never at a fault."""
    from tsfault.design.lmi import undetectable_modes

    slow = [
        -lam.real
        for i in range(A.shape[0])
        for lam, _s, _r in undetectable_modes(A[i], C[i], threshold=-np.inf)
    ]
    return min([cap, *(0.5 * v for v in slow if v > 0)])


def default_design(design, alpha: float, *, label: str = "default") -> Design:
    """``design({"alpha": a})`` at the largest certified ``a <= alpha``
    (:func:`~tsfault.design.backoff.largest_certified`: ``alpha`` if certified, else halved
    until certified, then bisected); the Design carries the :class:`Choice`. NoDesignError
    (with the refusal at α = 0) when no decay rate is certified."""
    from tsfault.design.backoff import largest_certified

    d, choice = largest_certified(lambda a: design({"alpha": a}), alpha, label=label)
    return replace(d, choice=choice)


def with_choice(est, design: Design):
    """``est`` with ``design_choice`` set from the Design's back-off choice (if any)."""
    if design.choice is not None:
        object.__setattr__(est, "design_choice", design.choice.text)
    return est


def check_text(A, C, gains, result) -> str:
    """The design's certificate, or for given gains their numpy check."""
    from tsfault.design.format import format_design
    from tsfault.design.observer_gains import DesignResult, check_gains

    if isinstance(result, DesignResult):
        return format_design(result)
    return check_gains(A, C, gains).summary()


def emit_ts_observer(w: CodeWriter, dims: Dims, model: TSModel, gains, *, with_fault: bool):
    """Source of the T–S observer (52): ``xs' = Σ_i h_i [A_i xs + B_i v − K_i (ŷ − y)]``,
    ``ŷ = Σ_i h_i C_i xs``, with ``v = u + μ̂`` (``with_fault``) or ``u``; rules with
    ``h_i = 0`` skipped; ``+ Σ_i h_i a_i`` for an affine model
    (:mod:`tsfault.estimators.affine`)."""
    n, m, p, L = dims.n, dims.m, dims.p, dims.L
    A = w.param("obs_A", model.A)
    B = w.param("obs_B", model.B)
    C = w.param("obs_C", model.C)
    K = w.param("obs_K", gains)
    v = w.work("obs_v", m)
    innov = w.work("obs_innov", p)
    at, h, xs = w.at, Names.h, Names.xs
    w.comment("T–S observer (52)" + (" with the fault estimate" if with_fault else ""))
    w.line(f"for a in range({m}):")
    extra = at(Names.muhat, "a") if with_fault else "0.0"
    w.line(f"    {at(v, 'a')} = {at(Names.u, 'a')} + {extra}")
    w.line(f"for jj in range({p}):")
    w.line("    acc = 0.0")
    w.line(f"    for i in range({L}):")
    w.line(f"        if {at(h, 'i')} != 0.0:")
    w.line(f"            for b in range({n}):")
    w.line(f"                acc += {at(h, 'i')} * {at(C, 'i', 'jj', 'b')} * {at(xs, 'b')}")
    w.line(f"    {at(innov, 'jj')} = acc - {at(Names.y, 'jj')}")
    w.line(f"for r in range({n}):")
    w.line("    acc = 0.0")
    w.line(f"    for i in range({L}):")
    w.line(f"        if {at(h, 'i')} != 0.0:")
    w.line("            ai = 0.0")
    w.line(f"            for b in range({n}):")
    w.line(f"                ai += {at(A, 'i', 'r', 'b')} * {at(xs, 'b')}")
    w.line(f"            for a in range({m}):")
    w.line(f"                ai += {at(B, 'i', 'r', 'a')} * {at(v, 'a')}")
    w.line(f"            for jj in range({p}):")
    w.line(f"                ai -= {at(K, 'i', 'r', 'jj')} * {at(innov, 'jj')}")
    w.line(f"            acc += {at(h, 'i')} * ai")
    w.line(f"    {at(Names.dxs, 'r')} = acc")
    if model.is_affine:
        w.comment("the affine local models' constant term Σ_i h_i a_i (cancels in the error)")
        emit_blended_constant(w, dims, "obs_a", model.affine, Names.dxs)


def emit_gain_injection(w: CodeWriter, dims: Dims, K: str, innov: str, fx: str) -> None:
    """``dxs = fx − Σ_i h_i K_i innov`` (Remark 4); rules with ``h_i = 0`` skipped."""
    at, h = w.at, Names.h
    w.line(f"for r in range({dims.n}):")
    w.line(f"    acc = {at(fx, 'r')}")
    w.line(f"    for i in range({dims.L}):")
    w.line(f"        if {at(h, 'i')} != 0.0:")
    w.line(f"            for jj in range({dims.p}):")
    w.line(f"                acc -= {at(h, 'i')} * {at(K, 'i', 'r', 'jj')} * {at(innov, 'jj')}")
    w.line(f"    {at(Names.dxs, 'r')} = acc")


@dataclass(frozen=True)
class TSLuenbergerObserver(Estimator):
    """T–S observer with gains ``K_i`` of shape (L, n, p).

    ``premise_source``: ``"state"`` evaluates ``h_i(z)`` on the measured premise variables (the
    paper's assumption in both examples), ``"estimate"`` on ``x̂``.
    """

    model: TSModel
    gains: np.ndarray
    premise_source: PremiseSource = "state"
    name: str = "luenberger"
    tunables = ("gains",)
    search_space = MappingProxyType({})  # no fault estimate: nothing for `tsfault tune`
    kind = "luenberger"
    description = "T–S Luenberger observer (no fault estimate)"
    linear_reduction = True
    ts_form = True
    design_options = LMI_DESIGN_OPTIONS

    def __post_init__(self) -> None:
        init_observer(self)

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        res = lmi_gains(model.A, model.C, options, f"{label}: A_i - K_i C_j")
        return Design(res.gains, {}, res)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(model, gains, premise_source=source, name=name, **params)

    @classmethod
    def default(cls, plant, model, scenario):
        """LMI gains for ``A_i − K_i C_j`` by :func:`default_design`; premises measured."""
        d = default_design(lambda o: cls.design(plant, model, {}, o, label="default"),
                           default_alpha(model.A, model.C))  # fmt: skip
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state")
        return with_choice(est, d)

    def certificate(self, result=None) -> str:
        text = check_text(self.model.A, self.model.C, self.gains, result)
        if result is not None:
            return text.replace("(56)", "A_i - K_i C_j")
        return "given gains: check of A_i - K_i C_j (the matrices of (22), ν = 0)\n" + text

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        emit_ts_observer(w, dims, self.model, self.gains, with_fault=False)

    def rhs(self, xhat, u, y, h) -> np.ndarray:
        """Reference (numpy) evaluation of ``x̂'`` for one set of weights ``h`` (L,)."""
        A, B, C = self.model.blend(h)
        K = np.tensordot(np.asarray(h, float), self.gains, axes=1)
        xhat = np.asarray(xhat, float)
        a = self.model.blend_affine(h)
        return A @ xhat + B @ np.atleast_1d(u) + a - K @ (C @ xhat - np.atleast_1d(y))
