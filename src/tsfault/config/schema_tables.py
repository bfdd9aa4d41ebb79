"""The tables and keys of a tsfault TOML file (the data of :mod:`tsfault.config.schema`).

The reader modules take the keys they accept from these tables; ``tests/test_schema.py``
checks that every key the reader reads is declared here and every key declared here is read.
"""

from __future__ import annotations

import math
from typing import Any

from tsfault.app.cases import DEFAULT_DT, NOISE_SAMPLE_TIME
from tsfault.config.schema import REQUIRED, Key, Table
from tsfault.control.ftc import FTC_MODES
from tsfault.metrics import DEFAULT_WINDOW
from tsfault.sim.known_signals import SPECTRA as GENERATORS
from tsfault.sim.simulate import ALL_METHODS as SIM_METHODS

# The value sets the reader checks (the reader modules take them from here).
CONTROLLER_KINDS = ("none", "pdc", "expression", "pi")
FEEDBACK = ("estimate", "state")
TS_METHODS = ("local", "jacobian", "sector", "given", "linear")
FAULT_KINDS = ("actuator", "parameter")
SHAPES = ("constant", "sine", "exp_rise", "ramp")
#: fuzzy-set kind -> (number of params, their meaning)
SET_KINDS = {
    "triangle": (3, "[a, b, c]: 0 outside (a, c), peak 1 at b"),
    "trapezoid": (4, "[a, b, c, d]: rising on [a, b], 1 on [b, c], falling on [c, d]"),
    "left_shoulder": (2, "[b, c]: 1 for z <= b, falling to 0 at c"),
    "right_shoulder": (2, "[a, b]: 0 for z <= a, rising to 1 at b"),
    "gaussian": (2, "[centre, sigma]"),
    "sigmoid": (2, "[centre, slope]"),
}
DATA_PREMISE_SOURCES = ("auto", "state", "output", "estimate")
ESTIMATOR_PREMISE_SOURCES = ("state", "estimate")

TOP = Table(
    "",
    "The file itself: a name, and the tables below.",
    (
        Key("name", "string", "the case name in metrics and reports", default_text="file name"),
        Key("description", "string", "one line shown by tsfault check", ""),
        Key("symbolic_budget", "number", "seconds of symbolic work per command (the command "
            "line and TSFAULT_SYMBOLIC_BUDGET take precedence)", 10.0, unit="s"),
        Key("plant", "table", "the plant: states, inputs, equations, outputs", REQUIRED),
        Key("premise", "tables", "the premise variables and their fuzzy sets"),
        Key("ts", "table", "how the T–S model is built from the plant"),
        Key("fault", "tables", "the fault scenario: actuator fault terms, parameter changes"),
        Key("disturbance", "tables", "terms of the declared disturbance inputs"),
        Key("noise", "table", "band-limited white noise on x'"),
        Key("measurement_noise", "table", "band-limited white noise on y"),
        Key("controller", "table", "the control law"),
        Key("estimator", "table", "the fault estimator and its gains"),
        Key("simulation", "table", "initial state, horizon, step, integration method",
            REQUIRED),
        Key("ftc", "table", "fault-tolerant control: compensate the controller's input"),
        Key("data", "table", "how tsfault estimate reads a log of this plant"),
        Key("signal", "tables", "known time-varying inputs the equations use by name"),
    ),
)

PLANT = Table(
    "plant",
    "The plant x' = f(x, u + mu, d), y = h(x): names, parameters and equations.",
    (
        Key("name", "string", "the plant's name", default_text="the file's name"),
        Key("states", "names", "state names, in order", REQUIRED),
        Key("inputs", "names", "input names; the actuator fault enters as u + mu", REQUIRED),
        Key("disturbances", "names", "inputs neither actuated nor faulted (a load, an "
            "inflow); the estimators do not know them", []),
        Key("parameters", "numbers", "named constants the equations use", {}),
        Key("definitions", "expressions", "named sub-expressions, in order, each may use "
            "the earlier ones", {}),
        Key("equations", "equations", "x' = f(x, u, d): one expression per state", REQUIRED),
        Key("outputs", "expressions", "y = h(x): one expression per output, in order",
            REQUIRED),
        Key("bounds", "bounds", "the region of each state (inf allowed)",
            default_text="[-inf, inf]"),
        Key("units", "labels", "a unit for any state, input or output (labels only)", {}),
    ),
    notes="Equations are strings read by a whitelist parser (numbers, declared names, "
    "+ - * / **, sin cos tan exp log sqrt abs sign tanh atan asin acos sinh cosh atan2 min max "
    "heaviside, pi, e); nothing a file contains is executed.",
)

