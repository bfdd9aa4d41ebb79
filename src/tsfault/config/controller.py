"""The ``[controller]`` table: none, PDC gains, or one expression per input.

``kind = "pdc"``: ``u = sum_i h_i(z) K_i x_fb`` with ``gains`` (L, m, n) (or (m, n) for every
rule). ``kind = "expression"``: ``[controller.law]`` gives ``input = "expression"`` in the
states, the time ``t`` and the plant's parameters; ``[controller.definitions]`` may name
sub-expressions (in order). ``kind = "pi"``: ``u = -K x_fb + K_I ξ``, ``ξ' = r(t) - y_T``
(:class:`~tsfault.control.pi.PIController`) with ``gains`` K (m, n), ``integral_gains`` K_I
(m, q), ``track`` the q tracked output names (default: every output), ``[controller.reference]``
one expression in ``t`` per tracked output and ``xi0`` the integrators' initial state (default
0). ``feedback`` is ``"estimate"`` (x̂, the default) or ``"state"``.
"""

from __future__ import annotations

from typing import Literal, cast

import numpy as np
import sympy as sp

from tsfault.config import schema_tables
from tsfault.config.plant import parse_definitions, parse_equation
from tsfault.config.reader import Section
from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.control.pi import PIController
from tsfault.errors import TsfaultError
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel

KINDS = schema_tables.CONTROLLER_KINDS
TIME = sp.Symbol("t")

#: Names of control laws that are no kind of their own: each is an expression law.
LAW_KINDS = {"pd": "PD", "p": "proportional"}


def parse_controller(
    sec: Section | None, plant: NonlinearPlant, model: TSModel | None
) -> PDCController | ExpressionController | PIController | None:
    if sec is None:
        return None
    own_law = LAW_KINDS.get(str(sec.raw("kind", "none")).strip().lower())
    if own_law is not None:  # a named law that is not a kind: say how to write it
        raise sec.fail(
            f"kind = {sec.raw('kind')!r}: a {own_law} law is written as kind = \"expression\" "
            "with one expression per input in [controller.law], e.g. u = \"-kp*(x1 - r) - "
            "kd*x2\" (kp, kd in [plant.parameters], r a number or an expression in t); 'pdc' "
            "is the T–S parallel distributed compensation, 'pi' state feedback with integral "
            "action"
        )
    kind = sec.string("kind", choices=KINDS, hint="none, pdc, expression or pi")
    sec.check_table(schema_tables.CONTROLLER, kind=kind)
    if kind == "none":
        return None
    feedback = sec.string("feedback", "estimate", choices=schema_tables.FEEDBACK)
    name = sec.string("name", kind)
    n, m = plant.n_states, plant.n_inputs
    if kind == "pdc":
        if model is None:
            raise sec.error(
                "[controller] kind = 'pdc' blends its gains with the T–S weights h_i; add a "
                "[ts] table (and its premise)"
            )
        L = model.n_rules
        g = sec.array("gains", hint=f"(rules, inputs, states) = ({L}, {m}, {n})")
        if g.shape == (m, n):
            g = np.repeat(g[None], L, axis=0)
        if g.shape != (L, m, n):
            raise sec.fail(
                f"gains has shape {g.shape}; expected ({L}, {m}, {n}) = (rules, inputs, "
                f"states) or ({m}, {n}) for every rule"
            )
        try:
            return PDCController(g, feedback=feedback, name=name)
        except TsfaultError as exc:
            raise sec.wrap(exc) from None
    if kind == "pi":
        return _pi(sec, plant, feedback, name)
    symbols = {s.name: s for s in plant.states}
    params = {k: sp.Symbol(k) for k in plant.params}
    symbols |= params
    symbols["t"] = TIME
    defs = parse_definitions(sec, "definitions", symbols, "definition")
    law = sec.table(
        "law", required=True, hint=f'one expression per input, e.g. {plant.input_names[0]} = "-x1"'
    )
    for key in law.data:
        if key not in plant.input_names:
            raise law.fail(
                f"gives a law for '{key}', which is not an input (inputs: "
                f"{', '.join(plant.input_names)})"
            )
    missing = [u for u in plant.input_names if u not in law.data]
    if missing:
        raise law.fail(f"has no expression for {', '.join(missing)}; expected one per input")
    values = {params[k]: sp.Float(v) for k, v in plant.params.items()}
    exprs = tuple(
        parse_equation(law, u, law.data[u], symbols, defs).xreplace(values)
        for u in plant.input_names
    )
    reference = _reference(sec, plant, values)
    try:
        return ExpressionController(
            exprs, plant.states, TIME, feedback=feedback, name=name, reference=reference
        )
    except TsfaultError as exc:
        raise sec.wrap(exc) from None


