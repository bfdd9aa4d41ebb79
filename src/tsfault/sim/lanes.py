"""Monte Carlo lanes: ``LANES`` runs of one setup in one compiled call, the runs innermost.

The runs of a study (Monte Carlo, sweeps) share their setup's structure and differ in numbers:
initial state, noise realisation, fault parameters, plant parameters. :func:`run_lanes` takes
up to :data:`LANES` :class:`~tsfault.sim.simulate.Prepared` runs of one kernel, stacks their
arrays with the run as the last axis and integrates them in lockstep through the lane module of
the kernel (:mod:`tsfault.sim.lane_source`, :mod:`tsfault.sim.lane_template`), whose lane loops
LLVM vectorises. Each run gets the :class:`~tsfault.sim.result.SimulationResult` that
:func:`~tsfault.sim.simulate.run_prepared` gives it alone, to the bit (the same operations in
the same order per lane; a run that diverges is masked from its failure on). Its
``wall_time_s`` is the call's wall time divided by the number of runs in it.

Runs fit together (:func:`lane_key`) when they have the same kernel, step, horizon, method,
record stride, fault kinds and channels, and noise tables of the same shapes and sample times.
A kernel whose right-hand side the lane form does not take (:class:`NotLaneable`), or with a
discrete estimator update, has no lane module: :func:`lane_module` returns ``None`` and the
runs go one at a time.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from types import ModuleType

import numpy as np
from numba.core.errors import NumbaError

from tsfault.sim import kernel_cache
from tsfault.sim.compile_error import explain
from tsfault.sim.kernel import Kernel
from tsfault.sim.lane_source import NotLaneable, Rows, lane_rhs
from tsfault.sim.lane_template import LANE_LOOPS
from tsfault.sim.outcome import outcome, run_prepared
from tsfault.sim.result import SimulationResult
from tsfault.sim.simulate import METHODS, Prepared

#: Runs per compiled call: two AVX2 vectors of float64 per operation.
LANES = 8

_MODULES: dict[str, ModuleType | None] = {}
_IMPORT = re.compile(r"^from (\S+) import ", re.MULTILINE)


def lane_source(kernel: Kernel, lanes: int = LANES) -> str:
    """The lane module's source for ``kernel`` (NotLaneable if its right-hand side has a
    construct the lane form does not take, or a discrete update)."""
    if kernel.has_update:
        raise NotLaneable("the estimator has a discrete measurement update")
    head, rest = kernel.source.split("\nN_WK = ", 1)
    n_wk = int(rest.split("\n", 1)[0])
    rows = Rows(pf=kernel.pf.shape[0], wk=n_wk, s=kernel.states.size, rec=kernel.record.size,
                v=kernel.record["y"].size, w=kernel.states["x"].size)  # fmt: skip
    rhs = lane_rhs(kernel.source, lanes=lanes, rows=rows)
    first = rhs.rows
    return "\n".join([
        head.replace("one setup's time loop", f"one setup's time loop, {lanes} runs at once"),
        "",
        f"LANES = {lanes}",
        f"N_REC = {rows.rec}",
        f"N_M = {first['size']}  # rows of the lane buffer M",
        *(f"ROW_{name.upper()} = {first[name]}" for name in ("pf", "s", "ds", "rec")),
        "",
        "",
        rhs.source,
        "",
        LANE_LOOPS,
    ])  # fmt: skip


def lane_module(kernel: Kernel) -> ModuleType | None:
    """The loaded lane module of ``kernel``, or None when its runs go one at a time."""
    if kernel.key not in _MODULES:
        try:
            source = lane_source(kernel)
        except NotLaneable:
            _MODULES[kernel.key] = None
        else:
            modules = [m for m in _IMPORT.findall(source) if m.startswith("tsfault.")]
            _MODULES[kernel.key] = kernel_cache.load(source, modules)
    return _MODULES[kernel.key]


def lane_key(prep: Prepared) -> tuple:
    """Runs with equal keys fit in one lane call."""
    sc, sig = prep.scenario, prep.signals
    return (
        prep.kernel.key, sc.dt, sc.n_steps, sc.method, sc.record_stride,
        sig.FK.tobytes(), sig.FC.tobytes(), sig.FP.shape, sig.W.shape, sig.V.shape,
        sig.dt_w, sig.dt_v, prep.kernel.pi.tobytes(), prep.s0.shape, prep.kernel.pf.shape,
    )  # fmt: skip


def _stack(arrays: Sequence[np.ndarray]) -> np.ndarray:
    return np.ascontiguousarray(np.stack(arrays, axis=-1))


def run_lanes(preps: Sequence[Prepared]) -> list[SimulationResult]:
    """The results of ``preps`` (1 to :data:`LANES` runs with one :func:`lane_key`), computed
    in one lane call: each the result :func:`~tsfault.sim.simulate.run_prepared` gives."""
    if not 1 <= len(preps) <= LANES:
        raise ValueError(f"run_lanes takes 1 to {LANES} runs; got {len(preps)}")
    first = preps[0]
    key = lane_key(first)
    if any(lane_key(p) != key for p in preps[1:]):
        raise ValueError("run_lanes: the runs differ in structure (kernel, step, horizon, ...)")
    module = lane_module(first.kernel)
    if module is None:
        raise NotLaneable(f"the kernel of {first.estimator!r} has no lane form")
    t0 = time.perf_counter()
    S, R, status, k_fail, i_fail, s_last = _lane_call(module, preps, first.scenario.n_steps)
    wall = (time.perf_counter() - t0) / len(preps)
    out = []
    for i, p in enumerate(preps):
        last = np.ascontiguousarray(s_last[:, i])
        rows = (S[i], R[i], int(status[i]), int(k_fail[i]), int(i_fail[i]), last, wall)
        out.append(outcome(p, rows))
    return out


def _lane_call(module, preps: Sequence[Prepared], n_steps: int):
    first = preps[0]
    full = list(preps) + [first] * (LANES - len(preps))  # idle lanes repeat the first run
    sig = first.signals._replace(
        FP=_stack([p.signals.FP for p in full]),
        W=_stack([p.signals.W for p in full]),
        V=_stack([p.signals.V for p in full]),
    )
    sc = first.scenario
    try:
        return module.run_lanes(
            _stack([p.s0 for p in full]), float(sc.dt), int(n_steps), METHODS[sc.method],
            int(sc.record_stride), _stack([p.bound for p in full]),
            _stack([p.kernel.pf for p in full]), first.kernel.pi, sig,
        )  # fmt: skip
    except NumbaError as exc:
        raise explain(exc, first.kernel.source, first.estimator, first.controller) from None


def warm(prep: Prepared) -> bool:
    """Load (or compile) the lane module of ``prep``'s kernel now, with one step (processes
    forked afterwards inherit it); False when its runs go one at a time."""
    module = lane_module(prep.kernel) if prep.scenario.method in METHODS else None
    if module is not None:
        _lane_call(module, [prep], 1)
    return module is not None


def simulate_many(preps: Sequence[Prepared]) -> list[SimulationResult]:
    """The results of ``preps``, in order: the runs that fit together (:func:`lane_key`) go
    :data:`LANES` at a time through :func:`run_lanes`, the others (and those of a kernel
    without a lane form) one at a time through :func:`~tsfault.sim.simulate.run_prepared`;
    either way each gets the result it gets alone."""
    out: list[SimulationResult | None] = [None] * len(preps)
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(preps):
        laneable = p.scenario.method in METHODS and lane_module(p.kernel) is not None
        if laneable:
            groups.setdefault(lane_key(p), []).append(i)
        else:
            out[i] = run_prepared(p)
    for idx in groups.values():
        for k in range(0, len(idx), LANES):
            part = idx[k : k + LANES]
            for i, r in zip(part, run_lanes([preps[i] for i in part]), strict=True):
                out[i] = r
    return out  # type: ignore[return-value]
