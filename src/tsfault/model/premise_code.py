"""Premise variables and rule weights in generated code.

The premise variables ``z`` (strings over the plant's state names, e.g. ``"x1"`` or
``"sin(x2)"``) are parsed safely and compiled to a tape over the state; the weights
``h_i(z)`` (7)-(8) are computed by :func:`~tsfault.model.membership.rule_weights_into` on the
premise's membership arrays, which are run-time parameters (breakpoints may vary in a study).
"""

from __future__ import annotations

from tsfault.model.codegen import CodeWriter
from tsfault.model.expressions import parse_expression
from tsfault.model.membership import Premise, rule_weights_into
from tsfault.model.plant import NonlinearPlant
from tsfault.model.tape import Tape, compile_tape


def premise_tape(premise: Premise, plant: NonlinearPlant) -> Tape:
    """Compile the premise variables (strings over the plant's state names) to a tape."""
    symbols = {str(s): s for s in plant.states}
    exprs = [
        parse_expression(v, symbols, what=f"premise variable {v!r}") for v in premise.variables
    ]
    return compile_tape(exprs, plant.states)


def emit_weights(w: CodeWriter, premise: Premise, plant: NonlinearPlant, source: str, h: str):
    """Source of ``h = h(z(source))`` (7)-(8); ``source`` names an (n,) state vector."""
    arr = premise.arrays()
    tape = premise_tape(premise, plant)
    z = w.work("prem_z", tape.n_out)
    nu = w.work("prem_nu", arr.rule_sets.shape[0])
    args = [
        w.param("prem_lo", arr.lo),
        w.param("prem_hi", arr.hi),
        w.param("prem_kind", arr.mf_kind, integer=True),
        w.param("prem_par", arr.mf_par),
        w.param("prem_rules", arr.rule_sets, integer=True),
    ]
    fn = w.helper(rule_weights_into)
    w.comment("premise variables and rule weights (7)-(8)")
    w.tape(tape, "z_", [f"{source}[{b}]" for b in range(plant.n_states)],
           [f"{z}[{j}]" for j in range(tape.n_out)])  # fmt: skip
    w.line(f"{fn}({z}, {', '.join(args)}, {nu}, {h})")
