"""The C99 module of one estimator: ``<name>_estimator.h``/``.c`` from the compiled loop.

:func:`c_module` takes the kernel that :class:`tsfault.sim.online.OnlineEstimator` runs (the
data mode of :mod:`tsfault.sim.specialise`), translates its generated ``rhs`` and ``update``
and the helpers they call (:mod:`tsfault.export.pyc`), and wraps them in the C form of
``advance`` (:mod:`tsfault.sim.loop_template`): the same stages, nodes and weights, the same
linear interpolation of the samples, the same checks. The run-time parameter vectors become
``static const`` arrays, so the gains are compile-time constants.

Sample 0 evaluates the right-hand side at the first sample (the derivative estimator at rest
on it), as ``advance`` does with a one-row table; here the table has two equal rows, which the
interpolation at ``t = 0`` reads as exactly that row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsfault.export.pyc import (
    INT,
    REAL,
    Array,
    Const,
    Flops,
    Precision,
    Scalar,
    Struct,
    Translator,
    Untranslatable,
    runtime_helpers,
    source_globals,
)

#: Return codes of ``<name>_step``.
STATUS = {"OK": 0, "BAD_INPUT": 1, "DIVERGED": 2, "BROKEN": 3}
_NODES = (0.0, 0.5, 0.5, 1.0)


@dataclass(frozen=True)
class Layout:
    """What the C step needs of a prepared online kernel."""

    n: int
    m: int
    p: int
    n_s: int
    n_wk: int
    n_rec: int
    xe: int  # offset of x̂ in the work vector
    muhat: int  # offset of μ̂ in the record
    xd: int  # offset of the derivative estimator's states in s (== n_s without one)
    s0: np.ndarray
    bound: np.ndarray
    pf: np.ndarray
    pi: np.ndarray
    dt: float
    method: str  # "euler" or "rk4"
    mode: str  # "data" or "data-x"
    has_update: bool
    deriv_init: tuple[int, ...]  # per derivative state: the output it starts at, or -1 (0.0)
    premise_map: tuple[tuple[int, int, float, float], ...]  # (state i, output k, a, b)


@dataclass(frozen=True)
class CModule:
    header: str
    source: str
    flops: Flops
    rhs_flops: Flops


def c_module(
    name: str, kernel_source: str, lay: Layout, precision: Precision, banner: str
) -> CModule:
    """The header and source of the module ``name`` (a C identifier, the prefix of every
    symbol); :class:`~tsfault.export.pyc.Untranslatable` if the loop has a construct the
    translation does not cover."""
    tr = Translator(name, precision)
    globals_ = source_globals(kernel_source)
    P = name.upper()
    sig = Struct(
        {
            "d_t0": Const(0.0),
            "d_dt": Const(float(lay.dt)),
            "DU": Array("DU", (2, lay.m), REAL, True),
            "DY": Array("DY", (2, lay.p), REAL, True),
            **({"DX": Array("DX", (2, lay.n), REAL, True)} if lay.mode == "data-x" else {}),
        }
    )
    pf = Array(f"{P}_PF", (max(lay.pf.size, 1),), REAL, True)
    pi = Array(f"{P}_PI", (max(lay.pi.size, 1),), INT, True)
    common = {"pf": pf, "pi": pi, "wk": Array("wk", (lay.n_wk,)), "sig": sig}
    rhs = tr.translate_source(
        kernel_source, "rhs",
        {"t": Scalar("t", REAL), "t_step": Scalar("t_step", REAL), "s": Array("s", (lay.n_s,)),
         "ds": Array("ds", (lay.n_s,)), "rec": Array("rec", (lay.n_rec,)), **common},
        f"{name}_rhs", globals_, restrict=True,
    )  # fmt: skip
    upd = tr.translate_source(
        kernel_source, "update",
        {"t": Scalar("t", REAL), "s": Array("s", (lay.n_s,)), **common},
        f"{name}_update", globals_, restrict=True,
    )  # fmt: skip
    body = [f.source for f in tr.order] + [rhs.source] + ([upd.source] if lay.has_update else [])
    step, step_flops = _step(name, lay, precision, rhs.flops, upd.flops)
    used = "\n".join([*body, step])
    r = precision.ctype
    consts = [
        _array(f"static const {r} {P}_PF", lay.pf, precision),
        *([_array(f"static const int64_t {P}_PI", lay.pi.astype(np.int64), None)]
          if f"{P}_PI[" in used else []),
        _array(f"static const {r} {P}_S0", lay.s0, precision),
        _array(f"static const {r} {P}_BOUND", lay.bound, precision),
    ]
    source = "\n".join([
        f"/* {name}_estimator.c: {banner} */",
        "#include <math.h>",
        "#include <stdint.h>",
        "",
        f'#include "{name}_estimator.h"',
        "",
        "#if defined(__clang__)",
        "#pragma STDC FP_CONTRACT OFF /* the operations as written, no fused multiply-add */",
        "#endif",
        "",
        f"#define {P}_N_AUG {lay.n_s}",
        f"#define {P}_N_WORK {lay.n_wk}",
        f"#define {P}_N_REC {lay.n_rec}",
        "",
        "/* run-time parameters of the compiled loop (gains, model constants, memberships) */",
        *consts,
        "",
        runtime_helpers(name, precision, used),
        "",
        *[b + "\n" for b in body],
        step,
        "",
    ])  # fmt: skip
    header = _header(name, lay, precision, step_flops, banner)
    return CModule(header, source, step_flops, rhs.flops)


def _array(decl: str, values: np.ndarray, precision: Precision | None) -> str:
    vals = np.asarray(values).reshape(-1)
    if vals.size == 0:
        vals = np.zeros(1, dtype=vals.dtype)
    if precision is None:
        items = [str(int(v)) for v in vals]
    else:
        items = [precision.literal(float(v)) for v in vals]
    rows = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
    inner = ",\n    ".join(rows)
    return f"{decl}[{vals.size}] = {{\n    {inner}\n}};"


def _header(name: str, lay: Layout, precision: Precision, flops: Flops, banner: str) -> str:
    P = name.upper()
    r = precision.ctype
    dx = f"    {r} dx[2][{lay.n}];  /* the premise states from y, same rows */\n" if (
        lay.mode == "data-x") else ""  # fmt: skip
    return f"""/* {name}_estimator.h: {banner} */