PREMISE = Table(
    "premise",
    "One premise variable of the T–S model and its fuzzy sets (paper (7)).",
    (
        Key("variable", "expression", "an expression in the states", REQUIRED),
        Key("name", "string", "its name in reports", default_text="the expression"),
        Key("centres", "array", "triangles peaking at these values, shoulders at the ends"),
        Key("range", "array", "[lo, hi]: premise values are clipped to it (with sets)"),
        Key("sets", "tables", "explicit fuzzy sets instead of centres"),
    ),
    array=True,
    notes="Give exactly one of centres and sets.",
)

PREMISE_SETS = Table(
    "premise.sets",
    "One fuzzy set of a premise variable.",
    (
        Key("kind", "string", "the shape of the set", REQUIRED, choices=tuple(SET_KINDS)),
        Key("params", "array", "; ".join(f"{k} {v[1].split(':')[0]}" for k, v in
                                         SET_KINDS.items()), REQUIRED),
        Key("label", "string", "the set's name in reports", ""),
    ),
    array=True,
)


def _ts(*methods: str) -> dict[str, tuple[str, ...]]:
    return {"method": methods}


_NOT_SECTOR = _ts("local", "jacobian", "given")
TS = Table(
    "ts",
    "How the T–S model x' = sum h_i(z) (A_i x + B_i u), y = sum h_i C_i x is obtained.",
    (
        Key("method", "string", "local approximation, Jacobian linearisation, sector "
            "nonlinearity, given matrices, or the exact model of a linear plant", REQUIRED,
            choices=TS_METHODS),
        Key("rules", "array", "1-based set index per premise, one row per rule",
            default_text="the full grid", only=_NOT_SECTOR),
        Key("substitutions", "substitutions", "local: per rule, replacements that make f "
            "and h linear", REQUIRED, only=_ts("local")),
        Key("operating_points", "array", "jacobian: (rules, states)",
            default_text="the rule centres", only=_ts("jacobian")),
        Key("operating_inputs", "array", "jacobian: (rules, inputs)", default_text="0",
            only=_ts("jacobian")),
        Key("affine", "boolean", "jacobian: keep each rule's constant term "
            "a_i = f(x_i, u_i) - A_i x_i - B_i u_i", False, only=_ts("jacobian")),
        Key("affine", "array", "given: the affine terms (rules, states)", only=_ts("given")),
        Key("terms", "terms", "sector: the nonlinear terms (expressions or tables)",
            default_text="found automatically", only=_ts("sector")),
        Key("A", "matrix", "given: (rules, states, states); sector: strings in the term names",
            only=_ts("sector", "given")),
        Key("B", "matrix", "given: (rules, states, inputs); sector: strings in the term names",
            only=_ts("sector", "given")),
        Key("C", "matrix", "given: (rules, outputs, states) or (outputs, states); sector: "
            "strings in the term names", only=_ts("sector", "given")),
        Key("samples", "integer", "sector: grid points per state to bound the terms", 201,
            only=_ts("sector")),
        Key("check_samples", "integer", "sector: random points to check the exact model", 2000,
            only=_ts("sector")),
    ),
    selectors=("method",),
    notes="All methods but sector need [[premise]] tables; sector builds its own premise "
    "(2^k rules for k nonlinear terms). A linear plant needs no [ts] table.",
)

TS_TERMS = Table(
    "ts.terms",
    "One nonlinear term of a sector model (a table form of terms = [...]).",
    (
        Key("expression", "expression", "the term, in the states", REQUIRED),
        Key("name", "string", "its name in A, B, C", default_text="z1, z2, ..."),
        Key("bounds", "array", "[lo, hi] of the term on the region", default_text="computed"),
    ),
    array=True,
)


