"""Specialise the time loop to one setup: generate its right-hand side, compile it, cache it.

A *setup* is the plant's ``f`` and ``h``, the premises and memberships, the controller, the
estimator with its derivative estimator and fault reconstruction, and where ``u`` and ``y``
come from (the simulated plant, or recorded data). :func:`specialise` asks each part for the
source of its share of one right-hand-side evaluation, in this order (the order of the
equations, each reading what the previous ones wrote):

1. the measured output ``y = h(x) + v`` (2) (or the recorded ``y``);
2. ``x̂`` from the estimator's states (and ``y``, e.g. an unknown-input observer's
   ``x̂ = ζ + H y``);
3. the rule weights ``h_i(z)`` (7)-(8), ``z`` from ``x`` or ``x̂`` (the premise source);
4. the input ``u`` from the controller (or the recorded ``u``);
5. the fault ``μ(t)``;
6. the derivative estimate ``d[k] ≈ y^{(k)}`` (e.g. the filter (45));
7. the fault reconstruction ``μ̂`` (e.g. (53) or (46));
8. the estimator's dynamics;
9. the plant ``ẋ = f(x, u + μ) + ω`` (2), ``f(x, u + μ, d)`` for a plant with disturbance
   inputs ``d`` (frozen in data mode);

and records ``[u, y, μ, μ̂]`` (and ``d``). The disturbances ``d(t)`` are terms of the same
signal table as the fault, on channels ``m .. m + q - 1`` of the work block ``mu``: the plant
reads them, no estimator does (``d`` is unknown to every estimator). A controller with its own
states (integral action) gets the block ``xc`` of the augmented state.

The module (:mod:`tsfault.sim.loop_template` around the generated ``rhs``) is cached on disk
by a hash of its source (:mod:`tsfault.sim.kernel_cache`); everything a study varies is in the
run-time vectors ``pf``/``pi`` and the signal tuple, so a sweep or a Monte Carlo reuses the
compiled code. A setup without disturbances and controller states generates the source it
generated before these existed (the same kernel, from the same cache entry).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from tsfault.control.base import (
    CompensatingController,
    controller_records,
    controller_state_names,
)
from tsfault.errors import NotApplicableError
from tsfault.estimators.base import Estimator
from tsfault.estimators.output_offset import offset_to_carry
from tsfault.model.codegen import Block, CodeWriter, Dims, Layout, Names
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise_code import emit_weights
from tsfault.sim import kernel_cache, runtime
from tsfault.sim.compile_error import explain
from tsfault.sim.kernel import Kernel
from tsfault.sim.loop_template import LOOPS

#: Where ``u`` and ``y`` come from: the simulated plant, or recorded data (with or without
#: recorded states for measured premise variables).
MODES = ("closed-loop", "data", "data-x")
#: The signals (fields of :class:`tsfault.sim.simulate.Signals`) each mode reads.
SIGNALS = {
    "closed-loop": ("FK", "FC", "FP", "W", "V", "dt_w", "dt_v"),
    "data": ("d_t0", "d_dt", "DU", "DY"),
    "data-x": ("d_t0", "d_dt", "DU", "DY", "DX"),
}


_RECENT: OrderedDict[tuple, tuple[tuple, Kernel]] = OrderedDict()
_RECENT_SIZE = 32


def specialise(
    plant: NonlinearPlant,
    *,
    estimator: Estimator | None,
    controller,
    model,
    mode: str = "closed-loop",
) -> Kernel:
    """Generate, compile (or load from the cache) the kernel of one setup.

    The parts are immutable values, so the kernel of the same objects (by identity) is reused
    within a process without generating its source again (a small LRU memo that keeps them
    alive, so an identity is never reused while it is a key).
    """
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}; expected one of {MODES}")
    parts = (plant, estimator, controller, model)
    key = (*map(id, parts), mode)
    hit = _RECENT.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], parts, strict=True)):
        _RECENT.move_to_end(key)
        return hit[1]
    kernel = _specialise(plant, estimator, controller, model, mode)
    _RECENT[key] = (parts, kernel)
    while len(_RECENT) > _RECENT_SIZE:
        _RECENT.popitem(last=False)
    return kernel


def _specialise(plant, estimator, controller, model, mode: str) -> Kernel:
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    dims = Dims(n, m, p, model.n_rules if model is not None else 1)
    deriv = estimator.derivative if estimator is not None else None
    n_e = len(estimator.state_names(plant)) if estimator is not None else 0
    n_d = deriv.n_states(p) if deriv is not None else 0
    n_c = len(controller_state_names(controller, plant)) if mode == "closed-loop" else 0
    states = Layout("s")
    for name, size in (("x", n), ("xs", n_e), ("xd", n_d), *((("xc", n_c),) if n_c else ())):
        states.add(name, size)
    record = Layout("rec")
    extra = _extra_records(controller, mode)
    for name, size in (("u", m), ("y", p), ("mu", m), ("muhat", m), *((r, m) for r, _ in extra)):
        record.add(name, size)
    if plant.n_disturbances and mode == "closed-loop":
        record.add("dist", plant.n_disturbances)

    w = CodeWriter()
    for name, block in states.blocks.items():
        if name != "x" or mode != "data-x":  # data-x: x is the recorded state (a work block)
            w.bind(name, "s", block)
        derivative = {"x": "dx", "xs": Names.dxs, "xd": Names.dds, "xc": Names.dxc}[name]
        w.bind(derivative, "ds", block)
    for name, block in record.blocks.items():
        w.bind(f"rec_{name}", "rec", block)
    _emit_rhs(w, plant, estimator, controller, model, dims, mode)
    update = _emit_update(w, plant, estimator, dims, mode)
    source = _module_source(w, states, record, dims, mode, update)
    modules = [v.split(":")[0] for v in w.imports.values()]
    modules += [runtime.__name__, "tsfault.sim.loop_template"]
    try:
        mod = kernel_cache.load(source, modules)
    except SyntaxError as exc:
        raise explain(exc, source, estimator, controller) from None
    return Kernel(
        module=mod,
        key=kernel_cache.source_key(source, modules),
        source=source,
        states=states,
        record=record,
        pf=w.pf.fill(w.pf_values),
        pi=w.pi.fill(w.pi_values, dtype=np.int64),
        has_update=update is not None,
    )


def _emit_rhs(w: CodeWriter, plant, estimator, controller, model, dims: Dims, mode: str):
    n, m, p = dims.n, dims.m, dims.p
    q = plant.n_disturbances if mode == "closed-loop" else 0
    N, at = Names, w.at
    # "mu" holds the fault (m,) and, after it, the disturbance inputs d (q,): one signal table
    for name, size in (("y", p), ("u", m), ("mu", m + q), ("muhat", m), ("xe", n), ("h", dims.L)):
        w.work(name, size)
    n_sig = plant.n_signals if mode == "closed-loop" else 0
    if q:  # d(t): the tail of "mu", by name for an estimator that knows it
        mu = w.names["mu"][1]
        w.bind(N.dist, "wk", Block(N.dist, mu.offset + m, (q,)))
        if n_sig:  # the known signals: the last n_sig disturbance inputs, from a table
            w.bind("sgl", "wk", Block("sgl", mu.offset + m + q - n_sig, (n_sig,)))
    elif estimator is not None and estimator.known_disturbance:
        raise NotApplicableError(
            f"estimator {estimator.name!r} reads the disturbance inputs d(t) (disturbance = "
            "'known'), which only a closed-loop simulation of a plant with disturbances has; "
            "a recorded log does not carry them: use disturbance = 'unknown'"
        )
    deriv = estimator.derivative if estimator is not None else None
    w.work("d", ((deriv.order if deriv else 0) + 1, p))
    if mode == "data-x":
        w.work("x", n)
        w.line(f"interp_into(DX, d_t0, d_dt, t, {w.view(N.x)})")
    # 1. the measured output (reads x, never x̂)
    if mode == "closed-loop":
        w.comment("measured output y = h(x) + v (2)")
        w.tape(plant.h_tape(), "h_", [at(N.x, b) for b in range(n)],
               [at(N.y, j) for j in range(p)])  # fmt: skip
        w.line("iv = held_index(V.shape[0], dt_v, t_step)")
        for j in range(p):
            w.line(f"{at(N.y, j)} += V[iv, {j}]")
    else:
        w.line(f"interp_into(DY, d_t0, d_dt, t, {w.view(N.y)})")
    offset = offset_to_carry(estimator, plant) if estimator is not None else None
    if offset is not None:  # the T–S output map lacks the constant c of y = C x + c
        w.param("y_offset", offset)
        w.comment("the estimator reads y - c (the output offset of y = C x + c)")
        for j in range(p):
            w.line(f"{at(N.y, j)} -= {at('y_offset', j)}")
    # 2. the state estimate (may read y)
    if estimator is not None:
        estimator.emit_estimate(w, dims)
    else:
        for b in range(n):
            w.line(f"{at(N.xe, b)} = {at(N.x, b)}")
    # 3. the rule weights
    if model is not None:
        src = N.x if estimator is None or estimator.premise_source == "state" else N.xe
        emit_weights(w, model.premise, plant, src, N.h)
    else:
        w.line(f"{at(N.h, 0)} = 1.0")
    # 4. the input
    if mode != "closed-loop":
        w.line(f"interp_into(DU, d_t0, d_dt, t, {w.view(N.u)})")
    elif controller is None:
        for a in range(m):
            w.line(f"{at(N.u, a)} = 0.0")
    else:
        xfb = N.x if controller.feedback == "state" else N.xe
        _shift_y(w, offset, p, "+=")  # the controller reads the sensor's y
        controller.emit(w, plant, model, xfb, N.h, N.u)
        _shift_y(w, offset, p, "-=")
    # 5. the fault
    if mode == "closed-loop":
        w.comment("fault mu(t), active terms taken at the step start")
        if q:
            w.comment(f"mu[{m}:{m + q}]: the disturbance inputs d(t), not seen by the estimator")
        for a in range(m + q):
            w.line(f"{at('mu', a)} = 0.0")
        w.line("for k in range(FK.shape[0]):")
        w.line(f"    {at('mu', 'FC[k]')} += fault_term(t, t_step, FK[k], FP[k, 0], FP[k, 1], "
               "FP[k, 2], FP[k, 3], FP[k, 4], FP[k, 5], FP[k, 6])")  # fmt: skip
        if n_sig:
            w.comment("the known signals s(t), interpolated in their sampled table")
            w.line(f"interp_into(SG, 0.0, dt_sg, t, {w.view('sgl')})")
    else:
        for a in range(m):
            w.line(f"{at('mu', a)} = math.nan  # unknown in recorded data")
    # 6.-8. derivative estimate, fault reconstruction, estimator dynamics
    for j in range(p):
        w.line(f"{at(N.d, 0, j)} = {at(N.y, j)}")
    for a in range(m):
        w.line(f"{at(N.muhat, a)} = math.nan")
    if estimator is not None:
        if deriv is not None:
            deriv.emit(w, dims)
        if estimator.reconstruction is not None:
            estimator.reconstruction.emit(w, dims)
        else:
            estimator.emit_fault_estimate(w, dims)
        estimator.emit_dynamics(w, dims)
    if mode == "closed-loop" and isinstance(controller, CompensatingController):
        controller.emit_after_fault_estimate(w, dims)  # e.g. FTC samples μ̂ for the next step
    # 9. the plant
    if mode == "closed-loop":
        vin = [f"{at(N.u, a)} + {at('mu', a)}" for a in range(m)]
        if q:
            w.comment("plant x' = f(x, u + mu, d) + w (2), d the disturbance inputs")
            tape, vin = plant.f_disturbed_tape(), vin + [at(N.dist, k) for k in range(q)]
        else:
            w.comment("plant x' = f(x, u + mu) + w (2)")
            tape = plant.f_tape()
        w.line("iw = held_index(W.shape[0], dt_w, t_step)")
        w.tape(tape, "f_", [at(N.x, b) for b in range(n)] + vin,
               [f"fx{r}" for r in range(n)])  # fmt: skip
        for r in range(n):
            w.line(f"{at('dx', r)} = fx{r} + W[iw, {r}]")
    else:
        for r in range(n):
            w.line(f"{at('dx', r)} = 0.0")
    sources = [(name, name) for name in ("u", "y", "mu", "muhat")]
    for name, work in sources + list(_extra_records(controller, mode)):
        for k in range(w.names[f"rec_{name}"][1].size):
            w.line(f"{at(f'rec_{name}', k)} = {at(work, k)}")
    for k in range(q):
        w.line(f"{at('rec_dist', k)} = {at(N.dist, k)}")
    if offset is not None:  # the record keeps the sensor's y
        for j in range(p):
            w.line(f"{at('rec_y', j)} += {at('y_offset', j)}")


def _shift_y(w: CodeWriter, offset, p: int, op: str) -> None:
    if offset is not None:
        for j in range(p):
            w.line(f"{w.at(Names.y, j)} {op} {w.at('y_offset', j)}")


def _extra_records(controller, mode: str) -> tuple[tuple[str, str], ...]:
    """``(record block, work block)`` pairs a controller adds to the record (each (m,))."""
    return controller_records(controller) if mode == "closed-loop" else ()


def _emit_update(w: CodeWriter, plant, estimator, dims: Dims, mode: str) -> list[str] | None:
    """The body of ``update(t, s, …)``: the measured ``y`` at the sample instant ``t``, then
    the estimator's discrete update of its states in ``s``; ``None`` without one."""
    if estimator is None or estimator.sample_time is None:
        return None
    at = w.at
    with w.section() as lines:
        if mode == "closed-loop":
            w.comment("measured output y = h(x) + v (2) at the sample instant")
            w.tape(plant.h_tape(), "uh_", [at(Names.x, b) for b in range(dims.n)],
                   [at(Names.y, j) for j in range(dims.p)])  # fmt: skip
            w.line("iv = held_index(V.shape[0], dt_v, t)")
            for j in range(dims.p):
                w.line(f"{at(Names.y, j)} += V[iv, {j}]")
        else:
            w.line(f"interp_into(DY, d_t0, d_dt, t, {w.view(Names.y)})")
        estimator.emit_update(w, dims)
    return lines


