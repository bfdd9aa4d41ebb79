"""The ``[estimator]`` table: which observer, its gains (given or designed) and parameters.

``kind``: ``none``, ``luenberger`` (no fault estimate), ``s2`` (strategy 2, Remark 4 form),
``s2-ts`` (strategy 2, T–S form (52)–(53)), ``s1`` (strategy 1, sliding-mode observer
(20)–(24) with the nonlinear inverse). Gains: ``gains = [...]`` (L, n, p) or (n, p), or
``[estimator.design]`` with ``alpha`` (and ``margin``, ``max_gain_norm``, ``cond_weight``;
for ``s1`` also ``method = "relaxed" | "theorem1"`` and ``sliding_rate``):

* luenberger: LMI gains for ``A_i - K_i C_j`` (common P, decay alpha);
* s2, s2-ts: LMI gains for (56), ``Ā_i - K_i C_j`` (as the built-in cases);
* s1: :func:`~tsfault.design.smo_gains.design_relaxed` (a stated deviation from Theorem 1,
  ``F_i = (C_i B_i)^+`` unless F is given) or :func:`~tsfault.design.smo_gains.design_theorem1`.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsfault.cases import format_design
from tsfault.config.reader import Section
from tsfault.design.observer_gains import DesignResult, check_gains, design_observer_gains
from tsfault.design.smo_gains import check_theorem1, design_relaxed, design_theorem1
from tsfault.errors import ConfigError, TsfaultError
from tsfault.estimators.inverse_observer import NonlinearInverseObserver, TSInverseObserver
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.estimators.rsmo import SlidingModeObserver
from tsfault.inverse.linear import TSInverse, ts_inverse
from tsfault.inverse.nonlinear import NonlinearInverse, nonlinear_inverse, rank_CB
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

KINDS = ("none", "luenberger", "s2", "s2-ts", "s1")
_COMMON = ("kind", "name", "gains", "design", "premise_source")
ESTIMATOR_KEYS = {
    "none": ("kind",),
    "luenberger": _COMMON,
    "s2": (*_COMMON, "tau"),
    "s2-ts": (*_COMMON, "tau"),
    "s1": (*_COMMON, "tau", "F", "rho", "eta", "beta", "combination", "boundary_layer"),
}
DESIGN_KEYS = ("alpha", "margin", "max_gain_norm", "cond_weight")
S1_DESIGN_KEYS = ("alpha", "margin", "max_gain_norm", "method", "sliding_rate")
#: Defaults of strategy 1: the working variant "s1" of the built-in cases (β = 0.5, one blended
#: observer), not the published β = 10 and local observers, which diverge (docs/paper-notes.md).
S1_DEFAULTS = {"rho": 5.0, "eta": 0.1, "beta": 0.5, "combination": "blended"}
DEFAULT_TAU = 0.005
KIND_TEXT = {
    "luenberger": "T–S Luenberger observer (no fault estimate)",
    "s2": "strategy 2, nonlinear form (Remark 4)",
    "s2-ts": "strategy 2, T–S form (52)-(53)",
    "s1": "strategy 1, sliding-mode observer (20)-(24) + nonlinear inverse",
}


@dataclass(frozen=True, eq=False)
class EstimatorSpec:
    """What ``[estimator]`` asks for, validated (gains given, or a design to run)."""

    kind: str
    name: str
    gains: np.ndarray | None
    design: Mapping[str, Any] | None
    tau: float
    premise_source: str
    F: np.ndarray | None = None
    rho: Any = 5.0
    eta: float = 0.1
    beta: float = 0.5
    combination: str = "blended"
    boundary_layer: float = 0.0
    nonlinear: NonlinearInverse | None = None
    ts_inv: TSInverse | None = None


def _gains(sec: Section, L: int, n: int, p: int) -> np.ndarray:
    g = sec.array("gains")
    if g.shape == (n, p):
        g = np.repeat(g[None], L, axis=0)
    if g.shape != (L, n, p):
        raise sec.fail(
            f"gains has shape {g.shape}; expected ({L}, {n}, {p}) = (rules, states, outputs) "
            f"or ({n}, {p}) for every rule"
        )
    return g


def _sliding(sec: Section, L: int, p: int) -> np.ndarray:
    F = sec.array("F")
    if F.ndim <= 1 and p == 1:
        if F.size not in (1, L):
            raise sec.fail(f"F has shape {F.shape}; expected a number, ({L},) or ({L}, q, {p})")
        F = np.broadcast_to(F.reshape(-1), (L,)).reshape(L, 1, 1).copy()
    elif F.ndim == 2:
        F = np.repeat(F[None], L, axis=0)
    if F.ndim != 3 or F.shape[0] != L or F.shape[2] != p:
        raise sec.fail(
            f"F has shape {F.shape}; expected ({L}, q, {p}) = (rules, sliding rows, outputs) "
            f"or (q, {p}) for every rule"
        )
    return F


def _applicable(sec: Section, fn: Callable[[], Any], kind: str) -> Any:
    try:
        return fn()
    except TsfaultError as exc:
        raise sec.error(
            f"[estimator] kind = {kind!r} does not apply to this plant: {exc}"
        ) from None


def parse_estimator(
    sec: Section | None, plant: NonlinearPlant, model: TSModel | None
) -> EstimatorSpec | None:
    if sec is None:
        return None
    kind = sec.string("kind", choices=KINDS, hint="none, luenberger, s2, s2-ts or s1")
    sec.check_keys(ESTIMATOR_KEYS[kind], why=f" with kind = {kind!r}")
    if kind == "none":
        return None
    if model is None:
        raise sec.error(
            f"[estimator] kind = {kind!r} needs a T–S model: add a [ts] table (and [[premise]] "
            "unless method = 'sector')"
        )
    L, n, p = model.n_rules, model.n_states, model.n_outputs
    has_g, has_d = sec.has("gains"), sec.has("design")
    if has_g == has_d:
        raise sec.fail(
            "needs exactly one of 'gains' (an array (rules, states, outputs)) and 'design' "
            "(e.g. design = {alpha = 1.0})" + ("; found both" if has_g else "")
        )
    gains = _gains(sec, L, n, p) if has_g else None
    design = None
    if has_d:
        d = sec.table("design")
        d.check_keys(S1_DESIGN_KEYS if kind == "s1" else DESIGN_KEYS)
        design = {"alpha": d.number("alpha", 0.5, minimum=0.0)}
        design["margin"] = d.number("margin", 1e-3, positive=True)
        if d.has("max_gain_norm"):
            design["max_gain_norm"] = d.number("max_gain_norm", positive=True)
        if kind == "s1":
            design["method"] = d.string("method", "relaxed", choices=("relaxed", "theorem1"))
            if d.has("sliding_rate"):
                design["sliding_rate"] = d.number("sliding_rate", positive=True)
        else:
            design["cond_weight"] = d.number("cond_weight", 1e-3, positive=True)
        design = types.MappingProxyType(design)
    premise_source = sec.string("premise_source", "state", choices=("state", "estimate"))
    name = sec.string("name", kind)
    tau = sec.number("tau", DEFAULT_TAU, positive=True) if kind != "luenberger" else DEFAULT_TAU
    spec: dict[str, Any] = {}
    if kind == "s1":
        _applicable(sec, lambda: rank_CB(model, require=True), kind)
        if sec.has("F"):
            spec["F"] = _sliding(sec, L, p)
        elif has_g:
            raise sec.fail(
                "gives gains but no sliding matrices F (rules, q, outputs); give F, or use "
                "design = {alpha = ...} (which takes F_i = (C_i B_i)^+)"
            )
        rho = sec.array("rho", np.array(S1_DEFAULTS["rho"]))
        if rho.shape not in ((), (1,), (L,)) or np.any(rho < 0):
            raise sec.fail(f"rho is {rho.tolist()}; expected a number >= 0 or {L} of them")
        spec["rho"] = float(rho) if rho.ndim == 0 else rho
        spec["eta"] = sec.number("eta", S1_DEFAULTS["eta"], minimum=0.0, below=1.0)
        spec["beta"] = sec.number("beta", S1_DEFAULTS["beta"], positive=True)
        spec["combination"] = sec.string(
            "combination", S1_DEFAULTS["combination"], choices=("local", "blended")
        )
        spec["boundary_layer"] = sec.number("boundary_layer", 0.0, minimum=0.0)
    if kind in ("s1", "s2"):
        spec["nonlinear"] = _applicable(sec, lambda: nonlinear_inverse(plant), kind)
    if kind == "s2-ts" or (kind == "s2" and has_d):
        spec["ts_inv"] = _applicable(sec, lambda: ts_inverse(model), kind)
    return EstimatorSpec(
        kind=kind,
        name=name,
        gains=gains,
        design=design,
        tau=tau,
        premise_source=premise_source,
        **spec,
    )


@dataclass(frozen=True, eq=False)
class BuiltEstimator:
    estimator: Any
    gains_note: str
    report: Callable[[], str]


def _design(spec: EstimatorSpec, model: TSModel, sec: Section, name: str):
    """``(gains, F, result)`` of the design ``spec.design``; ConfigError if it fails."""
    d = dict(spec.design)
    hint = (
        "lower [estimator.design] alpha (or margin), raise max_gain_norm, or give the gains"
        if spec.kind != "s1" or d.get("method") == "relaxed"
        else "use method = 'relaxed', or give gains and F"
    )
    try:
        if spec.kind == "luenberger":
            res = design_observer_gains(model.A, model.C, name=f"{name}: A_i - K_i C_j", **d)
            return res.gains, None, res
        if spec.kind in ("s2", "s2-ts"):
            inv = spec.ts_inv
            res = design_observer_gains(inv.A_bar, model.C, name=f"{name} (56)", **d)
            return res.gains, None, res
        method = d.pop("method")
        if method == "relaxed":
            d.pop("sliding_rate", None)
            res = design_relaxed(model, F=spec.F, **d)
        else:
            d.pop("max_gain_norm", None)
            res = design_theorem1(model, F=spec.F, **d)
        return res.gains, res.F, res
    except TsfaultError as exc:
        raise sec.error(f"[estimator.design] failed: {exc}. To change: {hint}") from None


def build_estimator(
    spec: EstimatorSpec, plant: NonlinearPlant, model: TSModel, sec: Section, name: str
) -> BuiltEstimator:
    """The estimator of ``spec``: gains designed if asked, objects constructed."""
    if spec.gains is not None:
        gains, F, result = spec.gains, spec.F, None
        note = "given"
    else:
        gains, F, result = _design(spec, model, sec, name)
        note = f"designed, alpha = {spec.design['alpha']:g}"
        if spec.kind == "s1":
            note += f" ({spec.design['method']})"
    try:
        if spec.kind == "luenberger":
            est = TSLuenbergerObserver(
                model, gains, premise_source=spec.premise_source, name=spec.name
            )
        elif spec.kind == "s2":
            est = NonlinearInverseObserver(
                plant,
                model,
                gains,
                tau=spec.tau,
                inverse=spec.nonlinear,
                premise_source=spec.premise_source,
                name=spec.name,
            )
        elif spec.kind == "s2-ts":
            est = TSInverseObserver(
                model,
                gains,
                tau=spec.tau,
                inverse=spec.ts_inv,
                premise_source=spec.premise_source,
                name=spec.name,
            )
        else:
            est = SlidingModeObserver(
                plant,
                model,
                gains,
                F,
                rho=spec.rho,
                eta=spec.eta,
                beta=spec.beta,
                tau=spec.tau,
                boundary_layer=spec.boundary_layer,
                combination=spec.combination,
                inverse=spec.nonlinear,
                premise_source=spec.premise_source,
                name=spec.name,
            )
    except ConfigError:
        raise
    except TsfaultError as exc:
        raise sec.wrap(exc) from None
    return BuiltEstimator(est, note, lambda: _report(spec, model, gains, F, result))


def _report(spec: EstimatorSpec, model: TSModel, gains, F, result) -> str:
    lines = [f"estimator {spec.name!r}: {KIND_TEXT[spec.kind]}"]
    if spec.kind == "luenberger":
        if isinstance(result, DesignResult):
            lines.append(format_design(result).replace("(56)", "A_i - K_i C_j"))
        else:
            lines.append("given gains: check of A_i - K_i C_j (the matrices of (22), ν = 0)")
            lines.append(check_gains(model.A, model.C, gains).summary())
        return "\n".join(lines)
    if spec.kind in ("s2", "s2-ts"):
        inv = spec.ts_inv
        if inv is None:
            try:
                inv = ts_inverse(model)
            except TsfaultError as exc:
                lines.append(f"T–S inverse (47)-(51) does not exist: {exc}")
                return "\n".join(lines)
        lines.append(
            f"T–S inverse (47)-(51) of {model.name or 'the model'}: vector relative degree "
            f"r = {inv.r}; cond D_i = {', '.join(f'{c:.3g}' for c in inv.cond)}"
        )
        if isinstance(result, DesignResult):
            lines.append(format_design(result))
        else:
            lines.append("given gains:")
            lines.append(check_gains(inv.A_bar, model.C, gains).summary())
        return "\n".join(lines)
    if result is not None:
        if hasattr(result, "deviation"):
            lines.append(f"relaxed design: {result.message}")
            lines.append(
                "  a deviation from Theorem 1: λ_max(A_i^s) <= 0 (29) is not required "
                f"(it {'holds' if result.theorem1_holds else 'fails; see the check below'})"
            )
        else:
            lines.append(f"Theorem 1 design: {result.message}")
    lines.append(
        "Theorem 1 check of the K_i, F_i used (sliding-mode observer (20)-(24)):\n"
        + check_theorem1(model, gains, F).summary()
    )
    return "\n".join(lines)
