"""Premise variables and rule weights in generated code.

The premise variables ``z`` (strings over the plant's state names, e.g. ``"x1"`` or
``"sin(x2)"``) are parsed safely and compiled to a tape over the state; the weights
``h_i(z)`` (7)-(8) are computed by :func:`~tsfault.model.membership.rule_weights_into` on the
premise's membership arrays, which are run-time parameters (breakpoints may vary in a study).
"""

from __future__ import annotations

from tsfault.model.codegen import CodeWriter
from tsfault.model.expressions import parse_expression
from tsfault.model.membership import mf_grade
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.tape import Tape, compile_tape


def premise_tape(premise: Premise, plant: NonlinearPlant) -> Tape:
    """Compile the premise variables (strings over the plant's state names) to a tape."""
    symbols = {str(s): s for s in plant.states}
    exprs = [
        parse_expression(v, symbols, what=f"premise variable {v!r}") for v in premise.variables
    ]
    return compile_tape(exprs, plant.states)


def emit_weights(w: CodeWriter, premise: Premise, plant: NonlinearPlant, source: str, h: str):
    """Source of ``h = h(z(source))`` (7)-(8); ``source`` names an (n,) state block.

    The same arithmetic as :func:`~tsfault.model.membership.rule_weights_into`, specialised:
    each premise value ``z_j`` is clipped to ``[lo_j, hi_j]``, each grade ``M_j^s(z_j)`` is
    computed once, ``ν_i = Π_j M_j^{s_ij}(z_j)``, ``h_i = ν_i / Σ_k ν_k`` (uniform if every
    ``ν_i`` is 0; NaN if a ``z_j`` is NaN). The membership kinds and the rule table are
    structure; the ranges and breakpoints are run-time parameters.
    """
    arr = premise.arrays()
    tape = premise_tape(premise, plant)
    q, L = tape.n_out, arr.rule_sets.shape[0]
    lo, hi = w.param("prem_lo", arr.lo), w.param("prem_hi", arr.hi)
    par = w.param("prem_par", arr.mf_par)
    at, grade = w.at, w.helper(mf_grade)
    w.comment("premise variables and rule weights (7)-(8)")
    w.tape(tape, "z_", [at(source, b) for b in range(plant.n_states)],
           [f"zv{j}" for j in range(q)])  # fmt: skip
    w.line("if " + " or ".join(f"math.isnan(zv{j})" for j in range(q)) + ":")
    w.line(f"    for i in range({L}):")
    w.line(f"        {at(h, 'i')} = math.nan")
    w.line("else:")
    with w.indent():
        used = sorted({(j, int(s)) for j in range(q) for s in arr.rule_sets[:, j]})
        for j in range(q):
            w.line(f"zc{j} = min(max(zv{j}, {at(lo, j)}), {at(hi, j)})")
        for j, s in used:
            kind = int(arr.mf_kind[j, s])
            args = ", ".join(at(par, j, s, k) for k in range(4))
            w.line(f"g{j}_{s} = {grade}({kind}, {args}, zc{j})")
        w.line("total = 0.0")
        for i in range(L):
            factors = " * ".join(f"g{j}_{int(arr.rule_sets[i, j])}" for j in range(q))
            w.line(f"nu{i} = {factors}")
            w.line(f"total += nu{i}")
        w.line("if total > 0.0:")
        for i in range(L):
            w.line(f"    {at(h, i)} = nu{i} / total")
        w.line("else:")
        w.line(f"    for i in range({L}):")
        w.line(f"        {at(h, 'i')} = 1.0 / {L}")
