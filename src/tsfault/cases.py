"""Built-in cases: the paper's examples wired into runnable scenarios.

A case is a name, a one-line description and a builder that returns everything
:func:`tsfault.sim.simulate.simulate` needs. The examples' numbers live in
:mod:`tsfault.examples`; this module only assembles them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.errors import UnknownCaseError
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.metrics import DEFAULT_WINDOW
from tsfault.sim.signals import NoiseSpec
from tsfault.sim.simulate import Scenario

DEFAULT_DT = 1e-4


@dataclass(frozen=True)
class CaseSetup:
    """Everything one run needs."""

    plant: Any
    scenario: Scenario
    estimator: Any = None
    controller: Any = None
    xhat0: Any = None
    eval_window: tuple[float, float] = DEFAULT_WINDOW
    notes: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    build: Callable[[], CaseSetup]
    example: int


_REGISTRY: dict[str, Case] = {}


def register(name: str, description: str, *, example: int):
    def deco(fn: Callable[[], CaseSetup]) -> Callable[[], CaseSetup]:
        if name in _REGISTRY:
            raise ValueError(f"case {name!r} registered twice")
        _REGISTRY[name] = Case(name, description, fn, example)
        return fn

    return deco


def all_cases() -> list[Case]:
    _load()
    return list(_REGISTRY.values())


def get_case(name: str) -> Case:
    _load()
    if name not in _REGISTRY:
        raise UnknownCaseError(
            f"unknown case {name!r}; known cases: {', '.join(sorted(_REGISTRY))} "
            f"(see `tsfault cases`)"
        )
    return _REGISTRY[name]


def build_case(
    name: str,
    *,
    dt: float | None = None,
    t_final: float | None = None,
    seed: int | None = None,
    method: str | None = None,
) -> CaseSetup:
    """Build case ``name``, optionally overriding the step, horizon, seed and method."""
    setup = get_case(name).build()
    changes: dict[str, Any] = {}
    if dt is not None:
        changes["dt"] = dt
    if t_final is not None:
        changes["t_final"] = t_final
    if seed is not None:
        changes["seed"] = seed
    if method is not None:
        changes["method"] = method
    if changes:
        setup = replace(setup, scenario=replace(setup.scenario, **changes))
    return setup


def _load() -> None:
    """Register the built-in cases (on first use, so importing tsfault stays cheap)."""
    if _REGISTRY:
        return
    _register_example1()
    _register_example2()


#: Default noise of the ``-noise`` variants: the paper's "band-limited white noise with power
#: 0.001" on every state equation (Example 1: ω1, ω2; Example 2: ω(t) added to ẋ). The sample
#: time is not given in the paper; 1 ms is our choice (docs/paper-notes.md).
NOISE_SAMPLE_TIME = 1e-3


def _noise(power: float, n_states: int) -> NoiseSpec:
    return NoiseSpec(power=power, sample_time=NOISE_SAMPLE_TIME, channels=tuple(range(n_states)))


def _register_example1() -> None:
    from tsfault.examples import paper_example1 as ex

    def setup(fault: str, noise: bool) -> CaseSetup:
        plant = ex.plant()
        model = ex.ts_model_published()
        scenario = Scenario(
            x0=tuple(ex.X0),
            t_final=ex.T_FINAL,
            dt=DEFAULT_DT,
            method="rk4",
            fault=ex.fault_profile(fault),
            process_noise=_noise(ex.NOISE_POWER, plant.n_states) if noise else None,
            name=f"example 1, {fault} fault",
        )
        return CaseSetup(
            plant=plant,
            scenario=scenario,
            estimator=TSLuenbergerObserver(model, ex.OBSERVER_GAINS, premise_source="state"),
            controller=PDCController(ex.PDC_GAINS, feedback="estimate"),
            xhat0=tuple(ex.XHAT0),
        )

    for noise in (False, True):
        suffix = "-noise" if noise else ""
        register(
            f"ex1-luenberger{suffix}",
            "Example 1, constant fault, T–S Luenberger observer with the paper's K_i, "
            f"PDC on x̂{', noise' if noise else ''} (no fault estimate)",
            example=1,
        )(lambda noise=noise: setup("constant", noise))


def _register_example2() -> None:
    from tsfault.examples import paper_example2 as ex

    def setup(noise: bool, feedback: str) -> CaseSetup:
        plant = ex.plant()
        model = ex.ts_model_published()
        scenario = Scenario(
            x0=tuple(ex.X0),
            t_final=ex.T_FINAL,
            dt=DEFAULT_DT,
            method="rk4",
            fault=ex.fault_profile("paper"),
            process_noise=_noise(ex.NOISE_POWER, plant.n_states) if noise else None,
            name="example 2, paper faults",
        )
        tau = ex.backstepping_controller()
        controller = ExpressionController(
            tau,
            plant.states,
            ex.T,
            feedback=feedback,
            name="backstepping on " + ("x̂" if feedback == "estimate" else "x"),
        )
        return CaseSetup(
            plant=plant,
            scenario=scenario,
            estimator=TSLuenbergerObserver(model, ex.PAPER_OBSERVER_GAINS, premise_source="state"),
            controller=controller,
            xhat0=tuple(ex.XHAT0),
        )

    for noise in (False, True):
        suffix = "-noise" if noise else ""
        register(
            f"ex2-luenberger{suffix}",
            "Example 2, robot, T–S Luenberger observer with the paper's L_i, backstepping "
            f"on the measured x{', noise' if noise else ''} (no fault estimate)",
            example=2,
        )(lambda noise=noise: setup(noise, "state"))
    register(
        "ex2-luenberger-xhat",
        "Example 2 as ex2-luenberger but backstepping on x̂, which the unestimated fault biases",
        example=2,
    )(lambda: setup(False, "estimate"))