def _pi(sec: Section, plant: NonlinearPlant, feedback: str, name: str) -> PIController:
    """``kind = "pi"``: state feedback with integral action on the tracked outputs."""
    n, m = plant.n_states, plant.n_inputs
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    track = sec.names("track", "output", default=tuple(plant.output_names))
    for y in track:
        if y not in plant.output_names:
            raise sec.fail(
                f"track names {y!r}, which is not an output; expected some of: "
                f"{', '.join(plant.output_names)}"
            )
    q = len(track)
    K = sec.array("gains", hint=f"K (inputs, states) = ({m}, {n})")
    if K.shape == (n,) and m == 1:
        K = K[None, :]
    if K.shape != (m, n):
        raise sec.fail(f"gains has shape {K.shape}; expected ({m}, {n}) = (inputs, states)")
    KI = sec.array("integral_gains", hint=f"K_I (inputs, tracked outputs) = ({m}, {q})")
    if KI.ndim < 2 and KI.size == m * q and 1 in (m, q):  # a scalar or a vector for one row
        KI = KI.reshape(m, q)
    if KI.shape != (m, q):
        raise sec.fail(
            f"integral_gains has shape {KI.shape}; expected ({m}, {q}) = (inputs, tracked "
            f"outputs {', '.join(track)})"
        )
    values = {sp.Symbol(k): sp.Float(v) for k, v in plant.params.items()}
    reference = _reference(sec, plant, values, names=track, required=True)
    xi0 = sec.vector("xi0", q, None, what=f"one value per tracked output: {', '.join(track)}")
    try:
        return PIController(
            K,
            KI,
            tuple(plant.output_names.index(y) for y in track),
            cast(tuple[sp.Expr, ...], reference),  # required=True: None raised in _reference
            TIME,
            feedback=cast(Literal["estimate", "state"], feedback),  # PIController checks it
            xi0=None if xi0 is None else tuple(xi0),
            name=name,
        )
    except TsfaultError as exc:
        raise sec.wrap(exc) from None


def _reference(
    sec: Section,
    plant: NonlinearPlant,
    values,
    *,
    names: tuple[str, ...] | None = None,
    required: bool = False,
) -> tuple[sp.Expr, ...] | None:
    """``[controller.reference]``: what the law makes each output (of ``names``, default all)
    track, one expression in ``t`` per output (for the tracking error of fault-tolerant
    control; the set points of a PI controller, where it is ``required``)."""
    ref = sec.table(
        "reference", required=required, hint='one expression in t per tracked output, e.g. y = "1"'
    )
    if ref is None:
        return None
    what = "output" if names is None else "tracked output"
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    names = plant.output_names if names is None else names
    for key in ref.data:
        if key not in names:
            raise ref.fail(f"gives a reference for '{key}', which is not an {what} ({names})")
    missing = [y for y in names if y not in ref.data]
    if missing:
        raise ref.fail(f"has no expression for {', '.join(missing)}; expected one per {what}")
    symbols = {"t": TIME, **{k: sp.Symbol(k) for k in plant.params}}
    return tuple(parse_equation(ref, y, ref.data[y], symbols).xreplace(values) for y in names)


def parse_ftc(sec: Section | None, plant: NonlinearPlant):
    """``[ftc]``: fault-tolerant control (``mode`` = "on" or "at-detection", ``threshold``
    per input, ``hold`` s, ``tau`` s, ``arm`` s; without a threshold, "at-detection" calibrates
    one from ``runs`` fault-free runs for ``false_alarm_rate`` per hour); ``None`` without the
    table."""
    if sec is None:
        return None
    from tsfault.control.ftc import FTC, FTC_MODES

    sec.check_table(schema_tables.FTC)
    mode = sec.string("mode", "on", choices=FTC_MODES)
    m = plant.n_inputs
    thr = sec.vector("threshold", m, None, what="one alarm level per input")
    try:
        return FTC(
            mode,
            None if thr is None else tuple(thr),
            sec.number("hold", 0.0, minimum=0.0),
            sec.number("tau", None, minimum=0.0),
            arm=sec.number("arm", 0.0, minimum=0.0),
            calibrate=thr is None and mode == "at-detection",
            rate_per_h=sec.number("false_alarm_rate", 10.0, positive=True),
            runs=sec.integer("runs", 100, minimum=1),
        )
    except TsfaultError as exc:
        raise sec.wrap(exc) from None
