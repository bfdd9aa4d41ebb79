"""Run one closed-loop scenario through the kernel specialised to its setup."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np
from numba.core.errors import NumbaError
from numpy.typing import ArrayLike

from tsfault.control.base import (
    Controller,
    compensates,
    controller_initial_state,
    controller_model,
    controller_state_names,
)
from tsfault.errors import InvalidValueError, ShapeError
from tsfault.estimators.base import Estimator, enforce_step_check
from tsfault.limits import check_allocation
from tsfault.model.plant import NonlinearPlant, not_a_plant
from tsfault.sim.compile_error import explain
from tsfault.sim.known_signals import KnownSignal, signal_table
from tsfault.sim.premise_check import premise_source, undefined_premise
from tsfault.sim.result import SimulationResult
from tsfault.sim.runtime import EULER, RK4
from tsfault.sim.signals import (
    FaultProfile,
    NoiseSpec,
    Signals,
    as_profile,
    noise_table,
    with_disturbances,
)
from tsfault.sim.specialise import Kernel, specialise

if TYPE_CHECKING:
    from tsfault.model.ts_model import TSModel

METHODS = {"euler": EULER, "rk4": RK4}
#: ``"radau"``: the stiff reference integrator of :mod:`tsfault.sim.implicit` (noise-free only).
ALL_METHODS = (*METHODS, "radau")


@dataclass(frozen=True)
class Scenario:
    """What happens to the plant: horizon, step, initial state, fault and noise.

    ``disturbance``: the plant's disturbance inputs ``d(t)`` (a :class:`FaultProfile` on its
    ``q`` disturbance channels; zero if ``None``), which enter ``f`` but no estimator sees.
    ``process_noise`` is added to ``ẋ`` on its state channels (the paper's ``ω(t)``);
    ``measurement_noise`` to ``y``. ``seed`` seeds a :class:`numpy.random.Generator`.
    ``bound``: a state (plant, estimator or filter) whose magnitude exceeds it stops the run as
    ``diverged``. The plant's declared ``bounds`` (the region of its T–S model) do not stop a
    run: leaving the region is reported by the metrics (``region_exit_t``, ``outside_region_s``).

    ``dt`` must divide ``t_final`` (within a relative ``1e-9``): otherwise the run would end
    before or after ``t_final``. ``allow_partial_step = True`` accepts such a pair and runs the
    whole steps that fit, ending at ``n_steps * dt <= t_final``.

    ``signals``: the plant's known signals (its last ``plant.n_signals`` disturbance inputs,
    in order), sampled before the run (:mod:`tsfault.sim.known_signals`).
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
    allow_partial_step: bool = False
    disturbance: FaultProfile | None = None
    signals: tuple[KnownSignal, ...] = ()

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
        seed = self.seed
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise InvalidValueError(f"seed = {seed!r}; expected an integer >= 0 (or None)")
        steps_of(self.t_final, self.dt, partial=self.allow_partial_step)

    @property
    def n_steps(self) -> int:
        return steps_of(self.t_final, self.dt, partial=self.allow_partial_step)


#: Most steps one run may take (beyond it ``t_final / dt`` is no longer an exact count).
MAX_STEPS = 2**53

#: Relative tolerance of "dt divides t_final".
STEP_TOLERANCE = 1e-9


def steps_of(t_final: float, dt: float, *, partial: bool = False) -> int:
    """The number of steps of ``dt`` from 0 to ``t_final``; InvalidValueError if ``dt`` does not
    divide ``t_final`` within :data:`STEP_TOLERANCE` (unless ``partial``: then the whole steps
    that fit), if no step fits, or if there are more than :data:`MAX_STEPS`."""
    ratio = t_final / dt
    if not ratio <= MAX_STEPS:
        raise InvalidValueError(
            f"dt = {dt!r} s and t_final = {t_final!r} s make {ratio:.3g} steps; at most "
            f"{MAX_STEPS:.3g} are possible: raise dt or shorten t_final"
        )
    n = round(ratio)
    if n >= 1 and abs(ratio - n) <= STEP_TOLERANCE * max(ratio, 1.0):
        return n
    if ratio < 1:
        raise InvalidValueError(
            f"dt = {dt!r} s is longer than t_final = {t_final!r} s: not one step fits"
        )
    if partial:
        return math.floor(ratio)
    raise InvalidValueError(
        f"dt = {dt!r} s does not divide t_final = {t_final!r} s ({ratio:.10g} steps): the "
        f"run would end at {n * dt:g} s instead; choose a dt that divides t_final, or allow a "
        "horizon of whole steps (--allow-partial-step, allow_partial_step = true)"
    )


