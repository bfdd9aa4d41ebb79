"""The ``[ts]`` table: how the T–S model (3)–(6) is obtained from the plant.

``method`` is one of

``local``
    Local approximation in fuzzy partition space (§5.1): ``substitutions`` holds one table per
    rule, ``"expression" = "replacement"`` (e.g. ``"sin(x1)" = "x1"``), applied to ``f`` and
    ``h``, after which they must be linear
    (:func:`~tsfault.model.local.local_approximation`).
``jacobian``
    Linearisation at one operating point per rule (:func:`~tsfault.model.local.
    jacobian_linearisation`): ``operating_points`` (L, n), default the rule centres (every
    premise variable a state, at the centre of its set; other states at 0, or at their bounds'
    midpoint when 0 is outside them, said in a note); ``operating_inputs``
    (L, m), default 0. ``affine = true`` keeps each rule's constant term
    ``a_i = f(x_i, u_i) - A_i x_i - B_i u_i`` (``x' = A_i x + B_i u + a_i``, our extension;
    default false, the paper's form (3), which drops it); the terms are reported either way.
``sector``
    Sector nonlinearity (:func:`~tsfault.model.sector.sector_model`): exact on the declared
    region, ``2^k`` rules for ``k`` nonlinear terms; builds its own premise. ``terms``
    (optional, found automatically), ``A``, ``B``, ``C`` (optional matrices of strings in the
    term names), ``samples``, ``check_samples``.
``linear``
    The exact one-rule model of a linear plant (:func:`~tsfault.model.linear_model.
    one_rule_model`); a linear plant gets it also with ``method = "sector"`` (which has no
    nonlinear term to work on) and without a ``[ts]`` table (:func:`linear_build`).
``given``
    The matrices ``A`` (L, n, n), ``B`` (L, n, m), ``C`` (L, p, n) or (p, n), as numbers, and
    optionally the affine terms ``affine`` (L, n).

All but ``sector`` need ``[[premise]]`` tables; ``rules`` (1-based set indices, (L, q))
replaces the default full grid of rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from tsfault.config import schema_tables
from tsfault.config.plant import parse_equation
from tsfault.config.premise import build_premise, resting_state, rule_centres
from tsfault.config.reader import Section, check_name
from tsfault.errors import ConfigError, TsfaultError
from tsfault.model.linear_model import nonlinear_entry, one_rule_model
from tsfault.model.local import LinearisationInfo, jacobian_linearisation, local_approximation
from tsfault.model.model_check import SectorCheck, check_sector_model
from tsfault.model.plant import NonlinearPlant
from tsfault.model.sector import SectorModel, sector_model
from tsfault.model.ts_model import TSModel

METHODS = schema_tables.TS_METHODS
#: A sector model whose blended form differs from the plant by more than this (relative) is
#: refused.
SECTOR_TOL = 1e-8


@dataclass(frozen=True, eq=False)
class TSBuild:
    """The T–S model of ``[ts]`` and what its construction reports."""

    model: TSModel
    method: str
    sector: SectorModel | None = None
    sector_check: SectorCheck | None = None
    linearisation: LinearisationInfo | None = None
    note: str = ""


def linear_build(plant: NonlinearPlant, name: str, why: str) -> TSBuild:
    """The one-rule model of a linear plant, with the note ``tsfault check`` prints (``why``
    says how it was chosen); NotApplicableError for a nonlinear plant."""
    model = one_rule_model(plant, name=f"{name} (linear, one rule)")
    shape = "x' = A x + B u + a" if model.is_affine else "x' = A x + B u"
    note = f"the plant is linear ({shape}, y = C x): one rule, exact; {why}"
    return TSBuild(model, "linear", note=note)


def _given(sec: Section, premise, plant: NonlinearPlant) -> TSModel:
    L = premise.n_rules
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    a = sec.array("A", hint=f"(rules, states, states) = ({L}, {n}, {n})")
    b = sec.array("B", hint=f"(rules, states, inputs) = ({L}, {n}, {m})")
    c = sec.array("C", hint=f"(rules, outputs, states) = ({L}, {p}, {n}) or ({p}, {n})")
    for key, arr, want, what in (
        ("A", a, (L, n, n), "(rules, states, states)"),
        ("B", b, (L, n, m), "(rules, states, inputs)"),
    ):
        if arr.shape != want:
            raise sec.fail(f"{key} has shape {arr.shape}; expected {want} = {what}")
    if c.shape not in ((L, p, n), (p, n)):
        raise sec.fail(
            f"C has shape {c.shape}; expected ({L}, {p}, {n}) = (rules, outputs, states) or "
            f"({p}, {n}) for every rule"
        )
    affine = None
    if sec.has("affine"):
        affine = sec.array("affine", hint=f"(rules, states) = ({L}, {n})")
        if affine.shape != (L, n):
            raise sec.fail(
                f"affine has shape {affine.shape}; expected ({L}, {n}) = (rules, states)"
            )
    return TSModel(
        a,
        b,
        c,
        premise,
        state_names=plant.state_names,
        input_names=plant.input_names,
        output_names=plant.output_names,
        affine=affine,
    )


def _local(sec: Section, premise, plant: NonlinearPlant, symbols) -> TSModel:
    raw = sec.raw(
        "substitutions",
        hint='one table per rule, e.g. substitutions = [{"sin(x1)" = "x1"}, {...}]',
    )
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise sec.fail(
            "substitutions must be an array of tables, one per rule: "
            '[{"sin(x1)" = "x1", "cos(x1)" = "1"}, ...]'
        )
    if len(raw) != premise.n_rules:
        raise sec.fail(
            f"substitutions has {len(raw)} table(s); expected {premise.n_rules} (one per rule)"
        )
    subs = []
    everything = (*plant.f, *plant.h)
    for i, table in enumerate(raw):
        item = Section(table, f"{sec.label} substitutions[{i}] (rule {i + 1})", sec.file)
        rule: dict[sp.Expr, sp.Expr] = {}
        for key, value in table.items():
            k = parse_equation(item, f"key {key!r}", key, symbols)
            if isinstance(value, int | float) and not isinstance(value, bool):
                value = repr(value)
            v = parse_equation(item, key, value, symbols)
            if not any(e.has(k) for e in everything):
                raise item.fail(
                    f"replaces {key!r}, which does not occur in the plant's equations; expected "
                    'sub-expressions of f or h (e.g. "sin(x1)")'
                )
            rule[k] = v
        subs.append(rule)
    return local_approximation(plant, premise, subs)


def _term_list(sec: Section, plant: NonlinearPlant, symbols, definitions=None):
    raw = sec.raw("terms", None)
    if raw is None:
        return None, None, None
    if not isinstance(raw, list) or not raw:
        raise sec.fail(
            'terms must be a non-empty array: terms = ["x1**2", ...] or '
            '[{expression = "x1**2", name = "z1", bounds = [0, 2.25]}, ...]'
        )
    exprs, names, bounds = [], [], []
    no_inputs = {k: v for k, v in symbols.items() if k not in plant.input_names}
    defs = dict(definitions or {})
    no_inputs.update({str(k): k for k in defs})  # a term may name a [plant.definitions] entry
    for j, item in enumerate(raw):
        if isinstance(item, dict):
            t = Section(item, f"{sec.label} terms[{j}]", sec.file)
            t.check_table(schema_tables.TS_TERMS)
            text = t.raw("expression", hint='e.g. expression = "x1**2"')
            name = t.string("name", f"z{j + 1}")
            try:
                check_name(name, t.where("name"), "term")
            except ValueError as exc:
                raise sec.error(str(exc)) from None
            bnd = None
            if t.has("bounds"):
                b = t.array("bounds")
                if b.shape != (2,):
                    raise t.fail(f"bounds has shape {b.shape}; expected [lo, hi]")
                bnd = (float(b[0]), float(b[1]))
            exprs.append(parse_equation(t, "expression", text, no_inputs, defs))
        else:
            exprs.append(parse_equation(sec, f"terms[{j}]", item, no_inputs, defs))
            name, bnd = f"z{j + 1}", None
        names.append(name)
        bounds.append(bnd)
    return exprs, names, bounds


def _matrix_of_strings(sec: Section, key: str, shape, zsyms, plant) -> sp.Matrix | None:
    raw = sec.raw(key, None)
    if raw is None:
        return None
    rows, cols = shape
    if (
        not isinstance(raw, list)
        or len(raw) != rows
        or not all(isinstance(r, list) and len(r) == cols for r in raw)
    ):
        found = (
            (len(raw), *{len(r) for r in raw if isinstance(r, list)})
            if isinstance(raw, list)
            else type(raw).__name__
        )
        raise sec.fail(
            f"{key} has shape {found}; expected {shape}: rows of strings in the term names "
            '(e.g. [["0", "1"], ["-c1 - c2*z1", "-d"]])'
        )
    params = {k: sp.Symbol(k) for k in plant.params}
    values = {s: sp.Float(plant.params[s.name]) for s in params.values()}
    out = sp.zeros(rows, cols)
    for r in range(rows):
        for c in range(cols):
            v = raw[r][c]
            if isinstance(v, int | float) and not isinstance(v, bool):
                v = repr(v)
            out[r, c] = parse_equation(sec, f"{key}[{r}][{c}]", v, zsyms | params).xreplace(values)
    return out


def _sector(
    sec: Section, plant: NonlinearPlant, symbols, definitions=None
) -> tuple[SectorModel, SectorCheck]:
    exprs, names, bounds = _term_list(sec, plant, symbols, definitions)
    samples = sec.integer("samples", 201, minimum=11)
    if samples > 2001:
        raise sec.fail(f"samples = {samples}; at most 2001 grid points per state")
    check_samples = sec.integer("check_samples", 2000, minimum=10)
    if check_samples > 100_000:
        raise sec.fail(f"check_samples = {check_samples}; at most 100000")
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    mats = {}
    if any(sec.has(k) for k in ("A", "B", "C")):
        if names is None:
            raise sec.fail("gives A(z)/B(z)/C(z) but no terms; declare the terms they use")
        zsyms = {nm: sp.Symbol(nm) for nm in names}
        for key, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n))):
            mats[key] = _matrix_of_strings(sec, key, shape, zsyms, plant)
    sm = sector_model(
        plant,
        exprs,
        names=names,
        bounds=bounds,
        A=mats.get("A"),
        B=mats.get("B"),
        C=mats.get("C"),
        samples=samples,
    )
    check = check_sector_model(sm, plant, samples=check_samples)
    if check.max_relative_error > SECTOR_TOL or check.max_output_error > SECTOR_TOL * max(
        1.0, check.max_error
    ):
        where = np.array2string(check.worst_point, precision=4)
        raise sec.fail(
            f"the sector model is not the plant: {check.summary()} (worst at (x, u) = {where}); "
            "check the given A, B, C and the term bounds"
        )
    return sm, check


def parse_ts(
    sec: Section,
    plant: NonlinearPlant,
    premise_secs: list[Section],
    symbols: dict[str, sp.Symbol],
    name: str,
    definitions: dict[sp.Symbol, sp.Expr] | None = None,
) -> TSBuild:
    """The T–S model of ``[ts]``; ConfigError for any problem (the library's message kept)."""
    method = sec.string("method", choices=METHODS, hint="how to build the T–S model")
    sec.check_table(schema_tables.TS, method=method)
    try:
        if method == "linear" or (
            method == "sector" and not sec.has("terms") and nonlinear_entry(plant) is None
        ):
            if premise_secs:
                raise sec.error(
                    f"[ts] method = {method!r} on a linear plant builds one rule without "
                    "premises; remove the [[premise]] tables"
                )
            why = "method = 'linear'" if method == "linear" else "no nonlinear term to sector"
            return linear_build(plant, name, why)
        if method == "sector":
            if premise_secs:
                raise sec.error(
                    "[ts] method = 'sector' builds its own premise (two sets per nonlinear "
                    "term); remove the [[premise]] tables"
                )
            sm, check = _sector(sec, plant, symbols, definitions)
            model = _renamed(sm.model, f"{name} (sector nonlinearity)")
            return TSBuild(model, method, sector=sm, sector_check=check)
        if not premise_secs:
            raise sec.error(
                f"[ts] method = {method!r} needs [[premise]] tables (premise variables and "
                "their fuzzy sets)"
            )
        premise = build_premise(premise_secs, plant, sec.raw("rules", None), sec)
        if method == "given":
            model = _given(sec, premise, plant)
            return TSBuild(_renamed(model, f"{name} (given matrices)"), method)
        if method == "local":
            model = _local(sec, premise, plant, symbols)
            return TSBuild(_renamed(model, f"{name} (local approximation)"), method)
        n, m, L = plant.n_states, plant.n_inputs, premise.n_rules
        note = ""
        if sec.has("operating_points"):
            pts = sec.array("operating_points")
            if pts.shape != (L, n):
                raise sec.fail(
                    f"operating_points has shape {pts.shape}; expected ({L}, {n}) = (rules, states)"
                )
        else:
            pts = rule_centres(premise, plant, sec)
            note = resting_state(plant)[1]
        inputs = None
        if sec.has("operating_inputs"):
            inputs = sec.array("operating_inputs")
            if inputs.shape != (L, m):
                raise sec.fail(
                    f"operating_inputs has shape {inputs.shape}; expected ({L}, {m}) = "
                    "(rules, inputs)"
                )
        model, info = jacobian_linearisation(
            plant,
            premise,
            pts,
            operating_inputs=inputs,
            name=f"{name} (Jacobian linearisation)",
            affine=sec.boolean("affine", False),
        )
        return TSBuild(model, method, linearisation=info, note=note)
    except ConfigError:
        raise
    except TsfaultError as exc:
        raise sec.wrap(exc) from None


def _renamed(model: TSModel, name: str) -> TSModel:
    return model.renamed(name)