def signal_fields(mode: str, w: CodeWriter | None = None) -> tuple[str, ...]:
    """The fields of the signal tuple the generated code unpacks: :data:`SIGNALS` of the mode,
    and the known-signal table when the setup has one (the source of a setup without known
    signals is unchanged)."""
    extra = ("SG", "dt_sg") if w is not None and "sgl" in w.names else ()
    return SIGNALS[mode] + extra


def _update_body(update: list[str] | None, mode: str, w: CodeWriter) -> list[str]:
    if update is None:
        return ["    return"]
    return [f"    {name} = sig.{name}" for name in signal_fields(mode, w)] + update


def _module_source(
    w: CodeWriter, states: Layout, record: Layout, dims: Dims, mode: str, update
) -> str:
    head = [
        '"""Generated by tsfault.sim.specialise: one setup\'s time loop. Do not edit."""',
        "import math",
        "",
        "import numba",
        "import numpy as np",
        "",
        "from tsfault.sim.runtime import fault_term, held_index, interp_into",
    ]
    head += [f"from {v.split(':')[0]} import {k}" for k, v in sorted(w.imports.items())]
    lines = [
        *head,
        "",
        f"N_WK = {max(w.wk.size, 1)}",
        f"N_REC = {record.size}",
        f"# dims: n = {dims.n}, m = {dims.m}, p = {dims.p}, rules = {dims.L}; mode {mode}",
        "",
        "",
        "# inlined into the loops at numba's IR level: one call site per loop, no call overhead",
        '@numba.njit(cache=True, error_model="numpy", inline="always")',
        "def rhs(t, t_step, s, ds, rec, pf, pi, wk, sig):",
        *[f"    {name} = sig.{name}" for name in signal_fields(mode, w)],
        *w.body(),
        "",
        "",
        "# the estimator's discrete measurement update (a no-op without one)",
        '@numba.njit(cache=True, error_model="numpy", inline="always")',
        "def update(t, s, pf, pi, wk, sig):",
        *_update_body(update, mode, w),
        "",
        LOOPS,
    ]
    return "\n".join(lines)