#ifndef {P}_ESTIMATOR_H
#define {P}_ESTIMATOR_H

#include <stdint.h>

#define {P}_N_STATES {lay.n}    /* length of x_hat */
#define {P}_N_INPUTS {lay.m}    /* length of u and of mu_hat */
#define {P}_N_OUTPUTS {lay.p}   /* length of y */
#define {P}_SAMPLE_TIME {precision.literal(lay.dt)}  /* [s]: one step per sample, exactly */
#define {P}_FLOPS_PER_STEP {flops.arith}  /* worst case: floating + - * / per step */
#define {P}_CALLS_PER_STEP {flops.calls}  /* worst case: elementary function calls per step */

/* return codes of {name}_step */
#define {P}_OK {STATUS["OK"]}
#define {P}_BAD_INPUT {STATUS["BAD_INPUT"]}  /* NaN or inf in u or y: the state is unchanged */
#define {P}_DIVERGED {STATUS["DIVERGED"]}  /* a state became non-finite or left its bound */
#define {P}_BROKEN {STATUS["BROKEN"]}  /* stepped after {P}_DIVERGED without a reset */

typedef {r} {name}_real;

/* The whole state of the estimator: no other memory is kept between calls. */
typedef struct {{
    {r} s[{lay.n_s}];    /* augmented state: [model | estimator | derivative estimator] */
    {r} wk[{lay.n_wk}];  /* the loop's work vector, kept as the compiled loop keeps it */
    {r} du[2][{lay.m}];  /* the previous and the latest input sample */
    {r} dy[2][{lay.p}];  /* the previous and the latest output sample */
{dx}    int64_t k;     /* index of the latest sample; -1 before the first */
    int broken;    /* set by {P}_DIVERGED; cleared by {name}_reset */
}} {name}_state;

