"""The cases of ``tsfault bench``: an alias of :data:`DEFAULT_CASES`, a built-in case (its
estimator supplies the T–S model) or a TOML configuration, as a :class:`BenchCase` whose
controller runs on the true state (see :mod:`tsfault.bench.study` for why)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from tsfault.errors import InvalidValueError, UnknownCaseError
from tsfault.sim.signals import NoiseSpec
from tsfault.sim.simulate import Scenario

__all__ = ["CASE_SETS", "DEFAULT_CASES", "BenchCase", "expand_sets", "resolve_case"]

#: The default bench: alias -> built-in case (its estimator supplies the T–S model) or a TOML
#: configuration shipped in the package (``tsfault examples``), so that it runs from any folder.
DEFAULT_CASES: dict[str, str] = {
    "ex1-constant": "ex1-constant-s2",
    "ex1-timevarying": "ex1-timevarying-s2",
    "ex2": "ex2-s2",
    "mass-spring-damper": "mass_spring_damper_s2.toml",
}


#: Named sets of bench cases: ``--case wind-turbine`` runs both of the wind-turbine
#: benchmark's cases (docs/wind-turbine.md).
CASE_SETS: dict[str, tuple[str, ...]] = {
    "wind-turbine": ("wt-drivetrain", "wt-pitch"),
}


def expand_sets(specs) -> list[str]:
    """``specs`` with every name of :data:`CASE_SETS` replaced by its cases, in order and
    without repeats."""
    out: list[str] = []
    for s in specs:
        out += CASE_SETS.get(s, (s,))
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class BenchCase:
    """One bench case: the plant, the T–S model the estimators are designed on, the noise-free
    scenario, the case's own noise (the paper's, or the configuration's), the controller (on
    the true state), the initial estimate and the evaluation window."""

    name: str
    plant: Any
    model: Any
    scenario: Scenario
    noise: NoiseSpec | None
    measurement_noise: NoiseSpec | None
    controller: Any
    xhat0: Any
    eval_window: tuple[float, float]
    fault_unit: str = ""
    source: str = ""

    def noise_powers(self) -> list[float]:
        """The default noise powers: noise-free, and the case's noise if it has one (its
        process noise power, else its measurement noise's largest power)."""
        own = self.noise if self.noise is not None and self.noise.power else None
        if own is None and self.measurement_noise is not None and self.measurement_noise.power:
            own = self.measurement_noise
        return [0.0] + ([own.power] if own is not None else [])

    def scenario_at(self, power: float) -> Scenario:
        """The noisy scenario of the cell ``power``; ``power = 0`` is noise-free.

        A case with process noise gets it scaled to ``power`` (largest channel; the ratios
        between channels kept) and its measurement noise as declared; a case with measurement
        noise only gets that scaled to ``power`` and no process noise; a case without noise
        gets process noise of ``power`` on every state (the paper's 1 ms sample time)."""
        if power == 0:
            return replace(self.scenario, process_noise=None, measurement_noise=None)
        from tsfault.app.cases import NOISE_SAMPLE_TIME

        meas = self.measurement_noise
        if self.noise is None and meas is not None and meas.power:
            return replace(
                self.scenario, process_noise=None, measurement_noise=meas.scaled_to(float(power))
            )
        base = self.noise or NoiseSpec(power, NOISE_SAMPLE_TIME, tuple(range(self.plant.n_states)))
        return replace(
            self.scenario,
            process_noise=base.scaled_to(float(power)),
            measurement_noise=meas,
        )

    def noise_used(self, power: float) -> dict:
        """The noise of the cell ``power`` per channel (as ``metrics.json`` "noise")."""
        from tsfault.app.runner import noise_used

        return noise_used(self.plant, self.scenario_at(power))


def fault_unit(inputs, units) -> str:
    """The unit of the faulted inputs (their declared units): one unit when they share it,
    else the units joined by ``/`` in the order of the inputs; ``""`` when none is declared."""
    found = [str(units.get(a, "")) for a in inputs]
    if not any(found):
        return ""
    distinct = list(dict.fromkeys(found))
    return distinct[0] if len(distinct) == 1 else "/".join(u or "–" for u in found)


