"""``check_report`` (what the file was understood to say) and ``design_report`` (the gains)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from tsfault.config.load import Config, _as_config, build_setup
from tsfault.config.model_error import model_error_lines
from tsfault.config.signals import delta_name
from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.control.pi import PIController
from tsfault.design.lmi import undetectable_modes
from tsfault.errors import TsfaultError
from tsfault.estimators import registry
from tsfault.estimators.applicability import verdicts
from tsfault.inverse.linear import ts_inverse
from tsfault.inverse.memo import inverse_of
from tsfault.inverse.nonlinear import rank_CB
from tsfault.sim.premise_check import output_states
from tsfault.symbolic import budget

MAX_RULES_LISTED = 16


def _count(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def _bounds_text(plant) -> str:
    if plant.bounds is None:
        return "no state bounds declared"
    parts = []
    for s, (lo, hi) in zip(plant.state_names, plant.bounds, strict=True):
        parts.append(
            f"{s} unbounded"
            if math.isinf(lo) and math.isinf(hi)
            else f"{s} in [{lo:.6g}, {hi:.6g}]"
        )
    return ", ".join(parts)


def _model_lines(config: Config) -> list[str]:
    ts = config.ts
    if ts is None:
        return ["T–S model: none (no [ts] table)"]
    model = ts.model
    lines = [
        f"T–S model: {model.name}: {_count(model.n_rules, 'rule')}, premise variables "
        f"{', '.join(model.premise.variables)}"
    ]
    if ts.note:
        lines.append(f"  note: {ts.note}")
    for i in range(min(model.n_rules, MAX_RULES_LISTED)):
        lines.append(f"  rule {i + 1}: IF {model.premise.rule_label(i)}")
    if model.n_rules > MAX_RULES_LISTED:
        lines.append(f"  ... ({model.n_rules - MAX_RULES_LISTED} more)")
    if ts.sector is not None:
        lines.append("  nonlinear terms (sector nonlinearity, exact on the region):")
        lines += ["    " + line for line in ts.sector.summary().splitlines()]
        lines.append(f"    A(z) = {ts.sector.A_z.tolist()}")
        lines.append(f"    B(z) = {ts.sector.B_z.tolist()}")
        lines.append(f"    C(z) = {ts.sector.C_z.tolist()}")
    if ts.linearisation is not None:
        kept = "kept as a_i" if ts.linearisation.kept else "dropped"
        lines.append(f"  Jacobian linearisation (affine terms {kept}):")
        lines += ["    " + line for line in ts.linearisation.summary().splitlines()]
    elif model.is_affine:
        affine = cast(np.ndarray, model.affine)  # TSModel.__post_init__ fills it in
        lines.append(f"  affine terms a_i: {np.array2string(affine, precision=4)}")
    lines += model_error_lines(config)
    return lines


def _strategy_lines(config: Config) -> list[str]:
    plant, model = config.plant, config.model
    m = plant.n_inputs
    lines = []
    nl = None
    chosen = config.estimator.params.get("inverse_outputs") if config.estimator else None
    if chosen is not None:
        names = ", ".join(cast(tuple[str, ...], plant.output_names)[j] for j in chosen)
        lines.append(f"inverse outputs (chosen in [estimator]): {names}")
    elif plant.n_outputs > m:
        lines.append(
            f"inverse outputs: all {plant.n_outputs} outputs for m = {m} input(s): the left "
            "inverse v = D^+ (y^(r) - Γ x) (choose some with inverse_outputs in [estimator])"
        )
    try:
        nl = inverse_of(plant, outputs=chosen)  # its steps time themselves; memoised
        lines.append(
            f"relative degree (plant, Lie derivatives): r = {nl.relative_degree}; smallest "
            f"singular value of the decoupling matrix D(x) on the region "
            f"{nl.min_singular_value:.4g}"
        )
    except TsfaultError as exc:
        lines.append(f"relative degree (plant): no inverse system: {exc}")
    inv = None
    if model is not None:
        try:
            with budget.step("T–S inverse", symbolic=False):
                inv = ts_inverse(model, outputs=chosen)
            lines.append(
                f"relative degree (T–S rules): r = {inv.r} in every rule; cond D_i = "
                f"{', '.join(f'{c:.3g}' for c in inv.cond)}"
            )
        except TsfaultError as exc:
            lines.append(f"relative degree (T–S rules): {exc}")
        lines.append(
            f"rank(C_i B_i): {rank_CB(model, require=False)} (smallest over the rules; m = {m})"
        )
    with budget.step("rank(CB) of the plant"):
        rank = rank_CB(plant, require=False)
    lines.append(f"rank(CB) of the plant on the region: {rank}")
    lines.append("strategies (the applicability rule tsfault bench uses):")
    if model is None:
        lines.append("  every estimator needs a T–S model: add [ts]")
        return lines
    own = config.estimator.params if config.estimator else {}
    kind_of = config.estimator.kind if config.estimator else None
    found = verdicts(plant, model, {kind_of: own} if kind_of else None)
    for kind, reason in found.items():
        label = _LABELS.get(kind, f"{kind} ({registry.description(kind)})")
        if reason is not None:
            lines.append(f"  {label}: NOT applicable: {reason}")
            continue
        detail = {
            "luenberger": f" ({registry.description('luenberger')})",
            "s1": f": rank(C_i B_i) = m = {m} (relative degree 1) and the nonlinear inverse "
            "exists",
            "s2": f": inverse with r = {nl.relative_degree}" if nl is not None else "",
            "s2-ts": f": common r = {inv.r}" if inv is not None else "",
        }.get(kind, "")
        lines.append(f"  {label}: applicable{detail}")
        if kind == "s2-ts" and inv is not None:
            lines += _zero_dynamics_lines(inv, model)
    return lines


_LABELS = {
    "luenberger": "luenberger",
    "s1": "s1 (strategy 1)",
    "s2": "s2 (strategy 2, Remark 4)",
    "s2-ts": "s2-ts (strategy 2, (52)-(53))",
}


def _zero_dynamics_lines(inv, model) -> list[str]:
    slow = []
    for i in range(inv.n_rules):
        for lam, _s, _r in undetectable_modes(inv.A_bar[i], model.C[i], threshold=-np.inf):
            slow.append((lam.real, i + 1, lam))
    if not slow:
        return ["    every mode of Ā_i is observable: any decay rate alpha is reachable"]
    re, rule, lam = max(slow, key=lambda t: t[0])
    lam = f"{lam.real:.4g}" if abs(lam.imag) < 1e-12 * max(1.0, abs(lam)) else f"{lam:.4g}"
    verdict = (
        "non-minimum phase: no gain makes (56) stable"
        if re >= 0
        else f"a designed decay rate alpha must stay below {-re:.4g}"
    )
    return [
        f"    modes of Ā_i that no gain moves (plant zeros): slowest λ = {lam} "
        f"(rule {rule}); {verdict}"
    ]


def _setup_lines(config: Config) -> list[str]:
    sc = config.scenario
    lines = []
    est = config.estimator
    if est is None:
        lines.append("estimator: none")
    else:
        gains = (
            f"given gains {tuple(est.gains.shape)}"
            if est.gains is not None
            else "gains designed by "
            + ", ".join(f"{k} = {v}" for k, v in cast(Mapping[str, Any], est.design).items())
        )
        lines.append(
            f"estimator: {est.kind} ({registry.description(est.kind)}), {gains}, premise from "
            f"{est.premise_source}" + (f", tau = {est.tau:g}" if est.tau is not None else "")
        )
        model = config.model
        unmeasured = (
            [v for v in model.premise.variables if output_states(config.plant, [v]) is None]
            if est.premise_source == "state" and model is not None and model.n_rules > 1
            else []
        )  # only the variables whose states no output measures (sin(x1)/x1 is fine if y = x1)
        if unmeasured:
            lines.append(
                f"  WARNING: the premise variable(s) {unmeasured} use states that no output "
                "measures, but premise_source = 'state' takes them from the true "
                "state (a simulation can, a real system cannot): set premise_source = "
                "'estimate', or measure those states (tsfault estimate on a log without them "
                "falls back to the estimate)"
            )
    ctrl = config.controller
    if ctrl is None:
        lines.append("controller: none (u = 0)")
    elif isinstance(ctrl, PDCController):
        lines.append(f"controller: PDC, gains {tuple(ctrl.gains.shape)}, on the {ctrl.feedback}")
    elif isinstance(ctrl, ExpressionController):
        law = "; ".join(
            f"{u} = {e}" for u, e in zip(config.plant.input_names, ctrl.exprs, strict=True)
        )
        lines.append(f"controller: expression on the {ctrl.feedback}: {law[:400]}")
    elif isinstance(ctrl, PIController):
        track = ", ".join(
            f"{cast(tuple[str, ...], config.plant.output_names)[j]} -> {r}"
            for j, r in zip(ctrl.outputs, ctrl.reference, strict=True)
        )
        lines.append(
            f"controller: PI (integral action) on the {ctrl.feedback}, K {ctrl.K.shape}, K_I "
            f"{ctrl.K_I.shape}, tracking {track[:400]}"
        )
    fault = sc.fault
    if fault is None or not fault.terms:
        lines.append("fault: none")
    for t in () if fault is None else fault.terms:
        lines.append(
            f"fault: {t.shape} on {config.plant.input_names[t.channel]}, amplitude "
            f"{t.amplitude:g}, active [{t.t_on:g}, {t.t_off:g}), t_ref {t.t_ref:g}"
            + (f", omega {t.omega:g}, phase {t.phase:g}" if t.shape == "sine" else "")
            + (f", rate {t.rate:g}" if t.shape == "exp_rise" else "")
        )
    dist = sc.disturbance
    est = config.estimator
    known = est is not None and est.params.get("disturbance") == "known"
    plant = config.plant
    seen = "measured by" if known else "unknown to"
    for t in () if dist is None else dist.terms:
        dname = plant.disturbance_names[t.channel]
        pname = next((p for p in plant.parameter_faults if delta_name(p) == dname), None)
        if pname is not None:
            lines.append(
                f"parametric fault ({seen} the estimator; they estimate its input-equivalent "
                f"effect): {pname} = {plant.params[pname]:g} + {dname}, {dname} {t.shape} "
                f"{t.amplitude:g}, active [{t.t_on:g}, {t.t_off:g})"
            )
            continue
        lines.append(
            f"disturbance ({seen} the estimator): {t.shape} on {dname}, amplitude "
            f"{t.amplitude:g}, active [{t.t_on:g}, {t.t_off:g})"
        )
    nominal = plant.disturbance_nominal or (0.0,) * plant.n_disturbances
    for k, signal in enumerate(sc.signals):
        j = plant.n_disturbances - plant.n_signals + k
        lines.append(
            f"known signal {signal.name} ({type(signal).__name__}; {seen} the estimator, "
            f"modelled at its nominal {nominal[j]:g} otherwise)"
        )
    for label, spec, names in (
        ("process noise", sc.process_noise, config.plant.state_names),
        (
            "measurement noise",
            sc.measurement_noise,
            cast(tuple[str, ...], config.plant.output_names),
        ),
    ):
        if spec is not None:
            per = ", ".join(
                f"{names[c]} (power {p:g}, sigma {sd:g})"
                for c, p, sd in zip(spec.channels, spec.channel_powers, spec.channel_stds,
                                    strict=True)
            )  # fmt: skip
            lines.append(f"{label}: sample time {spec.sample_time:g} s, on {per}")
    lines.append(
        f"simulation: t_final {sc.t_final:g} s, dt {sc.dt:g} s ({sc.n_steps} steps, "
        f"{sc.method}), seed {sc.seed}, x0 {list(sc.x0)}, xhat0 "
        f"{list(config.xhat0) if config.xhat0 is not None else 'zeros'}, evaluation window "
        f"[{config.eval_window[0]:g}, {config.eval_window[1]:g}] s"
    )
    return lines


def _offset_lines(config: Config) -> list[str]:
    """A WARNING when the outputs have a constant term the T–S output map ``y = C x`` lacks."""
    from tsfault.estimators.output_offset import output_offset

    if config.model is None:
        return []
    off = output_offset(config.model, config.plant)
    if not off.present:
        return []
    if off.constant:
        how = (
            "the estimators that use C (luenberger, s1, s2-ts, uio, smo, and pi/fafe with "
            "form = 'ts') read y - c, the others use the plant's h"
        )
    else:
        how = (
            "the estimators that use C (luenberger, s1, s2-ts, uio, smo, and pi/fafe with "
            "form = 'ts') REFUSE this plant (they would report the offset as a fault); s2, ekf, "
            "and pi/fafe with form = 'nonlinear' use the plant's h"
        )
    return [f"  WARNING: {off.describe()}, which the T–S output map y = C x lacks: {how}"]


def check_report(config: Config | str | Path) -> str:
    """What the file was understood to say: plant, region, T–S model and its rules (with the
    blended-model error), relative degree, rank(CB), which strategies apply and why, and the
    estimator, controller and scenario; last, the symbolic steps that fell back to numeric
    evaluation (:mod:`tsfault.symbolic.budget`)."""
    with budget.scope():
        return _check_report(config)


def _check_report(config: Config | str | Path) -> str:
    config = _as_config(config)
    plant = config.plant
    eqs = [f"  d{s}/dt = {e}" for s, e in zip(plant.state_names, plant.f, strict=True)]
    nominal = plant.disturbance_nominal or (0.0,) * plant.n_disturbances
    names = ", ".join(
        f"{d} = {v:g}" for d, v in zip(plant.disturbance_names, nominal, strict=True)
    )
    for k, (e0, e) in enumerate(zip(plant.f, plant.f_disturbed or (), strict=False)):
        if e != e0:
            eqs[k] = f"  d{plant.state_names[k]}/dt = {e}  [the estimators' model: at {names}]"
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    outs = [f"  {y} = {e}" for y, e in zip(plant.output_names, plant.h, strict=True)]
    params = ", ".join(f"{k} = {v:g}" for k, v in plant.params.items()) or "none"
    lines = [
        f"config {config.file}: {config.name}"
        + (f" — {config.description}" if config.description else ""),
        f"plant {plant.name!r}: {_count(plant.n_states, 'state')} ({', '.join(plant.state_names)}),"
        f" {_count(plant.n_inputs, 'input')} ({', '.join(plant.input_names)}), "
        f"{_count(plant.n_outputs, 'output')} ({', '.join(plant.output_names)}); parameters: "
        f"{params}",
        *eqs,
        *outs,
        f"region: {_bounds_text(plant)}",
    ]
    with budget.step("T–S model: rules and model error", symbolic=False):
        lines += _model_lines(config)
        lines += _offset_lines(config)
    lines += _strategy_lines(config)
    with budget.step("estimator, controller, scenario", symbolic=False):
        lines += _setup_lines(config)
    lines += _budget_lines()
    return "\n".join(lines)


def _budget_lines() -> list[str]:
    """The symbolic steps that fell back to the unsimplified (numerically evaluated) form."""
    notes = budget.active().notes
    if not notes:
        return []
    head = "symbolic steps past their size or time budget (evaluated numerically as they stand):"
    shown = [f"  {n}" for n in notes[:MAX_RULES_LISTED]]
    more = len(notes) - MAX_RULES_LISTED
    return [head, *shown, *([f"  ... ({more} more)"] if more > 0 else [])]


def design_report(config: Config | str | Path) -> str:
    """The observer gains of the file and their certificate: the LMI design (status, gains,
    decay rate, re-checked blocks) or the check of the given gains; for strategy 1 the
    Theorem 1 check."""
    config = _as_config(config)
    setup = build_setup(config)
    if setup.design is None:
        return f"config {config.file}: no estimator, so no observer gains to design or check"
    return f"config {config.file}: {config.name}\n" + setup.design()
