"""The ``[plant]`` table: states, inputs, parameters, definitions, equations, outputs, bounds.

``disturbances = ["d", ...]`` (optional) declares disturbance inputs: the equations may use
them, the outputs may not; estimators and T–S models see the equations at ``d = 0`` (the
disturbance is unknown to them), the simulator the whole equations with ``d(t)`` of the
``[[disturbance]]`` tables (:class:`~tsfault.model.plant.NonlinearPlant`).

Equations are strings parsed by the ``ast`` whitelist of
:func:`~tsfault.model.expressions.parse_expression` (never ``sympify``/``eval``). Decimal
literals become exact rationals (``21.96 -> 549/25``, the same double when evaluated), so that
symbolic steps (local approximation, inverse system) cancel exactly; parameter values stay
floats. Definitions (``[plant.definitions]``, in file order) are named sub-expressions that
later definitions and the equations may use; they are substituted, not evaluated.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import cast

import sympy as sp

from tsfault.config import schema_tables
from tsfault.config.reader import Section, check_name, constant, kind_of
from tsfault.config.signals import SignalDecl, delta_name, parameter_fault_names
from tsfault.errors import TsfaultError
from tsfault.model.expressions import MAX_EXPONENT, parse_expression
from tsfault.model.plant import NonlinearPlant

#: Largest expression tree (nodes, definitions substituted) an equation may become.
MAX_TREE_SIZE = 20_000
MAX_STATES = 64
MAX_INPUTS = 32
MAX_PARAMETERS = 256


def tree_size(expr: sp.Basic, cap: int = 10**9) -> int:
    """Number of nodes of ``expr`` as a tree, computed on its DAG (memoised), capped."""
    memo: dict[sp.Basic, int] = {}

    def size(e: sp.Basic) -> int:
        if e not in memo:
            memo[e] = min(cap, 1 + sum(size(a) for a in e.args))
        return memo[e]

    return size(expr)


def _exact(expr: sp.Expr) -> sp.Expr:
    """Decimal floats as the rationals they spell (``repr`` round-trips): ``0.1 -> 1/10``."""
    floats = expr.atoms(sp.Float)
    if not floats:
        return expr
    return expr.xreplace({f: sp.Rational(repr(float(f))) for f in floats})


def parse_equation(
    sec: Section,
    key: str,
    text: object,
    symbols: Mapping[str, sp.Symbol],
    definitions: Mapping[sp.Symbol, sp.Expr] | None = None,
) -> sp.Expr:
    """Parse one equation string of ``sec`` (``key`` names it) over ``symbols``.

    Definitions are substituted; the result is bounded in size and in integer exponents.
    """
    where = sec.where(key)
    if not isinstance(text, str):
        raise sec.fail(
            f"{key} is {kind_of(text)}; expected a string holding an equation "
            '(e.g. "x2" or "-x1 + u")'
        )
    try:
        expr = parse_expression(text, symbols, what=where)
    except TsfaultError as exc:
        raise sec.error(str(exc)) from None
    if definitions:
        expr = expr.xreplace(dict(definitions))
    size = tree_size(expr)
    if size > MAX_TREE_SIZE:
        raise sec.fail(
            f"{key} becomes an expression of {size} nodes after substituting the definitions; "
            f"at most {MAX_TREE_SIZE} allowed (simplify the equation or its definitions)"
        )
    for p in expr.atoms(sp.Pow):
        if p.exp.is_Integer and abs(int(p.exp)) > MAX_EXPONENT:
            raise sec.fail(
                f"{key} contains the power {p.base}**{p.exp} after substituting the "
                f"definitions; exponents are limited to [-{MAX_EXPONENT}, {MAX_EXPONENT}]"
            )
    if expr.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise sec.fail(f"{key} = {text!r} is not finite (division by zero?)")
    return _exact(expr)


def parse_definitions(
    sec: Section, key: str, symbols: dict[str, sp.Symbol], kind: str
) -> dict[sp.Symbol, sp.Expr]:
    """``[<table>.<key>]``: ordered ``name = "expr"``; each added to ``symbols``."""
    table = sec.strings(key, {})
    if len(table) > MAX_PARAMETERS:
        raise sec.fail(f"{key} has {len(table)} entries; at most {MAX_PARAMETERS} allowed")
    sub = Section(table, f"[{sec.label.strip('[]')}.{key}]", sec.file)
    defs: dict[sp.Symbol, sp.Expr] = {}
    for name, text in table.items():
        try:
            check_name(name, sub.where(name), kind)
        except ValueError as exc:
            raise sec.error(str(exc)) from None
        if name in symbols:
            raise sub.fail(f"{name} is already the name of a state, input or parameter")
        expr = parse_equation(sub, name, text, symbols, defs)
        sym = sp.Symbol(name)
        defs[sym] = expr
        symbols[name] = sym
    return defs


def _equation_table(
    sec: Section, key: str, names: tuple[str, ...], what: str, *, define_names: bool
) -> tuple[Section, list[tuple[str, object]]]:
    """The (name, text) pairs of ``[plant.<key>]``: a table keyed by name, or (equations
    only) an array in order."""
    value = sec.raw(key, hint=f"one equation per {what}")
    label = f"[{sec.label.strip('[]')}.{key}]"
    if isinstance(value, list) and not define_names:
        if len(value) != len(names):
            raise sec.fail(
                f"{key} has {len(value)} equation(s); expected {len(names)} (one per {what}: "
                f"{', '.join(names)})"
            )
        return Section({}, label, sec.file), list(zip(names, value, strict=True))
    if not isinstance(value, dict):
        raise sec.fail(f'{key} is {kind_of(value)}; expected a table {what} = "equation"')
    sub = Section(value, label, sec.file)
    if define_names:
        return sub, list(value.items())
    for name in value:
        if name not in names:
            raise sub.fail(
                f"has an equation for '{name}', which is not a {what} (declared: "
                f"{', '.join(names)})"
            )
    missing = [n for n in names if n not in value]
    if missing:
        raise sub.fail(f"has no equation for {', '.join(missing)}; expected one per {what}")
    return sub, [(n, value[n]) for n in names]


def parse_units(sec: Section, plant: NonlinearPlant) -> dict[str, str]:
    """``[plant] units = { x1 = "rad", u = "N" }``: a unit for any state, input or output
    (labels of axes and of ``metrics.json``; no effect on the numbers)."""
    value = sec.raw("units", {})
    known = (*plant.state_names, *plant.input_names, *cast(tuple[str, ...], plant.output_names))
    if not isinstance(value, dict):
        raise sec.fail('units must be a table, e.g. units = { x1 = "rad", u = "N" }')
    for key, unit in value.items():
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise sec.fail(
                f"units names {key!r}, not a state, input or output ({', '.join(known)}){hint}"
            )
        if not isinstance(unit, str):
            raise sec.fail(f'units.{key} is not a string; expected e.g. "rad"')
    return dict(value)


def parse_plant(
    sec: Section,
    default_name: str,
    signals: tuple[SignalDecl, ...] = (),
    fault_secs: list[Section] | None = None,
) -> tuple[NonlinearPlant, dict[str, sp.Symbol], dict[sp.Symbol, sp.Expr]]:
    """The plant of ``[plant]``, the symbols by name (states, inputs, parameters) and the
    ``[plant.definitions]`` (symbol -> expression, for later tables that may use them).

    ``signals`` (``[[signal]]``) are known inputs the equations may use by name: they become
    the plant's last disturbance inputs, modelled at their nominal values. The parameters
    that ``kind = "parameter"`` faults of ``fault_secs`` change get a deviation input
    ``delta_<name>`` before them (:mod:`tsfault.config.signals`)."""
    sec.check_table(schema_tables.PLANT)
    name = sec.string("name", default_name)
    hint_states = 'e.g. states = ["x1", "x2"]'
    states = sec.names("states", "state", max_count=MAX_STATES, hint=hint_states)
    if not states:
        raise sec.fail(f"states is empty; expected at least one ({hint_states})")
    inputs = sec.names("inputs", "input", max_count=MAX_INPUTS, hint='e.g. inputs = ["u"]')
    if not inputs:
        raise sec.fail('inputs is empty; expected at least one input (e.g. inputs = ["u"])')

    disturbances = sec.names(
        "disturbances", "disturbance", default=(), max_count=MAX_INPUTS, hint='e.g. ["d"]'
    )

    symbols: dict[str, sp.Symbol] = {}
    signal_names = tuple(d.name for d in signals)
    for names in (states, inputs, disturbances, signal_names):
        for nm in names:
            if nm in symbols:
                raise sec.fail(
                    f"uses the name {nm!r} twice (states, inputs, disturbances and "
                    "[[signal]] names need distinct names)"
                )
            symbols[nm] = sp.Symbol(nm)

    params: dict[str, float] = {}
    ptab = sec.table("parameters")
    if ptab is not None:
        if len(ptab.data) > MAX_PARAMETERS:
            raise ptab.fail(f"has {len(ptab.data)} entries; at most {MAX_PARAMETERS} allowed")
        for pname in ptab.data:
            try:
                check_name(pname, ptab.where(pname), "parameter")
            except ValueError as exc:
                raise sec.error(str(exc)) from None
            if pname in symbols:
                raise ptab.fail(
                    f"{pname} is already the name of a state, input, disturbance or signal"
                )
            params[pname] = ptab.number(pname)
            symbols[pname] = sp.Symbol(pname)
    faulted = parameter_fault_names(fault_secs or [], params)
    for pname in faulted:
        if delta_name(pname) in symbols:
            raise sec.fail(
                f"uses the name {delta_name(pname)!r}, which the parametric fault of "
                f"{pname!r} needs for its deviation; rename it"
            )
    defs = parse_definitions(sec, "definitions", symbols, "definition")

    eq_sec, eqs = _equation_table(sec, "equations", states, "state", define_names=False)
    f = tuple(parse_equation(eq_sec, n, text, symbols, defs) for n, text in eqs)
    deltas = tuple(sp.Symbol(delta_name(pn)) for pn in faulted)
    for pname, dsym in zip(faulted, deltas, strict=True):
        psym = symbols[pname]
        if not any(e.has(psym) for e in f):
            raise sec.fail(
                f"the parametric fault of {pname!r} changes a parameter the equations do not "
                "use (parametric faults act on [plant.equations], not on the outputs)"
            )
        f = tuple(e.xreplace({psym: psym + dsym}) for e in f)
    out_sec, outs = _equation_table(sec, "outputs", (), "output", define_names=True)
    if not outs:
        raise out_sec.fail('is empty; expected at least one output, e.g. y = "x1"')
    if len(outs) > MAX_INPUTS:
        raise out_sec.fail(f"has {len(outs)} outputs; at most {MAX_INPUTS} allowed")
    out_names = []
    for oname, _ in outs:
        try:
            out_names.append(check_name(oname, out_sec.where(oname), "output"))
        except ValueError as exc:
            raise sec.error(str(exc)) from None
    h = []
    for oname, text in outs:
        expr = parse_equation(out_sec, oname, text, symbols, defs)
        fed = (*inputs, *disturbances, *signal_names)
        used = sorted(s.name for s in expr.free_symbols if s.name in fed)
        if used:
            raise out_sec.fail(
                f"{oname} depends on the input(s) {used}; outputs are y = h(x) without "
                "feed-through (paper (2))"
            )
        h.append(expr)

    bounds = None
    btab = sec.table("bounds")
    if btab is not None:
        for key in btab.data:
            if key not in states:
                raise btab.fail(
                    f"gives bounds for '{key}', which is not a state (states: {', '.join(states)})"
                )
        pairs = []
        for s in states:
            value = btab.raw(s, None)
            if value is None:
                pairs.append((-math.inf, math.inf))
                continue
            if not isinstance(value, list) or len(value) != 2:
                raise btab.fail(
                    f"{s} is {value!r}; expected [lo, hi] (numbers, 'pi/2' or inf allowed)"
                )
            try:
                lo = constant(value[0], f"{btab.where(s)}[0]", allow_inf=True)
                hi = constant(value[1], f"{btab.where(s)}[1]", allow_inf=True)
            except ValueError as exc:
                raise sec.error(str(exc)) from None
            if not lo < hi:
                raise btab.fail(f"{s} = [{lo:g}, {hi:g}]; expected lo < hi")
            pairs.append((lo, hi))
        bounds = tuple(pairs)
    try:
        plant = NonlinearPlant(
            name=name,
            states=tuple(symbols[s] for s in states),
            inputs=tuple(symbols[s] for s in inputs),
            f=f,
            h=tuple(h),
            params=params,
            bounds=bounds,
            output_names=tuple(out_names),
            disturbances=(
                *(symbols[s] for s in disturbances), *deltas, *(symbols[s] for s in signal_names)
            ),
            disturbance_nominal=(
                *(0.0 for _ in (*disturbances, *deltas)), *(d.nominal for d in signals)
            ),
            n_signals=len(signals),
            parameter_faults=faulted,
        )
    except TsfaultError as exc:
        raise sec.wrap(exc) from None
    return plant, {k: v for k, v in symbols.items() if k in (*states, *inputs, *params)}, defs


__all__ = ["parse_definitions", "parse_equation", "parse_plant", "tree_size"]
