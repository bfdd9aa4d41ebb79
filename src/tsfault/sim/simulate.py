"""Run one closed-loop scenario through the compiled kernel."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.plant import NonlinearPlant
from tsfault.sim import kernel
from tsfault.sim.assemble import (
    combined_estimate,
    controller_tuple,
    estimator_tuples,
    initial_estimate,
    plant_tuple,
    premise_tuple,
    ts_tuple,
)
from tsfault.sim.result import SimulationResult
from tsfault.sim.signals import FaultProfile, NoiseSpec, as_profile, noise_table

METHODS = {"euler": kernel.EULER, "rk4": kernel.RK4}
#: ``"radau"``: the stiff reference integrator of :mod:`tsfault.sim.implicit` (noise-free only).
ALL_METHODS = (*METHODS, "radau")


@dataclass(frozen=True)
class Scenario:
    """What happens to the plant: horizon, step, initial state, fault and noise.

    ``process_noise`` is added to ``ẋ`` on its state channels (the paper's ``ω(t)``);
    ``measurement_noise`` to ``y``. ``seed`` seeds a :class:`numpy.random.Generator`.
    ``bound``: a state (plant, estimator or filter) whose magnitude exceeds it stops the run as
    ``diverged``. The plant's declared ``bounds`` (the region of its T–S model) do not stop a
    run: leaving the region is reported by the metrics (``region_exit_t``, ``outside_region_s``).
    """

    x0: tuple[float, ...]
    t_final: float = 10.0
    dt: float = 1e-4
    method: str = "rk4"
    fault: FaultProfile | None = None
    process_noise: NoiseSpec | None = None
    measurement_noise: NoiseSpec | None = None
    seed: int | None = 0
    record_stride: int = 1
    bound: float = 1e8
    name: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", tuple(float(v) for v in np.atleast_1d(self.x0)))
        if not all(math.isfinite(v) for v in self.x0):
            raise InvalidValueError(f"x0 = {self.x0} has non-finite entries")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise InvalidValueError(f"dt = {self.dt}; expected a finite value > 0")
        if not (math.isfinite(self.t_final) and self.t_final > 0):
            raise InvalidValueError(f"t_final = {self.t_final}; expected a finite value > 0")
        if self.method not in ALL_METHODS:
            raise InvalidValueError(f"method = {self.method!r}; expected one of {ALL_METHODS}")
        if int(self.record_stride) != self.record_stride or self.record_stride < 1:
            raise InvalidValueError(f"record_stride = {self.record_stride}; expected an int >= 1")
        if not self.bound > 0:
            raise InvalidValueError(f"bound = {self.bound}; expected > 0")

    @property
    def n_steps(self) -> int:
        return round(self.t_final / self.dt)


@dataclass(frozen=True)
class Prepared:
    """A scenario compiled for the kernel: initial augmented state and the component tuples."""

    plant: NonlinearPlant
    scenario: Scenario
    estimator: object
    controller: object
    s0: np.ndarray
    bound: np.ndarray
    parts: tuple  # (plant, prem, ts, ctrl, fault, noise, est, filt, recon, data) kernel tuples
    n_e: int
    order: int
    switch_times: tuple[float, ...]


def closed_loop_data(n: int, m: int, p: int) -> tuple:
    """The kernel's ``data`` tuple for a closed-loop simulation (mode 0, no recorded data)."""
    return (0, 0.0, 1.0, np.zeros((1, m)), np.zeros((1, p)), np.zeros((1, n)), 0)


def prepare(
    plant: NonlinearPlant, scenario: Scenario, *, estimator=None, controller=None, xhat0=None
) -> Prepared:
    """Validate and compile everything one run needs (see :func:`simulate`)."""
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    if len(scenario.x0) != n:
        raise ShapeError(f"x0 has shape ({len(scenario.x0)},); expected ({n},)")
    model = getattr(estimator, "model", None)
    if model is None and controller is not None:
        model = getattr(controller, "model", None)
    fault = as_profile(scenario.fault, m)
    rng = np.random.default_rng(scenario.seed)
    W, dt_w = noise_table(scenario.process_noise, scenario.t_final, n, rng)
    V, dt_v = noise_table(scenario.measurement_noise, scenario.t_final, p, rng)

    est, filt, recon, n_e = estimator_tuples(estimator, plant)
    premise_source = getattr(estimator, "premise_source", "state")
    if model is not None:
        prem = premise_tuple(model.premise, plant, premise_source)
        ts = ts_tuple(model)
    else:
        prem, ts = _trivial_premise(plant)
    ctrl = controller_tuple(controller, plant, model)

    xhat0 = initial_estimate(estimator, plant, scenario.x0, xhat0, n_e)
    order = filt[1]
    s0 = np.concatenate([np.asarray(scenario.x0), xhat0, np.zeros(p * order)])
    if order:  # start the filter at rest on the initial output: w_1 = y(0), higher stages 0
        y0 = plant.output(scenario.x0)
        s0[n + n_e :: order] = y0
    bound = np.full(s0.shape[0], float(scenario.bound))
    switches = sorted(
        {t for term in fault.terms for t in (term.t_on, term.t_off) if 0 < t < scenario.t_final}
    )
    parts = (
        plant_tuple(plant),
        prem,
        ts,
        ctrl,
        fault.arrays(),
        (W, V, dt_w, dt_v),
        est,
        filt,
        recon,
        closed_loop_data(n, m, p),
    )
    return Prepared(
        plant, scenario, estimator, controller, s0, bound, parts, n_e, order, tuple(switches)
    )


def simulate(
    plant: NonlinearPlant, scenario: Scenario, *, estimator=None, controller=None, xhat0=None
) -> SimulationResult:
    """Simulate ``plant`` under ``scenario`` with an optional ``controller`` and ``estimator``.

    The plant is ``ẋ = f(x, u + μ) + ω``, ``y = h(x) + v`` (paper (2)); the estimator sees
    ``u`` and the measured ``y``. Returns a :class:`SimulationResult`; a run that produces a
    non-finite number or leaves a bound returns ``status="diverged"`` instead of raising.
    ``scenario.method == "radau"`` runs the stiff reference integrator instead of the kernel.
    """
    if scenario.method == "radau":
        from tsfault.sim.implicit import simulate_stiff  # the reference builds on this module

        return simulate_stiff(
            plant, scenario, estimator=estimator, controller=controller, xhat0=xhat0, method="Radau"
        )
    prep = prepare(plant, scenario, estimator=estimator, controller=controller, xhat0=xhat0)
    t0 = time.perf_counter()
    S, R, status, k_fail, i_fail, s_last = kernel.run(
        prep.s0,
        scenario.dt,
        scenario.n_steps,
        METHODS[scenario.method],
        int(scenario.record_stride),
        prep.bound,
        *prep.parts,
    )
    wall = time.perf_counter() - t0
    t = np.arange(S.shape[0]) * scenario.dt * scenario.record_stride
    keep = S.shape[0]
    message, diverged_at, offending = "", None, None
    if status != kernel.STATUS_OK:
        keep = (k_fail - 1) // scenario.record_stride + 1  # rows recorded before the failure
        diverged_at = k_fail * scenario.dt
        offending = _state_name(plant, prep.n_e, prep.order, i_fail)
        message = failure_message(prep, status, i_fail, s_last, diverged_at)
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
    )


