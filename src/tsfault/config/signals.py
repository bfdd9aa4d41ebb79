"""``[[signal]]`` tables (known time-varying inputs) and parametric ``[[fault]]`` terms.

```toml
[[signal]]                     # a known input the equations use by name
name = "v"
formula = "12 + 2*sin(0.3*t)"  # an expression in t (the whitelist parser), or
# file = "wind.csv"            #   a CSV column (file relative to this file),
# column = "v", time_column = "t"
# generator = "kaimal"         #   or a seeded generator: kaimal | band_limited
# mean = 12.0, sigma = 1.5, seed = 0, sample_time = 0.05, length_scale = 340.2, cutoff = 1.0
nominal = 12.0                 # the value the estimators' model and the T–S model use
                               #   (default: the mean of a generator, else the value at t = 0)

[[fault]]                      # a parameter of [plant] that changes
kind = "parameter"             # (default "actuator": the fault terms of the inputs)
parameter = "omega_n"
value = 7.27                   # its value from t_on on (a step) ...
t_on = 5.0
# ramp_time = 10.0             # ... or a drift: linear from the nominal value at t_on to
                               #   value at t_on + ramp_time, then held; t_off = inf
```

A parametric fault replaces the parameter ``θ`` in the equations ``f`` by ``θ + δθ(t)``; the
deviation ``δθ`` is a disturbance input (named ``delta_<parameter>``) that only the simulated
plant sees. The estimators estimate the fault's *input-equivalent* effect (the actuator fault
that would change ``f`` as much), which the simulator records as the reference ``μ``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from tsfault.config import schema_tables
from tsfault.config.reader import Section, check_name
from tsfault.errors import ConfigError, TsfaultError
from tsfault.model.expressions import parse_expression
from tsfault.sim.known_signals import (
    SPECTRA,
    FormulaSignal,
    GeneratedSignal,
    KnownSignal,
    SampledSignal,
)
from tsfault.sim.signals import FaultTerm

MAX_SIGNALS = 32
MAX_CSV_ROWS = 2_000_000


@dataclass(frozen=True)
class SignalDecl:
    """One ``[[signal]]``: its name, the signal and its nominal value."""

    name: str
    signal: KnownSignal
    nominal: float
    unit: str = ""  # ``units``: its unit in metrics.json and on axes (labels only)


def fault_kind(sec: Section) -> str:
    """``kind`` of a ``[[fault]]`` table: ``"actuator"`` (default) or ``"parameter"``."""
    return sec.string("kind", "actuator", choices=schema_tables.FAULT_KINDS)


def parse_signals(secs: list[Section], base: Path) -> tuple[SignalDecl, ...]:
    """The ``[[signal]]`` tables, in file order (names checked, sources read)."""
    if len(secs) > MAX_SIGNALS:
        raise secs[0].error(f"{len(secs)} [[signal]] tables; at most {MAX_SIGNALS} allowed")
    out: list[SignalDecl] = []
    for sec in secs:
        sec.check_table(schema_tables.SIGNAL)
        try:
            name = check_name(sec.string("name", hint="the name the equations use"),
                              sec.where("name"), "signal")  # fmt: skip
        except ValueError as exc:
            raise sec.error(str(exc)) from None
        if name in (d.name for d in out):
            raise sec.fail(f"name = {name!r} is used by two [[signal]] tables")
        sources = [k for k in ("formula", "file", "generator") if sec.has(k)]
        if len(sources) != 1:
            raise sec.fail(
                f'gives {sources or "no source"}; expected exactly one of formula = "..." '
                '(in t), file = "x.csv" with column = "...", or generator = "kaimal"'
            )
        try:
            signal = _source(sec, name, sources[0], base)
        except ConfigError:
            raise
        except TsfaultError as exc:
            raise sec.wrap(exc) from None
        if sec.has("nominal"):
            nominal = sec.number("nominal")
        elif isinstance(signal, GeneratedSignal):
            nominal = signal.mean
        else:
            nominal = float(signal.values(np.zeros(1))[0])
        out.append(SignalDecl(name, signal, nominal, sec.string("units", "")))
    return tuple(out)


def _source(sec: Section, name: str, source: str, base: Path) -> KnownSignal:
    if source == "formula":
        text = sec.string("formula")
        expr = parse_expression(text, {"t": sp.Symbol("t")}, what=sec.where("formula"))
        return FormulaSignal(name, expr)
    if source == "file":
        return _csv_signal(sec, name, base)
    spectrum = sec.string("generator", choices=SPECTRA)
    return GeneratedSignal(
        name,
        spectrum,
        mean=sec.number("mean", 0.0),
        sigma=sec.number("sigma", minimum=0.0, hint="the standard deviation of the signal"),
        seed=sec.integer("seed", 0, minimum=0),
        sample_time=sec.number("sample_time", 0.05, positive=True),
        length_scale=sec.number("length_scale", 8.1 * 42.0, positive=True),
        cutoff=sec.number("cutoff", 1.0, positive=True),
    )


def _csv_signal(sec: Section, name: str, base: Path) -> SampledSignal:
    path = base / sec.string("file")
    column = sec.string("column", name)
    tcol = sec.string("time_column", "t")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise sec.fail(f"file = {str(path)!r} cannot be read as CSV ({exc})") from None
    if not rows or len(rows) > MAX_CSV_ROWS:
        raise sec.fail(f"file = {str(path)!r} has {len(rows)} rows; expected 1..{MAX_CSV_ROWS}")
    for col in (tcol, column):
        if col not in rows[0]:
            raise sec.fail(
                f"file {str(path)!r} has no column {col!r}; its columns: {', '.join(rows[0])}"
            )
    try:
        t = [float(r[tcol]) for r in rows]
        v = [float(r[column]) for r in rows]
    except (TypeError, ValueError):
        raise sec.fail(
            f"file {str(path)!r}: columns {tcol!r}, {column!r} must be numbers"
        ) from None
    return SampledSignal(name, tuple(t), tuple(v))


def parameter_fault_names(secs: list[Section], params: dict[str, float]) -> tuple[str, ...]:
    """The parameters the ``kind = "parameter"`` faults change, in first-use order."""
    names: list[str] = []
    for sec in secs:
        if fault_kind(sec) != "parameter":
            continue
        sec.check_table(schema_tables.FAULT, kind="parameter")
        p = sec.string("parameter", hint="the name of a [plant] parameter")
        if p not in params:
            raise sec.fail(
                f"parameter = {p!r} is not a [plant] parameter; expected one of: "
                f"{', '.join(params) or '(none declared)'}"
            )
        if p not in names:
            names.append(p)
    return tuple(names)


def delta_name(parameter: str) -> str:
    """The disturbance input carrying the deviation of ``parameter``."""
    return f"delta_{parameter}"


def parameter_terms(sec: Section, channel: int, nominal: float) -> tuple[FaultTerm, ...]:
    """The fault terms of ``δθ`` on disturbance ``channel`` for one parametric fault."""
    value = sec.number("value", hint="the parameter's value after the fault")
    t_on = sec.number("t_on", 0.0, minimum=0.0)
    t_off = sec.number("t_off", math.inf, allow_inf=True)
    if not t_off > t_on:
        raise sec.fail(f"t_off = {t_off:g} must exceed t_on = {t_on:g}")
    delta = value - nominal
    if not sec.has("ramp_time"):
        return (FaultTerm("constant", channel, delta, t_on=t_on, t_off=t_off, t_ref=t_on),)
    ramp = sec.number("ramp_time", positive=True)
    t_full = t_on + ramp
    terms = [
        FaultTerm("ramp", channel, delta / ramp, t_on=t_on, t_off=min(t_full, t_off), t_ref=t_on)
    ]
    if t_full < t_off:
        terms.append(FaultTerm("constant", channel, delta, t_on=t_full, t_off=t_off))
    return tuple(terms)


__all__ = [
    "SignalDecl",
    "delta_name",
    "fault_kind",
    "parameter_fault_names",
    "parameter_terms",
    "parse_signals",
]
