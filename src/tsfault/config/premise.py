"""The ``[[premise]]`` tables: premise variables and their fuzzy sets, paper (7).

Each premise variable is an expression in the state names (parameters are substituted and the
expression re-printed, so that the simulator can parse it over the states). Its sets are a
triangular partition by centres (``centres = [...]``, shoulders at the ends, a partition of
unity) or explicit sets (``sets = [{kind = ..., params = [...]}, ...]``).
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from tsfault.config import schema_tables
from tsfault.config.reader import Section, kind_of, to_array
from tsfault.errors import ConfigError, TsfaultError
from tsfault.model.expressions import parse_expression
from tsfault.model.membership import FuzzyPartition, MembershipFunction, triangular_partition
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.sector import expression_text

SET_KINDS = schema_tables.SET_KINDS
MAX_RULES = 1024
MAX_SETS = 32


def premise_variable(sec: Section, plant: NonlinearPlant, text: object) -> str:
    """The premise-variable string of ``text``: as written if it uses only states, else with
    the parameters substituted and re-printed. Raises ConfigError for anything else."""
    if not isinstance(text, str):
        raise sec.fail(
            f"variable is {kind_of(text)}; expected a string expression in the "
            f'states, e.g. variable = "{plant.state_names[0]}"'
        )
    states = {s.name: s for s in plant.states}
    params = {k: sp.Symbol(k) for k in plant.params}
    try:
        expr = parse_expression(text, states | params, what=sec.where("variable"))
    except TsfaultError as exc:
        names = set(plant.input_names)
        bad = [nm for nm in names if nm in text]
        extra = f" (premise variables depend on the states only, not on {bad})" if bad else ""
        raise sec.error(f"{exc}{extra}") from None
    used = {s.name for s in expr.free_symbols}
    if not used & set(states):
        raise sec.fail(f"variable = {text!r} does not depend on any state")
    if used <= set(states):
        return text.strip()
    values = {params[k]: sp.Float(plant.params[k]) for k in used - set(states)}
    return expression_text(expr.xreplace(values))


def _range(sec: Section) -> tuple[float, float] | None:
    if not sec.has("range"):
        return None
    r = sec.array("range")
    if r.shape != (2,) or not r[0] < r[1]:
        raise sec.fail(f"range is {r.tolist()}; expected [lo, hi] with lo < hi")
    return float(r[0]), float(r[1])


def _set(sec: Section, k: int, value: object) -> MembershipFunction:
    where = f"sets[{k}]"
    if not isinstance(value, dict):
        raise sec.fail(
            f"{where} is {kind_of(value)}; expected a table "
            '{kind = "triangle", params = [a, b, c]}'
        )
    item = Section(value, f"{sec.label} {where}", sec.file)
    item.check_table(schema_tables.PREMISE_SETS)
    kind = item.string("kind", choices=tuple(SET_KINDS), hint="the shape of the set")
    count, meaning = SET_KINDS[kind]
    par = item.array("params", hint=f"{kind} takes {meaning}")
    if par.shape != (count,):
        raise item.fail(f"params has shape {par.shape}; expected ({count},) for {kind}: {meaning}")
    label = item.string("label", "")
    try:
        if kind == "triangle":
            return MembershipFunction.triangle(*par, label=label)
        if kind == "trapezoid":
            return MembershipFunction.trapezoid(*par, label=label)
        return getattr(MembershipFunction, kind)(*par, label=label)
    except TsfaultError as exc:
        raise item.wrap(exc) from None


def parse_partition(sec: Section, plant: NonlinearPlant) -> tuple[str, FuzzyPartition]:
    """One ``[[premise]]`` table: ``(variable string, partition)``."""
    sec.check_table(schema_tables.PREMISE)
    variable = premise_variable(sec, plant, sec.raw("variable", hint='e.g. variable = "x1"'))
    name = sec.string("name", variable)
    rng = _range(sec)
    has_c, has_s = sec.has("centres"), sec.has("sets")
    if has_c == has_s:
        raise sec.fail(
            "needs exactly one of 'centres' (a triangular partition, e.g. centres = "
            '["-pi/2", 0, "pi/2"]) and \'sets\' (explicit fuzzy sets)'
            + ("; found both" if has_c else "")
        )
    try:
        if has_c:
            centres = sec.array("centres")
            if centres.ndim != 1 or centres.size == 0 or centres.size > MAX_SETS:
                raise sec.fail(
                    f"centres has shape {centres.shape}; expected a list of 1 to {MAX_SETS} numbers"
                )
            if centres.size == 1 and rng is None:
                raise sec.fail("has a single centre; give range = [lo, hi] as well")
            if np.any(np.diff(centres) <= 0):  # sets are numbered in this order (rules, models)
                raise sec.fail(
                    f"centres = {centres.tolist()} are not in increasing order; the fuzzy sets "
                    "are numbered in the order of their centres (rules refer to them by "
                    f"number): write centres = {sorted(set(centres.tolist()))}"
                )
            lo, hi = rng if rng is not None else (None, None)
            return variable, triangular_partition(name, centres.tolist(), lo=lo, hi=hi)
        raw = sec.raw("sets")
        if not isinstance(raw, list) or not raw:
            raise sec.fail("sets must be a non-empty array of tables {kind = ..., params = [...]}")
        if len(raw) > MAX_SETS:
            raise sec.fail(f"sets has {len(raw)} entries; at most {MAX_SETS} allowed")
        if rng is None:
            raise sec.fail(
                "gives explicit sets but no range = [lo, hi] (the interval the premise value "
                "is clipped to)"
            )
        sets = tuple(_set(sec, k, v) for k, v in enumerate(raw))
        return variable, FuzzyPartition(name, rng[0], rng[1], sets)
    except ConfigError:
        raise
    except TsfaultError as exc:
        raise sec.wrap(exc) from None


def build_premise(
    secs: list[Section], plant: NonlinearPlant, rules: object | None, ts_sec: Section
) -> Premise:
    """The premise of the ``[[premise]]`` tables; ``rules`` (from ``[ts]``, 1-based set
    indices, shape (L, q)) or the full grid."""
    pairs = [parse_partition(s, plant) for s in secs]
    variables = tuple(v for v, _ in pairs)
    parts = tuple(p for _, p in pairs)
    if rules is None:
        count = math.prod(p.n_sets for p in parts)
        if count > MAX_RULES:
            raise ts_sec.error(
                f"the [[premise]] sets give {count} rules; at most {MAX_RULES} allowed (use "
                "fewer sets, or give [ts] rules explicitly)"
            )
        return Premise.grid(variables, parts)
    try:
        table = to_array(rules, ts_sec.where("rules"))
    except ValueError as exc:
        raise ts_sec.error(str(exc)) from None
    q = len(parts)
    if table.ndim != 2 or table.shape[1] != q or not 1 <= table.shape[0] <= MAX_RULES:
        raise ts_sec.fail(
            f"rules has shape {table.shape}; expected (rules, {q}): one row per rule, one "
            "1-based set index per premise variable"
        )
    if not np.all(table == np.round(table)):
        raise ts_sec.fail("rules must hold integer set indices (1-based)")
    try:
        return Premise(variables, parts, table.astype(np.int64) - 1)
    except TsfaultError as exc:
        raise ts_sec.wrap(exc, "rules") from None


def set_centre(mf: MembershipFunction, lo: float, hi: float) -> float:
    """Where set ``mf`` is 1 (the middle of its plateau, clipped to ``[lo, hi]``)."""
    a, b, c, _d = mf.params
    if mf.kind == "gaussian":
        v = a
    elif mf.kind == "sigmoid":
        v = hi if b > 0 else lo
    elif math.isinf(b) and math.isinf(c):
        v = 0.5 * (lo + hi)
    elif math.isinf(b):
        v = c
    elif math.isinf(c):
        v = b
    else:
        v = 0.5 * (b + c)
    return min(max(v, lo), hi)


def resting_state(plant: NonlinearPlant) -> tuple[np.ndarray, str]:
    """Where the default operating points put the states that are not premise variables:
    0 where the declared bounds contain it, else the bounds' midpoint (the nearer finite end
    of a half-bounded state); and a note naming the states moved off 0 ("" if none)."""
    bounds = plant.bounds or tuple((-np.inf, np.inf) for _ in plant.states)
    x = np.zeros(plant.n_states)
    moved = []
    for k, (lo, hi) in enumerate(bounds):
        if lo <= 0.0 <= hi:
            continue
        x[k] = (lo + hi) / 2 if np.isfinite(lo) and np.isfinite(hi) else (
            lo if np.isfinite(lo) else hi
        )
        moved.append(f"{plant.state_names[k]} = {x[k]:g}")
    note = (
        f"the default operating points put the states that are not premise variables at 0, "
        f"or where 0 is outside their bounds at the bounds' midpoint: {', '.join(moved)} "
        "(give operating_points in [ts] to choose)"
        if moved
        else ""
    )
    return x, note


def rule_centres(premise: Premise, plant: NonlinearPlant, sec: Section) -> np.ndarray:
    """Operating points (L, n): each premise variable that is a state at its set's centre,
    every other state at :func:`resting_state` (0 inside its bounds, else their midpoint)."""
    names = plant.state_names
    index = []
    for v in premise.variables:
        if v not in names:
            raise sec.fail(
                f"cannot place the default operating points: the premise variable {v!r} is "
                "not a state; give operating_points = [[...], ...] (one state per rule)"
            )
        index.append(names.index(v))
    pts = np.tile(resting_state(plant)[0], (premise.n_rules, 1))
    for i in range(premise.n_rules):
        for j, (k, part) in enumerate(zip(index, premise.partitions, strict=True)):
            mf = part.sets[int(premise.rule_sets[i, j])]
            pts[i, k] = set_centre(mf, part.lo, part.hi)
    return pts
