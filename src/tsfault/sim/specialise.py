"""Specialise the time loop to one setup: generate its right-hand side, compile it, cache it.

A *setup* is the plant's ``f`` and ``h``, the premises and memberships, the controller, the
estimator with its derivative estimator and fault reconstruction, and where ``u`` and ``y``
come from (the simulated plant, or recorded data). :func:`specialise` asks each part for the
source of its share of one right-hand-side evaluation, in this order (the order of the
equations, each reading what the previous ones wrote):

1. ``x̂`` from the estimator's states;
2. the measured output ``y = h(x) + v`` (2) (or the recorded ``y``);
3. the rule weights ``h_i(z)`` (7)-(8), ``z`` from ``x`` or ``x̂`` (the premise source);
4. the input ``u`` from the controller (or the recorded ``u``);
5. the fault ``μ(t)``;
6. the derivative estimate ``d[k] ≈ y^{(k)}`` (e.g. the filter (45));
7. the fault reconstruction ``μ̂`` (e.g. (53) or (46));
8. the estimator's dynamics;
9. the plant ``ẋ = f(x, u + μ) + ω`` (2) (frozen in data mode);

and records ``[u, y, μ, μ̂]``. The module (:mod:`tsfault.sim.loop_template` around the
generated ``rhs``) is cached on disk by a hash of its source (:mod:`tsfault.sim.kernel_cache`);
everything a study varies is in the run-time vectors ``pf``/``pi`` and the signal tuple, so a
sweep or a Monte Carlo reuses the compiled code.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np

from tsfault.estimators.base import Dims, Estimator, Names
from tsfault.model.codegen import CodeWriter, Layout
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise_code import emit_weights
from tsfault.sim import kernel_cache, runtime
from tsfault.sim.loop_template import LOOPS

#: Where ``u`` and ``y`` come from: the simulated plant, or recorded data (with or without
#: recorded states for measured premise variables).
MODES = ("closed-loop", "data", "data-x")


@dataclass(frozen=True)
class Kernel:
    """A compiled setup: its module, the named layouts and the run-time parameter vectors."""

    module: ModuleType
    key: str
    source: str
    states: Layout  # blocks "x", "xs" (estimator), "xd" (derivative estimator)
    record: Layout  # blocks "u", "y", "mu", "muhat"
    pf: np.ndarray
    pi: np.ndarray

    def block(self, S: np.ndarray, name: str) -> np.ndarray:
        """Columns of block ``name`` of recorded augmented states ``S`` (n_t, n_s)."""
        b = self.states[name]
        return S[:, b.offset : b.stop]

    def signal(self, R: np.ndarray, name: str) -> np.ndarray:
        b = self.record[name]
        return R[:, b.offset : b.stop]


def specialise(
    plant: NonlinearPlant,
    *,
    estimator: Estimator | None,
    controller,
    model,
    mode: str = "closed-loop",
) -> Kernel:
    """Generate, compile (or load from the cache) the kernel of one setup."""
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r}; expected one of {MODES}")
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    dims = Dims(n, m, p, model.n_rules if model is not None else 1)
    deriv = estimator.derivative if estimator is not None else None
    n_e = len(estimator.state_names(plant)) if estimator is not None else 0
    n_d = deriv.n_states(p) if deriv is not None else 0
    states = Layout("s")
    for name, size in (("x", n), ("xs", n_e), ("xd", n_d)):
        states.add(name, size)
    record = Layout("rec")
    for name, size in (("u", m), ("y", p), ("mu", m), ("muhat", m)):
        record.add(name, size)

    w = CodeWriter()
    _emit_rhs(w, plant, estimator, controller, model, dims, mode, record)
    source = _module_source(w, states, record, dims, mode)
    modules = [v.split(":")[0] for v in w.imports.values()]
    modules += [runtime.__name__, "tsfault.sim.loop_template"]
    mod = kernel_cache.load(source, modules)
    return Kernel(
        module=mod,
        key=kernel_cache.source_key(source, modules),
        source=source,
        states=states,
        record=record,
        pf=w.pf.fill(w.pf_values),
        pi=w.pi.fill(w.pi_values, dtype=np.int64),
    )


def _emit_rhs(w: CodeWriter, plant, estimator, controller, model, dims: Dims, mode, record):
    n, m, p = dims.n, dims.m, dims.p
    N = Names
    for name, size in (("y", p), ("u", m), ("mu", m), ("muhat", m), ("xe", n), ("h", dims.L)):
        w.work(name, size)
    order = estimator.derivative.order if estimator and estimator.derivative else 0
    w.work("d", (order + 1, p))
    if mode == "data-x":
        w.work("x", n)
        w.line(f"interp_into(DX, d_t0, d_dt, t, {N.x})")
    # 1. the state estimate
    if estimator is not None:
        estimator.emit_estimate(w, dims)
    else:
        w.line(f"for b in range({n}):")
        w.line(f"    {N.xe}[b] = {N.x}[b]")
    # 2. the measured output
    if mode == "closed-loop":
        w.comment("measured output y = h(x) + v (2)")
        w.tape(plant.h_tape(), "h_", [f"{N.x}[{b}]" for b in range(n)],
               [f"{N.y}[{j}]" for j in range(p)])  # fmt: skip
        w.line("iv = held_index(V, dt_v, t_step)")
        w.line(f"for j in range({p}):")
        w.line(f"    {N.y}[j] += V[iv, j]")
    else:
        w.line(f"interp_into(DY, d_t0, d_dt, t, {N.y})")
    # 3. the rule weights
    if model is not None:
        src = N.x if estimator is None or estimator.premise_source == "state" else N.xe
        emit_weights(w, model.premise, plant, src, N.h)
    else:
        w.line(f"{N.h}[0] = 1.0")
    # 4. the input
    if mode != "closed-loop":
        w.line(f"interp_into(DU, d_t0, d_dt, t, {N.u})")
    elif controller is None:
        w.line(f"for a in range({m}):")
        w.line(f"    {N.u}[a] = 0.0")
    else:
        xfb = N.x if controller.feedback == "state" else N.xe
        controller.emit(w, plant, model, xfb, N.h, N.u)
    # 5. the fault
    if mode == "closed-loop":
        w.line("fault_into(t, t_step, FK, FC, FP, mu)")
    else:
        w.line(f"for a in range({m}):")
        w.line("    mu[a] = math.nan  # unknown in recorded data")
    # 6.-8. derivative estimate, fault reconstruction, estimator dynamics
    w.line(f"for j in range({p}):")
    w.line(f"    {N.d}[0, j] = {N.y}[j]")
    w.line(f"for a in range({m}):")
    w.line(f"    {N.muhat}[a] = math.nan")
    if estimator is not None:
        if estimator.derivative is not None:
            estimator.derivative.emit(w, dims)
        if estimator.reconstruction is not None:
            estimator.reconstruction.emit(w, dims)
        estimator.emit_dynamics(w, dims)
    # 9. the plant
    if mode == "closed-loop":
        fx = w.work("plant_fx", n)
        w.comment("plant x' = f(x, u + mu) + w (2)")
        vin = [f"{N.u}[{a}] + mu[{a}]" for a in range(m)]
        w.tape(plant.f_tape(), "f_", [f"{N.x}[{b}]" for b in range(n)] + vin,
               [f"{fx}[{r}]" for r in range(n)])  # fmt: skip
        w.line("iw = held_index(W, dt_w, t_step)")
        w.line(f"for r in range({n}):")
        w.line(f"    dx[r] = {fx}[r] + W[iw, r]")
    else:
        w.line(f"for r in range({n}):")
        w.line("    dx[r] = 0.0")
    for name in ("u", "y", "mu", "muhat"):
        b = record[name]
        w.line(f"for q in range({b.size}):")
        w.line(f"    rec[{b.offset} + q] = {name}[q]")


def _module_source(w: CodeWriter, states: Layout, record: Layout, dims: Dims, mode: str) -> str:
    head = [
        '"""Generated by tsfault.sim.specialise: one setup\'s time loop. Do not edit."""',
        "import math",
        "",
        "import numba",
        "import numpy as np",
        "",
        "from tsfault.sim.runtime import fault_into, held_index, interp_into",
    ]
    head += [f"from {v.split(':')[0]} import {k}" for k, v in sorted(w.imports.items())]
    views = []
    for name, block in states.blocks.items():
        dname = {"x": "dx", "xs": Names.dxs, "xd": Names.dds}[name]
        views.append(f"    {dname} = ds[{block.offset}:{block.stop}]")
        if name != "x" or mode != "data-x":  # data-x: x is the recorded state (a work vector)
            views.append(f"    {name} = s[{block.offset}:{block.stop}]")
    lines = [
        *head,
        "",
        f"N_WK = {max(w.wk.size, 1)}",
        f"N_REC = {record.size}",
        f"# dims: n = {dims.n}, m = {dims.m}, p = {dims.p}, rules = {dims.L}; mode {mode}",
        "",
        "",
        '@numba.njit(cache=True, error_model="numpy")',
        "def rhs(t, t_step, s, ds, rec, pf, pi, wk, sig):",
        "    FK, FC, FP, W, V, dt_w, dt_v, d_t0, d_dt, DU, DY, DX = sig",
        *views,
        *w.body(),
        "",
        LOOPS,
    ]
    return "\n".join(lines)
