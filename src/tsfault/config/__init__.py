"""Your own plant from a TOML file: safe equations, automatic T–S models, runs and reports.

* :func:`load_config` — read and validate a file into a frozen :class:`Config`;
* :func:`build_setup` — the :class:`~tsfault.app.cases.CaseSetup` (gains designed if asked);
* :func:`check_report` — what was understood (rules, relative degree, rank(CB), strategies);
* :func:`design_report` — the observer gains and their certificate;
* :func:`run_config` — simulate, summarise, write ``metrics.json`` and ``trajectory.csv``.

Every problem with a file raises :class:`ConfigError` (a ``ValueError``) whose message starts
with the file name. The schema is data (:mod:`tsfault.config.schema`, the tables in
:mod:`~tsfault.config.schema_tables`): ``tsfault schema [TABLE]`` prints it, the docs'
Configuration reference and the shipped JSON Schema are written from it.

The package ships example files (:mod:`tsfault.config.examples`, ``tsfault examples``),
among them the paper's two examples (they reproduce the built-in cases ``ex1-constant-s1``,
``ex1-constant-s2``, ``ex2-s2-paper-gains``) and a plant that is not in the paper, defined
only by its files: the nonlinear mass–spring–damper of Tanaka and Wang
(2001), ``x'' = -x' - 0.01 x - 0.1 x^3 + (1 + 0.13 x'^3)(u + mu)`` on ``|x|, |x'| <= 1.5``,
output ``2 x + x'`` (relative degree 1), with its exact sector-nonlinearity T–S model (terms
``x^2``, ``x'^3``, four rules) and designed gains, run by strategy 2
(``mass_spring_damper_s2.toml``) and strategy 1 (``mass_spring_damper_s1.toml``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from tsfault.errors import ConfigError

if TYPE_CHECKING:
    from tsfault.config.load import Config, build_setup, load_config
    from tsfault.config.report import check_report, design_report
    from tsfault.config.run import run_config

#: The API, imported on first use: ``tsfault.config.examples`` (a name lookup) does not pull
#: in the equation parser and sympy.
_API = {
    "Config": "tsfault.config.load",
    "build_setup": "tsfault.config.load",
    "load_config": "tsfault.config.load",
    "check_report": "tsfault.config.report",
    "design_report": "tsfault.config.report",
    "run_config": "tsfault.config.run",
}

__all__ = [
    "Config",
    "ConfigError",
    "build_setup",
    "check_report",
    "design_report",
    "load_config",
    "run_config",
]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'tsfault.config' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
