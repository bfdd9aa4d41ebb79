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
        if self.method not in METHODS:
            raise InvalidValueError(f"method = {self.method!r}; expected one of {sorted(METHODS)}")
        if int(self.record_stride) != self.record_stride or self.record_stride < 1:
            raise InvalidValueError(f"record_stride = {self.record_stride}; expected an int >= 1")
        if not self.bound > 0:
            raise InvalidValueError(f"bound = {self.bound}; expected > 0")

    @property
    def n_steps(self) -> int:
        return round(self.t_final / self.dt)


def simulate(
    plant: NonlinearPlant, scenario: Scenario, *, estimator=None, controller=None, xhat0=None
) -> SimulationResult:
    """Simulate ``plant`` under ``scenario`` with an optional ``controller`` and ``estimator``.

    The plant is ``ẋ = f(x, u + μ) + ω``, ``y = h(x) + v`` (paper (2)); the estimator sees
    ``u`` and the measured ``y``. Returns a :class:`SimulationResult`; a run that produces a
    non-finite number or leaves a bound returns ``status="diverged"`` instead of raising.
    """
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

    t0 = time.perf_counter()
    S, R, status, k_fail, i_fail, s_last = kernel.run(
        s0,
        scenario.dt,
        scenario.n_steps,
        METHODS[scenario.method],
        int(scenario.record_stride),
        bound,
        plant_tuple(plant),
        prem,
        ts,
        ctrl,
        fault.arrays(),
        (W, V, dt_w, dt_v),
        est,
        filt,
        recon,
    )
    wall = time.perf_counter() - t0
    t = np.arange(S.shape[0]) * scenario.dt * scenario.record_stride
    keep = S.shape[0]
    message, diverged_at, offending = "", None, None
    if status != kernel.STATUS_OK:
        keep = (k_fail - 1) // scenario.record_stride + 1  # rows recorded before the failure
        diverged_at = k_fail * scenario.dt
        offending = _state_name(plant, n_e, order, i_fail)
        if status == kernel.STATUS_NONFINITE:
            bad = np.flatnonzero(~np.isfinite(s_last))
            names = [_state_name(plant, n_e, order, int(i)) for i in bad[:6]]
            more = f" and {bad.size - 6} more" if bad.size > 6 else ""
            message = (
                f"diverged at t = {diverged_at:.6g} s: non-finite values in "
                f"{', '.join(names)}{more}"
            )
        else:
            message = (
                f"diverged at t = {diverged_at:.6g} s: {offending} left the bound "
                f"|.| <= {bound[i_fail]:g}"
            )
    S, R, t = S[:keep], R[:keep], t[:keep]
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
        method=scenario.method,
        wall_time_s=wall,
        extra_states=S[:, n + n_e :],
        meta={
            "scenario": scenario.name,
            "estimator": getattr(estimator, "name", "none"),
            "controller": getattr(controller, "name", "none"),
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