def _shape(*shapes: str) -> dict[str, tuple[str, ...]]:
    return {"kind": ("actuator",), "shape": shapes}


_ACT = {"kind": ("actuator",)}
_PAR = {"kind": ("parameter",)}
FAULT = Table(
    "fault",
    "One fault term (summed with the others); tau = t - t_ref, active for t_on <= t < t_off.",
    (
        Key("kind", "string", "an actuator fault term, or a [plant] parameter that changes",
            "actuator", choices=FAULT_KINDS),
        Key("shape", "string", "A, A sin(omega tau + phase), A (1 - exp(-rate tau)), A tau",
            REQUIRED, choices=SHAPES, only=_ACT),
        Key("channel", "channel", "the faulted input", default_text="the only input",
            only=_ACT),
        Key("t_on", "number", "start time", 0.0, unit="s"),
        Key("t_off", "number", "end time", math.inf, unit="s"),
        Key("t_ref", "number", "time origin of tau", default_text="t_on", unit="s",
            only=_ACT),
        Key("amplitude", "number", "A (for ramp: the slope)", REQUIRED, only=_shape(*SHAPES)),
        Key("omega", "number", "angular frequency", 0.0, unit="rad/s", only=_shape("sine")),
        Key("phase", "number", "phase of the sine", 0.0, unit="rad", only=_shape("sine")),
        Key("rate", "number", "rise rate", 0.0, unit="1/s", only=_shape("exp_rise")),
        Key("parameter", "string", "the [plant] parameter that changes", REQUIRED, only=_PAR),
        Key("value", "number", "the parameter's value after the fault", REQUIRED, only=_PAR),
        Key("ramp_time", "number", "a drift: linear from the nominal value at t_on to value "
            "at t_on + ramp_time", default_text="a step", unit="s", only=_PAR),
    ),
    array=True,
    selectors=("kind", "shape"),
)

DISTURBANCE = Table(
    "disturbance",
    "One term of a disturbance input declared by [plant] disturbances (the shapes of "
    "[[fault]]).",
    tuple(
        Key(k.name, k.type, k.doc, k.default, k.unit, k.choices,
            {s: v for s, v in k.only.items() if s != "kind"}, k.default_text)
        for k in FAULT.keys
        if k.name != "kind" and "parameter" not in k.only.get("kind", ("actuator",))
    ),
    array=True,
    selectors=("shape",),
)


def _noise(name: str, on: str, channels: str) -> Table:
    return Table(
        name,
        f"Band-limited white noise on {on}: a sample held over sample_time.",
        (
            Key("power", "array", "variance x sample_time; one number or one per channel"),
            Key("sigma", "array", "standard deviation of one held sample (instead of power)"),
            Key("sample_time", "number", "how long each sample is held", NOISE_SAMPLE_TIME,
                unit="s"),
            Key("channels", "names", f"the {channels} with noise", default_text=f"all {channels}"),
        ),
        notes="Give exactly one of power and sigma.",
    )


NOISE = _noise("noise", "the state derivatives x'", "states")
MEASUREMENT_NOISE = _noise("measurement_noise", "the outputs y", "outputs")

SIGNAL = Table(
    "signal",
    "A known time-varying input (a wind speed) the equations use by name.",
    (
        Key("name", "string", "the name the equations use", REQUIRED),
        Key("formula", "expression", "an expression in t"),
        Key("file", "string", "a CSV file (relative to this file)"),
        Key("column", "string", "file: the column", default_text="name"),
        Key("time_column", "string", "file: the time column", "t"),
        Key("generator", "string", "a seeded turbulence generator", choices=GENERATORS),
        Key("mean", "number", "generator: mean value", 0.0),
        Key("sigma", "number", "generator: standard deviation",
            default_text="required with a generator"),
        Key("seed", "integer", "generator: random seed", 0),
        Key("sample_time", "number", "generator: sample period", 0.05, unit="s"),
        Key("length_scale", "number", "kaimal: turbulence length scale", 8.1 * 42.0, unit="m"),
        Key("cutoff", "number", "band_limited: cut-off frequency", 1.0, unit="Hz"),
        Key("nominal", "number", "the value the estimators' and the T–S model use",
            default_text="the mean, or the value at t = 0"),
        Key("units", "string", "the signal's unit (labels only)"),
    ),
    array=True,
    notes="Give exactly one of formula, file and generator.",
)


