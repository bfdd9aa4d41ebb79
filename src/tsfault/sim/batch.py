"""Many runs of one setup through one compiled kernel: only the run-time arrays change per run.

:func:`~tsfault.sim.simulate.prepare` specialises (generates, hashes and loads) the kernel of a
setup, which costs tens of milliseconds of code generation per call. A study (Monte Carlo,
sweeps over x0, noise, faults, τ, ...) runs the *same* structure many times; :class:`Batch`
specialises once and, per run, only builds the arrays the compiled ``run`` takes: the initial
augmented state ``s0``, the bound, the signals (fault arrays, noise tables drawn from the
scenario's seed) and, when the plant's parameters change, the parameter vector ``pf`` (by
generating the changed plant's source again; the same structure loads the same module).

Every run gives exactly the numbers :func:`~tsfault.sim.simulate.simulate` gives for the same
arguments: the arrays are built by the same :func:`~tsfault.sim.simulate.bind` and the results
packaged by the same :func:`~tsfault.sim.simulate.run_prepared`.
"""

from __future__ import annotations

from tsfault.model.plant import NonlinearPlant
from tsfault.sim.result import SimulationResult
from tsfault.sim.simulate import (
    Prepared,
    Scenario,
    bind,
    check_setup,
    model_of,
    prepare,
    run_prepared,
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
        check_setup(plant, scenario, est, ctrl)
        kernel = self.kernel
        if plant is not self.plant:  # other parameter values: their pf (and maybe structure)
            kernel = specialise(plant, estimator=est, controller=ctrl, model=model_of(est, ctrl))
        return bind(kernel, plant, scenario, estimator=est, controller=ctrl, xhat0=xhat0)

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
        return run_prepared(self.prepared(scenario, plant=plant, xhat0=xhat0))