/* Start (or restart) at the initial estimate: the next step is sample 0. */
void {name}_init({name}_state *st);
void {name}_reset({name}_state *st);

/* One sample: u (inputs), y (outputs) at the next sample instant -> x_hat, mu_hat there.
   Returns {P}_OK, or a code above (x_hat and mu_hat are then not written). */
int {name}_step({name}_state *st, const {r} u[{lay.m}], const {r} y[{lay.p}],
                {r} x_hat[{lay.n}], {r} mu_hat[{lay.m}]);

#endif /* {P}_ESTIMATOR_H */
"""


def _step(name: str, lay: Layout, prec: Precision, rhs: Flops, upd: Flops) -> tuple[str, Flops]:
    """``init``, ``reset`` and ``step``: the C form of ``advance`` (loop_template), and the
    worst-case count of one step after the first."""
    P, r, L = name.upper(), prec.ctype, prec.literal
    ns, m, p, n = lay.n_s, lay.m, lay.p, lay.n
    stages = 1 if lay.method == "euler" else 4
    dt = f"{P}_SAMPLE_TIME"
    xargs = ", &st->dx[0][0]" if lay.mode == "data-x" else ""
    args = f"st->wk, &st->du[0][0], &st->dy[0][0]{xargs}"

    def rhs_call(t: str, tstep: str, s: str, ds: str) -> str:
        return f"{name}_rhs({t}, {tstep}, {s}, {ds}, rec, {args});"

    upd_call = f"{name}_update({{t}}, st->s, {args});" if lay.has_update else ""
    premise = []
    if lay.mode == "data-x":
        premise.append(f"    for (q = 0; q < {n}; q++) xp[q] = {L(0.0)};")
        for i, k, a, b in lay.premise_map:
            premise.append(f"    xp[{i}] = (y[{k}] - {L(b)}) / {L(a)};")
        premise.append(f"    for (q = 0; q < {n}; q++) if (!isfinite(xp[q])) return {P}_BAD_INPUT;")
    init_d = []
    for i, k in enumerate(lay.deriv_init):
        src = f"y[{k}]" if k >= 0 else L(0.0)
        init_d.append(f"        st->s[{lay.xd + i}] = {src};")
    start_upd = "        " + upd_call.format(t=L(0.0)) if lay.has_update else ""
    stage_lines = []
    for j in range(stages):
        if j == 0:
            stage_lines.append(f"        for (q = 0; q < {ns}; q++) stg[q] = st->s[q];")
        else:
            hj = f"({L(_NODES[j])} * {dt})"
            stage_lines.append(
                f"        for (q = 0; q < {ns}; q++) stg[q] = st->s[q] + {hj} * K[{j - 1}][q];"
            )
        stage_lines.append(
            "        " + rhs_call(f"t + {L(_NODES[j])} * {dt}", "t", "stg", f"K[{j}]")
        )
    if stages == 1:
        combine = f"        for (q = 0; q < {ns}; q++) st->s[q] += {dt} * K[0][q];"
        comb_flops = 2 * ns
    else:
        combine = (
            f"        for (q = 0; q < {ns}; q++)\n            st->s[q] += {dt} / {L(6.0)} * "
            f"(K[0][q] + {L(2.0)} * K[1][q] + {L(2.0)} * K[2][q] + K[3][q]);"
        )
        comb_flops = 8 * ns
    rec_upd = "        " + upd_call.format(t="t") if lay.has_update else ""
    dx_shift = (
        f"    for (q = 0; q < {n}; q++) {{ st->dx[0][q] = start ? xp[q] : st->dx[1][q]; "
        "st->dx[1][q] = xp[q]; }\n"
        if lay.mode == "data-x"
        else ""
    )
    dx_zero = (
        f"    for (q = 0; q < {n}; q++) {{ st->dx[0][q] = {L(0.0)}; st->dx[1][q] = {L(0.0)}; }}\n"
        if lay.mode == "data-x"
        else ""
    )
    xp_decl = f"    {r} xp[{n}];\n" if lay.mode == "data-x" else ""
    text = f"""void {name}_reset({name}_state *st)
{{
    int64_t q;
    for (q = 0; q < {ns}; q++) st->s[q] = {P}_S0[q];
    for (q = 0; q < {lay.n_wk}; q++) st->wk[q] = {L(0.0)};
    for (q = 0; q < {m}; q++) {{ st->du[0][q] = {L(0.0)}; st->du[1][q] = {L(0.0)}; }}
    for (q = 0; q < {p}; q++) {{ st->dy[0][q] = {L(0.0)}; st->dy[1][q] = {L(0.0)}; }}
{dx_zero}    st->k = -1;
    st->broken = 0;
}}