def _ctl(*kinds: str) -> dict[str, tuple[str, ...]]:
    return {"kind": kinds}


_LAW = ("pdc", "expression", "pi")
CONTROLLER = Table(
    "controller",
    "The control law u: PDC gains, one expression per input, or PI with integral action.",
    (
        Key("kind", "string", "none, parallel distributed compensation, expressions, PI",
            REQUIRED, choices=CONTROLLER_KINDS),
        Key("name", "string", "its name in reports", default_text="kind", only=_ctl(*_LAW)),
        Key("feedback", "string", "the estimate x̂ or the true state", "estimate",
            choices=FEEDBACK, only=_ctl(*_LAW)),
        Key("gains", "array", "pdc: (rules, inputs, states) or (inputs, states); pi: K "
            "(inputs, states)", REQUIRED, only=_ctl("pdc", "pi")),
        Key("law", "expressions", "expression: input = expression in the states, t and the "
            "parameters", REQUIRED, only=_ctl("expression")),
        Key("definitions", "expressions", "expression: named sub-expressions, in order", {},
            only=_ctl("expression")),
        Key("reference", "expressions", "one expression in t per tracked output (pi: "
            "required)", only=_ctl("expression", "pi")),
        Key("integral_gains", "array", "pi: K_I (inputs, tracked outputs)", REQUIRED,
            only=_ctl("pi")),
        Key("track", "names", "pi: the tracked outputs", default_text="every output",
            only=_ctl("pi")),
        Key("xi0", "array", "pi: the integrators' initial state", default_text="zeros",
            only=_ctl("pi")),
    ),
    selectors=("kind",),
)

FTC = Table(
    "ftc",
    "Fault-tolerant control: subtract the fault estimate from the controller's input.",
    (
        Key("mode", "string", "compensate from the start, or after a detection", "on",
            choices=FTC_MODES),
        Key("threshold", "array", "one alarm level per input: compensate after an alarm",
            default_text="always on"),
        Key("hold", "number", "how long the residual must exceed the threshold", 0.0,
            unit="s"),
        Key("tau", "number", "low-pass time constant of the compensation", unit="s"),
        Key("arm", "number", "no alarm before this time", 0.0, unit="s"),
        Key("false_alarm_rate", "number", "target false alarms per hour to set the "
            "threshold", 10.0, unit="1/h"),
        Key("runs", "integer", "fault-free runs to calibrate the threshold", 100),
    ),
)

SIMULATION = Table(
    "simulation",
    "The run: initial state, horizon, step, integration method and evaluation window.",
    (
        Key("t_final", "number", "horizon", 10.0, unit="s"),
        Key("dt", "number", "integration step", DEFAULT_DT, unit="s"),
        Key("method", "string", "integration method", "rk4", choices=SIM_METHODS),
        Key("seed", "integer", "noise seed", 0),
        Key("x0", "array", "initial state, one value per state", REQUIRED),
        Key("x0_spread", "spread", "tsfault montecarlo's initial-state spread", 0.0),
        Key("xhat0", "array", "the estimator's initial state", default_text="zeros"),
        Key("eval_window", "array", "[start, end] of the metrics", unit="s",
            default_text=f"{list(DEFAULT_WINDOW)} (cut to t_final)"),
        Key("record_stride", "integer", "record every k-th step", 1),
        Key("bound", "number", "a state beyond this magnitude ends the run (diverged)", 1e8),
        Key("allow_partial_step", "boolean", "accept a t_final that is not a whole number of "
            "steps", False),
    ),
)