def _state_feedback(controller):
    if controller is None or controller.feedback == "state":
        return controller
    return replace(controller, feedback="state")


def _builtin_case(name: str, spec: str) -> BenchCase:
    from tsfault.app.case_registry import get_case
    from tsfault.app.cases import NOISE_SAMPLE_TIME, build_case
    from tsfault.examples import paper_example1, paper_example2

    case = get_case(spec)
    setup = build_case(spec)
    if setup.estimator is None:
        raise InvalidValueError(f"case {spec!r} has no T–S model for the bench's estimators")
    model = setup.estimator.model
    noise = setup.scenario.process_noise
    if noise is None:
        power = {1: paper_example1, 2: paper_example2}[case.example].NOISE_POWER
        noise = NoiseSpec(power, NOISE_SAMPLE_TIME, tuple(range(setup.plant.n_states)))
    return BenchCase(
        name=name,
        plant=setup.plant,
        model=model,
        scenario=replace(setup.scenario, process_noise=None, measurement_noise=None),
        noise=noise,
        measurement_noise=setup.scenario.measurement_noise,
        controller=_state_feedback(setup.controller),
        xhat0=setup.xhat0,
        eval_window=setup.eval_window,
        fault_unit=fault_unit(setup.plant.input_names, setup.notes.get("units") or {}),
        source=f"built-in case {spec}",
    )


def _config_case(name: str | None, path: Path) -> BenchCase:
    from tsfault.config import load_config

    config = load_config(path)
    if config.model is None:
        raise InvalidValueError(f"{path}: no [ts] table; the bench needs a T–S model")
    sc = config.scenario
    return BenchCase(
        name=name or config.name,
        plant=config.plant,
        model=config.model,
        scenario=replace(sc, process_noise=None, measurement_noise=None),
        noise=sc.process_noise,
        measurement_noise=sc.measurement_noise,
        controller=_state_feedback(config.controller),
        xhat0=config.xhat0,
        eval_window=config.eval_window,
        fault_unit=fault_unit(config.plant.input_names, config.units),
        source=f"configuration {path}",
    )


def resolve_case(spec: str, *, t_final: float | None = None) -> BenchCase:
    """A bench case from an alias of :data:`DEFAULT_CASES`, a built-in case name (see
    ``tsfault cases``; its estimator's T–S model) or a TOML configuration path; ``t_final``
    shortens the horizon (and the evaluation window, as ``tsfault simulate`` does)."""
    name: str | None = None
    target = spec
    if spec in DEFAULT_CASES:
        name, target = spec, DEFAULT_CASES[spec]
    from tsfault.app.resolve import example_path, is_config

    if is_config(target):
        if name is not None:  # a default case: always the shipped file, from any folder
            from tsfault.config.examples import find

            path = find(target) or Path(target)
        else:
            path = example_path(target) or Path(target)
        if not path.is_file():
            raise InvalidValueError(
                f"bench case {spec!r}: configuration {target} not found (`tsfault examples` "
                "lists the shipped ones)"
            )
        case = _config_case(name, path)
    else:
        from tsfault.app.case_registry import all_cases, unknown_name_message

        known = [*DEFAULT_CASES, *(c.name for c in all_cases())]
        if target not in known:
            raise UnknownCaseError(
                unknown_name_message(f"bench case {spec!r}", target, known)
                + f"; bench aliases: {', '.join(DEFAULT_CASES)}"
            )
        from tsfault.app.case_registry import get_case

        file = get_case(target).config if target not in DEFAULT_CASES else ""
        if file:  # a built-in case written as a configuration (the wind turbine's wt-*)
            from tsfault.windturbine.configs import path as config_path

            case = _config_case(name or spec, config_path(file))
        else:
            case = _builtin_case(name or spec, target)
    if t_final is not None:
        from tsfault.app.cases import fit_window

        case = replace(
            case,
            scenario=replace(case.scenario, t_final=t_final),
            eval_window=fit_window(case.eval_window, t_final),
        )
    return case