def failure_message(prep: Prepared, status: int, i_fail: int, s_last, t_fail: float) -> str:
    """``diverged at t = …: …`` naming the offending components of the augmented state."""
    if status == kernel.STATUS_NONFINITE:
        bad = np.flatnonzero(~np.isfinite(s_last))
        names = [_state_name(prep.plant, prep.n_e, prep.order, int(i)) for i in bad[:6]]
        more = f" and {bad.size - 6} more" if bad.size > 6 else ""
        return f"diverged at t = {t_fail:.6g} s: non-finite values in {', '.join(names)}{more}"
    name = _state_name(prep.plant, prep.n_e, prep.order, i_fail)
    return f"diverged at t = {t_fail:.6g} s: {name} left the bound |.| <= {prep.bound[i_fail]:g}"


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
) -> SimulationResult:
    """Wrap recorded rows (augmented states ``S``, signals ``R``) as a SimulationResult."""
    plant, scenario, estimator = prep.plant, prep.scenario, prep.estimator
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    n_e = prep.n_e
    return SimulationResult(
        t=t,
        x=S[:, :n],
        xhat=combined_estimate(estimator, S[:, n : n + n_e], n),
        u=R[:, :m],
        y=R[:, m : m + p],
        mu=R[:, m + p : 2 * m + p],
        muhat=R[:, 2 * m + p : 3 * m + p],
        status="ok" if status == kernel.STATUS_OK else "diverged",
        message=message,
        diverged_at=diverged_at,
        offending=offending,
        dt=scenario.dt,
        steps=scenario.n_steps,
        method=method,
        wall_time_s=wall,
        extra_states=S[:, n + n_e :],
        meta={
            "scenario": scenario.name,
            "estimator": getattr(estimator, "name", "none"),
            "controller": getattr(prep.controller, "name", "none"),
            "region": plant.bounds,
        },
    )


def _state_name(plant: NonlinearPlant, n_e: int, order: int, i: int) -> str:
    n = plant.n_states
    names = plant.state_names
    if i < n:
        return f"state {names[i]}"
    if i < n + n_e:
        j = i - n
        if n_e == n:
            return f"estimate of {names[j]}"
        return f"local estimate x̂_{j // n + 1} of {names[j % n]}"
    k = i - n - n_e
    return f"derivative filter stage {k % order + 1} of output {k // order + 1}"


def _trivial_premise(plant: NonlinearPlant):
    """One rule with weight 1, for runs without a T–S model."""
    from tsfault.model.membership import FuzzyPartition, MembershipFunction, Premise

    one = MembershipFunction.trapezoid(-math.inf, -math.inf, math.inf, math.inf)
    premise = Premise.grid(("0",), (FuzzyPartition("one", -1.0, 1.0, (one,)),))
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    ts = (np.zeros((1, n, n)), np.zeros((1, n, m)), np.zeros((1, p, n)))
    return premise_tuple(premise, plant, "state"), ts
