"""Read a TOML configuration into a validated :class:`Config`, and turn it into a run.

:func:`load_config` parses and checks everything that does not need an LMI solve: the plant
(equations through the safe parser), the premise and the T–S model, the scenario, the
controller, the estimator's parameters and whether it applies to the plant (relative degree,
rank(CB), inverse). :func:`build_setup` designs the gains if asked and returns the
:class:`~tsfault.app.cases.CaseSetup` the simulator runs, exactly like a built-in case.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tsfault.app.cases import CaseSetup, override_setup
from tsfault.config import schema_tables
from tsfault.config.controller import parse_controller, parse_ftc
from tsfault.config.data import DataSpec, parse_data
from tsfault.config.estimator import EstimatorSpec, build_estimator, parse_estimator
from tsfault.config.plant import parse_plant, parse_units
from tsfault.config.reader import Section
from tsfault.config.scenario import parse_disturbance, parse_fault, parse_noise, parse_simulation
from tsfault.config.signals import parse_signals
from tsfault.config.tsmodel import TSBuild, linear_build, parse_ts
from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.control.pi import PIController
from tsfault.errors import ConfigError, TsfaultError
from tsfault.model.linear_model import nonlinear_entry
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.simulate import Scenario
from tsfault.symbolic import budget

#: Largest configuration file read, in bytes.
MAX_FILE_SIZE = 2_000_000


@dataclass(frozen=True, eq=False)
class Config:
    """A validated configuration file (everything but the gain design, which
    :func:`build_setup` runs)."""

    path: Path
    name: str
    description: str
    plant: NonlinearPlant
    ts: TSBuild | None
    scenario: Scenario
    xhat0: tuple[float, ...] | None
    eval_window: tuple[float, float]
    controller: PDCController | ExpressionController | PIController | None
    estimator: EstimatorSpec | None
    ftc: Any = None  # tsfault.control.ftc.FTC of an [ftc] table
    data: DataSpec = dataclasses.field(default_factory=DataSpec)
    units: dict[str, str] = dataclasses.field(default_factory=dict)
    x0_spread: tuple[float, ...] | None = None  # [simulation] x0_spread (montecarlo's default)

    @property
    def file(self) -> str:
        """The file name used in messages."""
        return str(self.path)

    @property
    def model(self) -> TSModel | None:
        """The T–S model (None without ``[ts]``)."""
        return None if self.ts is None else self.ts.model


def read_toml(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """``(path, data)``; ConfigError for a missing, oversized, non-UTF-8 or non-TOML file."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_SIZE:
            raise ConfigError(
                f"{path}: the file has {size} bytes; a configuration may have at most "
                f"{MAX_FILE_SIZE}"
            )
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(
            f"{path}: cannot read the configuration file ({exc.strerror or exc})"
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}") from None
    except RecursionError:  # tomllib reads nested arrays and inline tables recursively
        raise ConfigError(
            f"{path}: arrays or inline tables nested too deeply to read; write them flatter"
        ) from None
    return path, data