DATA = Table(
    "data",
    "How tsfault estimate reads a plain log of this plant (the command line wins).",
    (
        Key("columns", "labels", "channel = log column (t, a state, input or output name, "
            "x<k>, u<k>, y<k>, mu<k>)", default_text="the names"),
        Key("premise_source", "string", "where the premise variables come from without "
            "recorded states", "auto", choices=DATA_PREMISE_SOURCES),
        Key("resample", "number", "put an irregular log on this uniform step", unit="s"),
        Key("eval_window", "array", "seconds after the log's first sample", unit="s"),
    ),
)

#: The tables that do not depend on the estimator registry, in the reference's order.
STATIC = (TOP, PLANT, PREMISE, PREMISE_SETS, TS, TS_TERMS, FAULT, DISTURBANCE, SIGNAL, NOISE,
          MEASUREMENT_NOISE, SIMULATION, CONTROLLER, FTC, DATA)

#: A description for estimator parameters whose class gives none (by key name).
_PARAM_DOCS = {
    "alpha": "decay rate of the estimation error",
    "margin": "strictness margin of the LMIs",
    "cond_weight": "weight of the condition number of P in the LMI objective",
    "max_gain_norm": "largest gain norm the design may return",
    "sliding_rate": "decay rate of the sliding variables",
    "method": "which LMI design",
    "beta": "fault-law gain beta of the sliding-mode observer",
    "boundary_layer": "width of the boundary layer smoothing sign()",
    "combination": "blend the rules' fault laws, or use the local ones",
    "eta": "reaching-law margin eta (0 <= eta < 1)",
    "rho": "switching gain rho (one number, or one per input)",
    "form": "nonlinear predictor f(x̂, u + f̂) or the T–S blend",
}
_PARAM_TYPES = {"number": "number", "choice": "string", "array": "array", "outputs": "names"}


def _param_key(name: str, prm: Any, kinds: tuple[str, ...]) -> Key:
    unit = "1/s" if name == "alpha" else ""
    return Key(name, _PARAM_TYPES[prm.kind], prm.help or _PARAM_DOCS.get(name, name),
               prm.default, unit, tuple(prm.choices), {"kind": kinds})


def _grouped(attr: str, kinds: tuple[str, ...]) -> list[Key]:
    """One Key per distinct (name, Param) of the kinds' ``attr``, with the kinds that take it."""
    from tsfault.estimators import registry

    seen: dict[tuple[str, str], list[str]] = {}
    params: dict[tuple[str, str], Any] = {}
    for kind in kinds:
        for name, prm in getattr(registry.get(kind), attr).items():
            ident = (name, repr(prm))
            seen.setdefault(ident, []).append(kind)
            params[ident] = prm
    return [_param_key(ident[0], params[ident], tuple(ks)) for ident, ks in seen.items()]


def estimator_tables() -> tuple[Table, Table]:
    """``[estimator]`` and ``[estimator.design]`` from the registered kinds."""
    from tsfault.estimators import registry

    kinds = registry.kinds()
    every = {"kind": kinds}
    common = (
        Key("kind", "string", "which estimator (none: no estimator)", REQUIRED,
            choices=("none", *kinds)),
        Key("name", "string", "its name in metrics and reports", default_text="kind",
            only=every),
        Key("gains", "array", "observer gains (rules, states, outputs) or (states, outputs); "
            "or design", only=every),
        Key("design", "table", "design the gains: a table of the kind's design options",
            only=every),
        Key("premise_source", "string", "premise variables from the true state or the "
            "estimate", "state", choices=ESTIMATOR_PREMISE_SOURCES, only=every),
    )
    estimator = Table(
        "estimator",
        "The fault estimator: its kind, its gains (given, or designed) and its parameters.",
        (*common, *_grouped("parameters", kinds)),
        selectors=("kind",),
        notes="Give exactly one of gains and design. tsfault check says which kinds apply "
        "to the plant, and why the others do not.",
    )
    design = Table(
        "estimator.design",
        "The LMI design of the gains; its keys depend on the [estimator] kind.",
        tuple(_grouped("design_options", kinds)),
        selectors=("kind",),
    )
    return estimator, design


__all__ = ["STATIC", "TOP", "estimator_tables"]
