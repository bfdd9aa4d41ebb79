"""One way from what a user typed to a runnable setup: a built-in case name or a TOML file.

Every command that runs something (``simulate``, ``run``, ``sweep``, ``montecarlo``,
``estimate``, ``design``, ``bench``) resolves its target here, so a TOML plant is accepted
wherever a case name is, with the same overrides, and an unknown name gets the closest
built-in names (:func:`tsfault.app.case_registry.unknown_name_message`), not a list of every case.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from tsfault.app.case_registry import Case, get_case
from tsfault.errors import ConfigError

if TYPE_CHECKING:
    from tsfault.app.cases import CaseSetup


def is_config(spec: str | Path) -> bool:
    """True when ``spec`` names a configuration file: it ends in ``.toml``, is a file, or is
    the name of a shipped example (``tsfault examples``)."""
    text = str(spec)
    return text.endswith(".toml") or Path(text).is_file() or example_path(text) is not None


def example_path(spec: str | Path) -> Path | None:
    """The shipped example ``spec`` names, when it is not a file here (a file of that name in
    the current folder wins); None otherwise."""
    text = str(spec)
    if Path(text).exists():
        return None
    from tsfault.config.examples import find

    return find(text)


@dataclass(frozen=True)
class Target:
    """A resolved target: ``case`` (a built-in) or ``path`` (a TOML file), never both.

    ``name`` is what the metrics call it: the case name, or the configuration's ``name``
    (its file stem by default).
    """

    spec: str
    name: str
    case: Case | None = None
    path: Path | None = None
    loaded: object = field(default=None, compare=False, repr=False)

    @property
    def is_config(self) -> bool:
        return self.path is not None

    def config(self):
        """The loaded :class:`~tsfault.config.Config` (ConfigError for a built-in case)."""
        if self.loaded is None:
            raise ConfigError(f"{self.spec!r} is a built-in case, not a configuration file")
        return self.loaded

    def setup(self, **overrides) -> CaseSetup:
        """The runnable setup with the overrides of :func:`tsfault.app.cases.override_setup`
        (``dt``, ``t_final``, ``seed``, ``method``, ``noise_power``, ``tau``; None keeps the
        target's value)."""
        from tsfault.app.cases import build_case, override_setup

        if self.path is None:
            return build_case(self.name, **overrides)
        from tsfault.config import build_setup

        own_keys = ("dt", "t_final", "seed", "method", "allow_partial_step")
        own = {k: overrides.pop(k, None) for k in own_keys}
        setup = build_setup(self.config(), **own)
        if not any(v is not None for v in overrides.values()):
            return setup
        return override_setup(setup, name=str(self.path), **overrides)

    def warnings(self) -> list[str]:
        """What a run of this target should be warned about: for a configuration whose
        estimator runs the T–S model, a model far from the plant
        (:func:`tsfault.config.model_error.model_warnings`); nothing for a built-in case."""
        if self.path is None:
            return []
        from tsfault.config.model_error import model_warnings

        return model_warnings(self.config(), running=True)

    def design_text(self) -> str:
        """The text of ``tsfault design``: the gains and their certificate."""
        if self.path is not None:
            from tsfault.config import design_report

            return design_report(self.config())
        setup = self.setup()
        est = "none" if setup.estimator is None else setup.estimator.name
        head = f"case {self.name}: estimator {est}"
        if setup.design is None:
            return head + "\n  this case has no observer gains to design or check"
        text = head + "\n" + str(setup.design())
        est = setup.estimator
        from tsfault.estimators.rsmo import SlidingModeObserver

        if isinstance(est, SlidingModeObserver):
            from tsfault.design.advice import fault_bound, strategy1_text

            bound, dt = fault_bound(setup.scenario), setup.scenario.dt
            text += "\n" + strategy1_text(
                est.model, est.gains, est.sliding, est.rho, fault_bound=bound, dt=dt
            )
        return text


def resolve(spec: str | Path) -> Target:
    """The :class:`Target` that ``spec`` names.

    Raises
    ------
    ConfigError
        ``spec`` looks like a configuration (``.toml``) but there is no such file, or it is
        a folder.
    UnknownCaseError
        ``spec`` is neither a file nor a built-in case; the message suggests the closest names.
    """
    text = str(spec)
    path, case = locate(text)
    from tsfault.config import load_config

    if case is None:
        assert path is not None  # locate gives a path or a case
        config = load_config(path)
        return Target(spec=text, name=config.name, path=path, loaded=config)
    if path is not None:  # a built-in case written as a configuration (the wind turbine's wt-*)
        return Target(spec=text, name=case.name, path=path, loaded=load_config(path))
    return Target(spec=text, name=case.name, case=case)


def locate(spec: str | Path) -> tuple[Path | None, Case | None]:
    """Where ``spec`` points, without reading it: ``(path, None)`` for a configuration file,
    ``(None, case)`` for a built-in case, ``(path, case)`` for a built-in case written as a
    configuration; the errors of :func:`resolve`."""
    text = str(spec)
    if is_config(text):
        path = example_path(text) or Path(text)
        if path.is_dir():
            raise ConfigError(f"{path}: is a folder; expected a .toml configuration file")
        if not path.is_file():
            raise ConfigError(f"{path}: no such configuration file")
        return path, None
    case = get_case(text)
    if case.config:
        from tsfault.windturbine.configs import path as config_path

        return config_path(case.config), case
    return None, case


def build(spec: str | Path, **overrides) -> tuple[CaseSetup, str]:
    """``(setup, name)`` of ``spec`` (:func:`resolve`, then :meth:`Target.setup`)."""
    target = resolve(spec)
    return target.setup(**overrides), target.name