def load_config(path: str | Path) -> Config:
    """Read, parse and validate the TOML file ``path``.

    Raises
    ------
    ConfigError
        For every problem: the message starts with the file name, names the table and key,
        what was expected and what was found (library errors are passed through in it, e.g.
        strategy 1 on a plant with rank(CB) = 0).
    """
    path, data = read_toml(path)
    file = str(path)
    top = Section(data, "the top level", file)
    top.check_table(schema_tables.TOP)
    name = top.string("name", path.stem)
    description = top.string("description", "")
    if top.has("symbolic_budget"):  # the command line and the environment take precedence
        seconds = top.number("symbolic_budget", positive=True)
        budget.set_file_seconds(seconds, f"{file}: symbolic_budget")
    plant_sec = top.table(
        "plant", required=True, hint="a [plant] table with states, inputs, equations, outputs"
    )
    signals = parse_signals(top.tables("signal"), path.parent)
    fault_secs = top.tables("fault")
    with budget.step("read the plant"):
        plant, symbols, definitions = parse_plant(plant_sec, name, signals, fault_secs)

    premise_secs = top.tables("premise")
    ts_sec = top.table("ts")
    ts = None
    if ts_sec is not None:
        with budget.step("build the T–S model"):
            ts = parse_ts(ts_sec, plant, premise_secs, symbols, name, definitions)
    elif premise_secs:
        raise top.error(
            "[[premise]] tables are given but no [ts] table says how to build the T–S model "
            "(method = 'local', 'jacobian', 'sector', 'given' or 'linear')"
        )
    elif nonlinear_entry(plant) is None:
        ts = linear_build(plant, name, "no [ts] table needed")
    model = None if ts is None else ts.model

    fault = parse_fault(fault_secs, plant)
    noise = parse_noise(top.table("noise"), plant.state_names, "state")
    assert plant.output_names is not None  # NonlinearPlant.__post_init__ fills it in
    meas = parse_noise(top.table("measurement_noise"), plant.output_names, "output")
    sim_sec = top.table(
        "simulation", required=True, hint="a [simulation] table with at least x0 = [...]"
    )
    disturbance = parse_disturbance(top.tables("disturbance"), plant, fault_secs)
    parts = parse_simulation(
        sim_sec, plant, fault, noise, meas, name, disturbance, tuple(d.signal for d in signals)
    )
    controller = parse_controller(top.table("controller"), plant, model)
    ftc = parse_ftc(top.table("ftc"), plant)
    if ftc is not None and controller is None:
        raise top.error("[ftc] compensates a controller's input; add a [controller] table")
    with budget.step("estimator: does it apply"):
        estimator = parse_estimator(top.table("estimator"), plant, model)
    return Config(
        path=path,
        name=name,
        description=description,
        plant=plant,
        ts=ts,
        scenario=parts.scenario,
        xhat0=parts.xhat0,
        eval_window=parts.eval_window,
        controller=controller,
        estimator=estimator,
        ftc=ftc,
        data=parse_data(top.table("data")),
        units={**parse_units(plant_sec, plant), **{d.name: d.unit for d in signals if d.unit}},
        x0_spread=parts.x0_spread,
    )


def _as_config(config: Config | str | Path) -> Config:
    return config if isinstance(config, Config) else load_config(config)


def build_setup(
    config: Config | str | Path,
    *,
    t_final: float | None = None,
    dt: float | None = None,
    seed: int | None = None,
    method: str | None = None,
    allow_partial_step: bool | None = None,
) -> CaseSetup:
    """The :class:`~tsfault.app.cases.CaseSetup` of ``config`` (a Config or a path).

    Designs the observer gains if ``[estimator.design]`` asks for it (Clarabel, re-checked);
    ``t_final``, ``dt``, ``seed``, ``method`` override ``[simulation]`` (a ``t_final`` before
    the evaluation window moves the window to ``[t_final / 2, t_final]``). ``setup.design()``
    returns the gain report of :func:`~tsfault.config.design_report`.
    """
    config = _as_config(config)
    base = CaseSetup(
        plant=config.plant,
        scenario=config.scenario,
        controller=config.controller,
        xhat0=config.xhat0,
        eval_window=config.eval_window,
    )
    changes: dict[str, Any] = {"t_final": t_final, "dt": dt, "seed": seed, "method": method}
    changes["allow_partial_step"] = allow_partial_step
    given = {k: v for k, v in changes.items() if v is not None}
    if given and t_final is None:
        changes["t_final"] = config.scenario.t_final  # the window is cut to the horizon
    try:
        base = override_setup(base, name=config.file, **changes)
    except TsfaultError as exc:
        raise ConfigError(f"{config.file}: override {given}: {exc}") from None
    estimator = None
    report = None
    notes: dict[str, Any] = {"config": config.file}
    if config.units:
        notes["units"] = dict(config.units)
    if config.x0_spread is not None:
        notes["x0_spread"] = list(config.x0_spread)
    if config.estimator is not None:
        sec = Section({}, "[estimator]", config.file)
        built = build_estimator(
            config.estimator,
            config.plant,
            config.model,
            sec,
            config.name,
            scenario=base.scenario,
            eval_window=base.eval_window,
        )
        estimator = built.estimator
        report = built.report
        notes["gains"] = built.gains_note
        if built.estimator.design_choice:
            notes["design_choice"] = built.estimator.design_choice
    if config.ts is not None:
        notes["ts_method"] = config.ts.method
    return dataclasses.replace(
        base, estimator=estimator, design=report, notes=notes, ftc=config.ftc
    )
