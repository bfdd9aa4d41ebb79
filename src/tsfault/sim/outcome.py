"""From the compiled loop's recorded rows to a :class:`~tsfault.sim.result.SimulationResult`:
the time grid, the blocks of the augmented state and record, and the message of a run that
failed. Used by every run, live (:class:`~tsfault.sim.simulate.Prepared`) or loaded from the
cache (:class:`~tsfault.sim.frozen.FrozenRun`); cheap to import."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from tsfault.sim.result import SimulationResult
from tsfault.sim.runtime import STATUS_NONFINITE, STATUS_OK
from tsfault.sim.status import Status

if TYPE_CHECKING:
    from tsfault.model.plant import NonlinearPlant
    from tsfault.sim.kernel import Kernel
    from tsfault.sim.simulate import Prepared

__all__ = ["failure_message", "outcome", "package", "premise_cause", "run_prepared", "timed_run"]


def run_prepared(prep: Prepared) -> SimulationResult:
    """Run the compiled loop of ``prep`` and package the result (see :func:`simulate`)."""
    return outcome(prep, timed_run(prep))


def timed_run(prep: Prepared) -> tuple:
    """``(S, R, status, k_fail, i_fail, s_last, wall, compile)``: the compiled loop's rows, the
    wall time of its run, and that of a first call of no steps before it, which compiles the
    loop or loads it from the cache (numba compiles on the first call: timed with the run, a
    run that diverged at its first step took the 23 s of its compilation; a ready loop's
    first call takes microseconds). A run loaded whole from the cache has no such call."""
    compile_s = 0.0
    if hasattr(prep, "_run"):  # a Prepared (a FrozenRun's loop is loaded with it)
        t0 = time.perf_counter()
        prep.run(n_steps=0)
        compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rows = prep.run()
    return (*rows, time.perf_counter() - t0, compile_s)


def outcome(prep: Prepared, rows: tuple) -> SimulationResult:
    """The :class:`SimulationResult` of the rows of :func:`timed_run` (a failed run's message
    names the offending state and, for non-finite values, the premise's cause)."""
    S, R, status, k_fail, i_fail, s_last, wall, *more = rows
    scenario = prep.scenario
    t = np.arange(S.shape[0]) * scenario.dt * scenario.record_stride
    keep = S.shape[0]
    message, diverged_at, offending = "", None, None
    if status != STATUS_OK:
        keep = (k_fail - 1) // scenario.record_stride + 1  # rows recorded before the failure
        diverged_at = k_fail * scenario.dt
        offending = prep.state_name(i_fail)
        message = failure_message(prep, status, i_fail, s_last, diverged_at)
        if status == STATUS_NONFINITE:
            message += premise_cause(prep, S[:keep], s_last)
    return package(
        prep,
        t[:keep],
        S[:keep],
        R[:keep],
        status=status,
        message=message,
        diverged_at=diverged_at,
        offending=offending,
        wall=wall,
        method=scenario.method,
        compile_s=more[0] if more else 0.0,
    )


def premise_cause(prep: Prepared, S, s_last) -> str:
    """``"; cause: premise variable ... is nan at ..."`` when the premise variables are undefined
    at the failing or the last recorded state (plant state or estimate, by the premise
    source), else ``""``."""
    from tsfault.sim.premise_check import premise_source, undefined_premise
    from tsfault.sim.simulate import model_of

    model = model_of(prep.estimator, prep.controller)
    if model is None:
        return ""
    k = prep.kernel
    rows = [np.asarray(s_last, dtype=float)] + ([S[-1]] if len(S) else [])
    for s in rows:
        if prep.estimator is None or premise_source(prep.estimator) == "state":
            x = k.block(s[None, :], "x")[0]
        else:
            xs = k.block(s[None, :], "xs")
            x = prep.estimator.estimate_from(
                xs, prep.plant.output(k.block(s[None, :], "x")[0])[None, :]
            )[0]
        problem = undefined_premise(model, prep.plant, x)
        if problem is not None:
            return f"; cause: {problem} (the rule weights are undefined there)"
    return ""


_SIGNALS = ("u", "y", "mu", "muhat")


def failure_message(prep: Prepared, status: int, i_fail: int, s_last, t_fail: float) -> str:
    """``diverged at t = …: …`` naming the offending components of the augmented state."""
    if status == STATUS_NONFINITE:
        bad = np.flatnonzero(~np.isfinite(s_last))
        names = [prep.state_name(int(i)) for i in bad[:6]]
        more = f" and {bad.size - 6} more" if bad.size > 6 else ""
        return f"diverged at t = {t_fail:.6g} s: non-finite values in {', '.join(names)}{more}"
    name = prep.state_name(i_fail)
    return f"diverged at t = {t_fail:.6g} s: {name} left the bound |.| <= {prep.bound[i_fail]:g}"


def reference_fault(plant: NonlinearPlant, x, R, k: Kernel) -> tuple[np.ndarray, dict]:
    """The reference fault of a plant with parametric faults: the actuator fault plus the
    input-equivalent of the parameter changes (:mod:`tsfault.sim.parametric`), and what of
    them no input explains."""
    from tsfault.sim.parametric import input_equivalent

    mu = k.signal(R, "mu")
    eq, unmatched = input_equivalent(plant, x, k.signal(R, "u") + mu, k.signal(R, "dist"))
    finite = unmatched[np.isfinite(unmatched)]
    worst = float(finite.max()) if finite.size else 0.0
    note = {
        "parameters": list(plant.parameter_faults),
        "reference": "mu + the input-equivalent of the parameter changes (G^+ delta f)",
        "max_unmatched_relative": worst,
    }
    return mu + eq, note


def package(
    prep: Prepared,
    t,
    S,
    R,
    *,
    status: int,
    message: str,
    diverged_at,
    offending,
    wall: float,
    method: str,
    compile_s: float = 0.0,
) -> SimulationResult:
    """Wrap recorded rows (augmented states ``S``, signals ``R``) as a SimulationResult.

    Reads what ``prep`` says of itself (:meth:`~tsfault.sim.simulate.Prepared.labels`,
    ``estimate``, ``parameter_faults``), so a prepared run loaded from the cache
    (:class:`~tsfault.sim.frozen.FrozenRun`) packages its rows with this same code."""
    scenario, k = prep.scenario, prep.kernel
    xs = k.block(S, "xs")
    mu, meta = k.signal(R, "mu"), {}
    if prep.parameter_faults and "dist" in k.record:
        mu, meta["parametric_fault"] = reference_fault(prep.plant, k.block(S, "x"), R, k)
    return SimulationResult(
        t=t,
        x=k.block(S, "x"),
        xhat=prep.estimate(xs, k.signal(R, "y")),
        u=k.signal(R, "u"),
        y=k.signal(R, "y"),
        mu=mu,
        muhat=k.signal(R, "muhat"),
        status=Status.OK if status == STATUS_OK else Status.DIVERGED,
        message=message,
        diverged_at=diverged_at,
        offending=offending,
        dt=scenario.dt,
        steps=scenario.n_steps,
        method=method,
        wall_time_s=wall,
        extra_states=k.block(S, "xd"),
        controller_states=k.block(S, "xc") if "xc" in k.states else S[:, :0],
        extra_signals={r: k.signal(R, r) for r in k.record.blocks if r not in _SIGNALS},
        meta={**meta, **prep.labels(), "compile_time_s": compile_s},
    )