@dataclass(frozen=True)
class Prepared:
    """A scenario compiled for its kernel: initial augmented state, parameters and signals.

    ``signals``: what the scenario feeds the kernel (:class:`Signals`).
    """

    plant: NonlinearPlant
    scenario: Scenario
    estimator: Estimator | None
    controller: Controller | None
    kernel: Kernel
    s0: np.ndarray
    bound: np.ndarray
    signals: Signals
    switch_times: tuple[float, ...]

    def run(self, s0=None, n_steps=None, *, signals=None, dt=None, method=None, stride=None):
        """Run the compiled loop: ``(S, R, status, k_fail, i_fail, s_last)``
        (KernelCompileError, naming the estimator's kind and the generated line, if the
        setup's generated code does not compile)."""
        try:
            return self._run(s0, dt, n_steps, method, stride, signals)
        except NumbaError as exc:
            raise explain(exc, self.kernel.source, self.estimator, self.controller) from None

    def _run(self, s0, dt, n_steps, method, stride, signals):
        sc = self.scenario
        dt = float(sc.dt if dt is None else dt)
        return self.kernel.run(
            self.s0 if s0 is None else s0,
            dt,
            int(sc.n_steps if n_steps is None else n_steps),
            METHODS[sc.method if method is None else method],
            int(sc.record_stride if stride is None else stride),
            update_stride(self.estimator, dt) if self.kernel.has_update else 0,
            self.bound,
            self.signals if signals is None else signals,
        )

    def evaluate(self, t: float, t_step: float, s) -> tuple[np.ndarray, np.ndarray]:
        """One right-hand-side evaluation ``(ds, rec)`` (for outside integrators)."""
        try:
            return self.kernel.module.evaluate(
                float(t), float(t_step), np.ascontiguousarray(s, dtype=float), self.kernel.pf,
                self.kernel.pi, self.signals,
            )  # fmt: skip
        except NumbaError as exc:
            raise explain(exc, self.kernel.source, self.estimator, self.controller) from None

    @property
    def parameter_faults(self) -> tuple[str, ...]:
        """The plant's parameters with a parametric fault (:mod:`tsfault.sim.parametric`)."""
        return tuple(self.plant.parameter_faults)

    def estimate(self, xs: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``x̂`` of recorded estimator states ``xs`` and outputs ``y`` (``xs`` itself without
        an estimator)."""
        return xs if self.estimator is None else self.estimator.estimate_from(xs, y)

    def labels(self) -> dict:
        """What a result says of the run: scenario, estimator and controller names, the
        plant's region and channel names (``SimulationResult.meta``)."""
        plant, k = self.plant, self.kernel
        return {
            "scenario": self.scenario.name,
            "estimator": "none" if self.estimator is None else self.estimator.name,
            "controller": "none" if self.controller is None else self.controller.name,
            "region": plant.bounds,
            "names": {
                "states": plant.state_names,
                "inputs": plant.input_names,
                "outputs": tuple(plant.output_names or ()),
                "disturbances": plant.disturbance_names,
                "controller_states": controller_state_names(self.controller, plant)
                if "xc" in k.states
                else (),
            },
        }

    def state_name(self, i: int) -> str:
        """Name of component ``i`` of the augmented state."""
        blocks, est = self.kernel.states, self.estimator
        if "xc" in blocks and i >= blocks["xc"].offset:
            return controller_state_names(self.controller, self.plant)[i - blocks["xc"].offset]
        if i < blocks["xs"].offset or est is None:
            return f"state {self.plant.state_names[i]}"
        if i < blocks["xd"].offset:
            return est.state_names(self.plant)[i - blocks["xs"].offset]
        k = i - blocks["xd"].offset
        derivative = est.derivative
        return (
            f"derivative state {k}"
            if derivative is None
            else derivative.state_name(k, self.plant.n_outputs)
        )


def model_of(estimator: Estimator | None, controller: Controller | None) -> TSModel | None:
    """The T–S model whose premises give the weights: the estimator's, else the controller's."""
    if estimator is not None:
        return estimator.model
    return controller_model(controller)


def check_setup(
    plant: NonlinearPlant,
    scenario: Scenario,
    estimator: Estimator | None,
    controller: Controller | None,
) -> None:
    """Refuse a setup whose parts do not fit together (sizes, types, applicability)."""
    if not isinstance(plant, NonlinearPlant):
        raise InvalidValueError(not_a_plant(plant))
    if len(scenario.x0) != plant.n_states:
        raise ShapeError(f"x0 has shape ({len(scenario.x0)},); expected ({plant.n_states},)")
    if estimator is not None and not isinstance(estimator, Estimator):
        raise TypeError(f"unsupported estimator {type(estimator).__name__}")
    if controller is not None and not isinstance(controller, Controller):
        raise TypeError(f"unsupported controller {type(controller).__name__}")
    if compensates(controller) and estimator is None:
        raise InvalidValueError(
            f"controller {cast(Controller, controller).name!r} compensates the fault estimate: "
            "give an estimator"
        )
    if estimator is not None:
        estimator.check_applies(plant)
        check_step(estimator, scenario.dt, scenario.method)
        if scenario.method != "radau":
            update_stride(estimator, scenario.dt)


def check_step(estimator: Estimator, dt: float, method: str) -> None:
    """Refuse (InvalidValueError) a fixed step at which the estimator's explicit integration is
    unstable, warn (:class:`~tsfault.estimators.base.StepWarning`) where it is stable but
    degraded: its ``check_step`` (which covers its derivative estimator)."""
    enforce_step_check(estimator.check_step(float(dt), method))


def update_stride(estimator: Estimator, dt: float, *, exact_one: bool = False) -> int:
    """Steps of ``dt`` per sample period of the estimator's discrete update (0: it has none).

    InvalidValueError unless the sample time is a whole number ``k >= 1`` of steps (to 1e-9
    relative); with ``exact_one`` (recorded samples, each one a measurement) ``k`` must be 1.
    """
    ts = estimator.sample_time
    if ts is None:
        return 0
    k = round(ts / dt)
    if k < 1 or abs(ts - k * dt) > 1e-9 * ts or (exact_one and k != 1):
        want = "equal to" if exact_one else "a whole multiple of"
        raise InvalidValueError(
            f"estimator {estimator.name!r}: its sample_time {ts:g} s must be {want} the step "
            f"dt = {dt:g} s (its discrete update runs on the step grid); set sample_time or dt"
        )
    return int(k)


def check_size(kernel: Kernel, scenario: Scenario, n: int, p: int) -> int:
    """Refuse (ResourceLimitError) a run whose recorded rows (augmented state and signals) and
    noise tables exceed the memory limit of :mod:`tsfault.limits`, before allocating them."""
    rows = scenario.n_steps // scenario.record_stride + 1
    blocks = {"recorded": (rows, kernel.states.size + kernel.record.size)}
    for label, spec, width in (
        ("process noise", scenario.process_noise, n),
        ("measurement noise", scenario.measurement_noise, p),
    ):
        if spec is not None:
            blocks[label] = (math.floor(scenario.t_final / spec.sample_time + 1e-9) + 1, width)
    return check_allocation(
        blocks,
        what=f"t_final = {scenario.t_final:g} s at dt = {scenario.dt:g} s "
        f"({scenario.n_steps} steps)",
        hint="shorten t_final, raise dt or record fewer steps (record_stride)",
    )


def bind(
    kernel: Kernel,
    plant: NonlinearPlant,
    scenario: Scenario,
    *,
    estimator: Estimator | None,
    controller: Controller | None,
    xhat0: ArrayLike | None,
) -> Prepared:
    """The run-time arrays of ``scenario`` for a compiled ``kernel`` of the same setup: initial
    augmented state, bound, fault and noise signals (drawn from the scenario's seed)."""
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    check_size(kernel, scenario, n, p)
    fault = with_disturbances(
        as_profile(scenario.fault, m), scenario.disturbance, plant.n_disturbances
    )
    rng = np.random.default_rng(scenario.seed)
    W, dt_w = noise_table(scenario.process_noise, scenario.t_final, n, rng)
    V, dt_v = noise_table(scenario.measurement_noise, scenario.t_final, p, rng)
    parts = [np.asarray(scenario.x0)]
    if estimator is not None:
        parts.append(estimator.initial_state(plant, scenario.x0, xhat0))
        if estimator.derivative is not None:  # at rest on the initial output
            parts.append(estimator.derivative.initial_state(plant.output(scenario.x0)))
    if "xc" in kernel.states:
        parts.append(controller_initial_state(controller, plant))
    s0 = np.concatenate(parts)
    if s0.shape[0] != kernel.states.size:
        raise ShapeError(f"xhat0 gives {s0.shape[0]} states; expected {kernel.states.size}")
    bound = np.full(s0.shape[0], float(scenario.bound))
    switches = sorted(
        {t for term in fault.terms for t in (term.t_on, term.t_off) if 0 < t < scenario.t_final}
    )
    sig = Signals.make(fault, W, V, dt_w, dt_v, *known_table(plant, scenario, kernel.source))
    return Prepared(plant, scenario, estimator, controller, kernel, s0, bound, sig, tuple(switches))


def known_table(
    plant: NonlinearPlant, scenario: Scenario, kernel_source: str = "sig.SG"
) -> tuple[np.ndarray, float]:
    """The known signals of ``scenario`` sampled for the kernel (``(SG, dt_sg)``); ShapeError
    unless they are the plant's ``n_signals`` signal inputs, by name and in order (a kernel
    that does not read them, on recorded data, takes none)."""
    want = plant.disturbance_names[plant.n_disturbances - plant.n_signals :]
    have = tuple(s.name for s in scenario.signals)
    if not have and "sig.SG" not in kernel_source:  # recorded data: the model at nominal
        return signal_table((), scenario.t_final, scenario.dt)
    if have != want:
        raise ShapeError(
            f"the scenario gives the known signals {have}; the plant reads {want}"
        )
    return signal_table(scenario.signals, scenario.t_final, scenario.dt)


def prepare(
    plant: NonlinearPlant,
    scenario: Scenario,
    *,
    estimator: Estimator | None = None,
    controller: Controller | None = None,
    xhat0: ArrayLike | None = None,
    mode: str = "closed-loop",
) -> Prepared:
    """Validate, specialise and compile everything one run needs (see :func:`simulate`)."""
    check_setup(plant, scenario, estimator, controller)
    model = model_of(estimator, controller)
    if mode == "closed-loop":
        start = scenario.x0 if premise_source(estimator) == "state" else xhat0
        problem = None if start is None else undefined_premise(model, plant, np.ravel(start))
        if problem is not None:
            what = "x0" if premise_source(estimator) == "state" else "xhat0"
            raise InvalidValueError(
                f"the rule weights are undefined at {what}: {problem}; start where every "
                "premise variable is defined, or change the premise variable"
            )
    kernel = specialise(plant, estimator=estimator, controller=controller, model=model, mode=mode)
    return bind(kernel, plant, scenario, estimator=estimator, controller=controller, xhat0=xhat0)


def simulate(
    plant: NonlinearPlant,
    scenario: Scenario,
    *,
    estimator: Estimator | None = None,
    controller: Controller | None = None,
    xhat0: ArrayLike | None = None,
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
    return run_prepared(prep)


# the rows of a run become its result in tsfault.sim.outcome (shared with cached runs)
from tsfault.sim.outcome import (  # noqa: E402, F401
    failure_message,
    outcome,
    package,
    premise_cause,
    reference_fault,
    run_prepared,
    timed_run,
)