void {name}_init({name}_state *st)
{{
    {name}_reset(st);
}}

int {name}_step({name}_state *st, const {r} u[{m}], const {r} y[{p}],
                {r} x_hat[{n}], {r} mu_hat[{m}])
{{
    {r} K[{stages}][{ns}];
    {r} stg[{ns}];
    {r} rec[{lay.n_rec}];
{xp_decl}    {r} t;
    int64_t q;
    int start, status = 0;
    if (st->broken) return {P}_BROKEN;
    for (q = 0; q < {m}; q++) if (!isfinite(u[q])) return {P}_BAD_INPUT;
    for (q = 0; q < {p}; q++) if (!isfinite(y[q])) return {P}_BAD_INPUT;
{chr(10).join(premise) + (chr(10) if premise else "")}    start = st->k < 0;
    /* shift the samples in: rows [previous, latest]; sample 0 fills both rows */
    for (q = 0; q < {m}; q++) {{ st->du[0][q] = start ? u[q] : st->du[1][q]; st->du[1][q] = u[q]; }}
    for (q = 0; q < {p}; q++) {{ st->dy[0][q] = start ? y[q] : st->dy[1][q]; st->dy[1][q] = y[q]; }}
{dx_shift}    if (start) {{  /* sample 0: the derivative estimator at rest on y_0, no integration */
{chr(10).join(init_d)}
{start_upd}
        {rhs_call(L(0.0), L(0.0), "st->s", "K[0]")}
    }} else {{  /* integrate from the previous sample (t = 0) to the latest (t = dt) */
        t = {L(0.0)};
{chr(10).join(stage_lines)}
{combine}
        for (q = 0; q < {ns}; q++) {{
            if (!isfinite(st->s[q])) {{ status = 1; break; }}
            if ({prec.func("fabs")}(st->s[q]) > {P}_BOUND[q]) {{ status = 2; break; }}
        }}
        if (status != 0) {{
            st->broken = 1;
            return {P}_DIVERGED;
        }}
        t = {dt};  /* the record at the latest sample */
{rec_upd}
        {rhs_call(f"t + {L(0.0)} * {dt}", "t", "st->s", "K[0]")}
    }}
    st->k += 1;
    for (q = 0; q < {n}; q++) x_hat[q] = st->wk[{lay.xe} + q];
    for (q = 0; q < {m}; q++) mu_hat[q] = rec[{lay.muhat} + q];
    return {P}_OK;
}}"""
    flops = Flops(2 * len(lay.premise_map), 0)
    flops += rhs.scaled(stages + 1)
    if lay.has_update:
        flops += upd
    flops += Flops(2 * ns * (stages - 1) + comb_flops, 0)
    return text, flops


__all__ = ["STATUS", "CModule", "Layout", "Untranslatable", "c_module"]
