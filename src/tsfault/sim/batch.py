"""Many runs of one setup through one compiled kernel: only the run-time arrays change per run.

:func:`~tsfault.sim.simulate.prepare` specialises (generates, hashes and loads) the kernel of a
setup, which costs tens of milliseconds of code generation per call. A study (Monte Carlo,
sweeps over x0, noise, faults, τ, ...) runs the *same* structure many times; :class:`Batch`
specialises once and, per run, only builds the arrays the compiled ``run`` takes: the initial
augmented state ``s0``, the bound, the signals (fault arrays, noise tables drawn from the
scenario's seed) and, when the plant's parameters change, the parameter vector ``pf`` (by
generating the changed plant's source again; the same structure loads the same module).

Every run gives exactly the numbers :func:`~tsfault.sim.simulate.simulate` gives for the same
arguments: the arrays are built as :func:`~tsfault.sim.simulate.prepare` builds them (the tests
compare them field by field) and the results are packaged by the same functions.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from tsfault.errors import ShapeError
from tsfault.model.plant import NonlinearPlant
from tsfault.sim.result import SimulationResult
from tsfault.sim.runtime import STATUS_OK
from tsfault.sim.signals import as_profile, noise_table
from tsfault.sim.simulate import (
    Prepared,
    Scenario,
    Signals,
    failure_message,
    model_of,
    package,
    prepare,
    simulate,
)
from tsfault.sim.specialise import specialise


class Batch:
    """The kernel of one (plant, estimator, controller) compiled once, for many scenarios.

    ``plant``, ``scenario`` and ``xhat0`` are the template: :meth:`prepared` and
    :meth:`simulate` take another scenario (any x0, seed, noise, fault, horizon, step, method),
    another initial estimate and a plant with the same equations but other parameter values.
    The estimator and the controller are fixed.
    """

    def __init__(
        self, plant: NonlinearPlant, scenario: Scenario, *, estimator=None, controller=None,
        xhat0=None,
    ) -> None:  # fmt: skip
        self.plant = plant
        self.estimator = estimator
        self.controller = controller
        self.xhat0 = xhat0
        self.template: Prepared = prepare(
            plant, scenario, estimator=estimator, controller=controller, xhat0=xhat0
        )

    @property
    def kernel(self):
        """The template's compiled kernel (its ``module.run`` serves every run)."""
        return self.template.kernel

    def warm(self) -> None:
        """Load (or compile) the template kernel's machine code now, with one step; processes
        forked afterwards inherit it."""
        self.template.run(n_steps=1)

    def prepared(
        self, scenario: Scenario, *, plant: NonlinearPlant | None = None, xhat0=None
    ) -> Prepared:
        """What :func:`~tsfault.sim.simulate.prepare` returns for ``scenario`` (and ``plant``,
        ``xhat0``; default the template's), without specialising the kernel again unless the
        plant's parameters differ."""
        plant = self.plant if plant is None else plant
        xhat0 = self.xhat0 if xhat0 is None else xhat0
        est, ctrl = self.estimator, self.controller
        n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
        if len(scenario.x0) != n:
            raise ShapeError(f"x0 has shape ({len(scenario.x0)},); expected ({n},)")
        kernel = self.kernel
        if plant is not self.plant:  # other parameter values: their pf (and maybe structure)
            if est is not None:
                est.check_applies(plant)
            kernel = specialise(plant, estimator=est, controller=ctrl, model=model_of(est, ctrl))
        # as in prepare(): the same draws in the same order
        fault = as_profile(scenario.fault, m)
        rng = np.random.default_rng(scenario.seed)
        W, dt_w = noise_table(scenario.process_noise, scenario.t_final, n, rng)
        V, dt_v = noise_table(scenario.measurement_noise, scenario.t_final, p, rng)
        parts = [np.asarray(scenario.x0)]
        if est is not None:
            parts.append(est.initial_state(plant, scenario.x0, xhat0))
            if est.derivative is not None:
                parts.append(est.derivative.initial_state(plant.output(scenario.x0)))
        s0 = np.concatenate(parts)
        if s0.shape[0] != kernel.states.size:
            raise ShapeError(f"xhat0 gives {s0.shape[0]} states; expected {kernel.states.size}")
        bound = np.full(s0.shape[0], float(scenario.bound))
        switches = sorted(
            {t for term in fault.terms for t in (term.t_on, term.t_off) if 0 < t < scenario.t_final}
        )
        return replace(
            self.template,
            plant=plant,
            scenario=scenario,
            kernel=kernel,
            s0=s0,
            bound=bound,
            signals=Signals.make(fault, W, V, dt_w, dt_v),
            switch_times=tuple(switches),
        )

    def simulate(
        self, scenario: Scenario, *, plant: NonlinearPlant | None = None, xhat0=None
    ) -> SimulationResult:
        """:func:`~tsfault.sim.simulate.simulate` of ``scenario`` through this batch's kernel."""
        if scenario.method == "radau":  # the stiff reference integrator specialises itself
            return simulate(
                self.plant if plant is None else plant,
                scenario,
                estimator=self.estimator,
                controller=self.controller,
                xhat0=self.xhat0 if xhat0 is None else xhat0,
            )
        prep = self.prepared(scenario, plant=plant, xhat0=xhat0)
        t0 = time.perf_counter()
        S, R, status, k_fail, i_fail, s_last = prep.run()
        wall = time.perf_counter() - t0
        # as in simulate()
        t = np.arange(S.shape[0]) * scenario.dt * scenario.record_stride
        keep = S.shape[0]
        message, diverged_at, offending = "", None, None
        if status != STATUS_OK:
            keep = (k_fail - 1) // scenario.record_stride + 1
            diverged_at = k_fail * scenario.dt
            offending = prep.state_name(i_fail)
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
