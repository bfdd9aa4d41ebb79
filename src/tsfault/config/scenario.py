"""``[[fault]]``, ``[[disturbance]]``, ``[noise]``, ``[measurement_noise]``, ``[simulation]``.

Fault terms (:class:`~tsfault.sim.signals.FaultTerm`), with ``τ = t − t_ref`` and the term
active for ``t_on ≤ t < t_off``: ``constant`` (amplitude), ``sine`` (amplitude, omega, phase),
``exp_rise`` (amplitude, rate), ``ramp`` (amplitude = slope). ``channel`` is an input name or a
1-based index (default: the only input). ``t_ref`` defaults to ``t_on``. ``[[disturbance]]``
terms take the same keys, with ``channel`` a disturbance name of ``[plant] disturbances``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tsfault.app.cases import DEFAULT_DT, NOISE_SAMPLE_TIME, fit_window
from tsfault.config import schema_tables
from tsfault.config.reader import Section
from tsfault.config.signals import delta_name, fault_kind, parameter_terms
from tsfault.errors import ConfigError, TsfaultError
from tsfault.metrics import DEFAULT_WINDOW
from tsfault.model.plant import NonlinearPlant
from tsfault.sim.signals import FaultProfile, FaultTerm, NoiseSpec
from tsfault.sim.simulate import ALL_METHODS, Scenario

#: Largest number of recorded samples (rows of the trajectory) a file may ask for.
MAX_RECORDED = 20_000_000
MAX_FAULT_TERMS = 64


@dataclass(frozen=True)
class ScenarioParts:
    scenario: Scenario
    xhat0: tuple[float, ...] | None
    eval_window: tuple[float, float]
    x0_spread: tuple[float, ...] | None = None


def _channel(sec: Section, names: tuple[str, ...], what: str = "input") -> int:
    if not sec.has("channel"):
        if len(names) == 1:
            return 0
        raise sec.fail(
            f"is missing the key 'channel'; the plant has {len(names)} {what}s: give an {what} "
            f"name ({', '.join(repr(n) for n in names)}) or a 1-based index"
        )
    value = sec.raw("channel")
    if isinstance(value, str):
        if value not in names:
            raise sec.fail(
                f"channel = {value!r} is not an {what}; expected one of {', '.join(names)} "
                "(or a 1-based index)"
            )
        return names.index(value)
    k = sec.integer("channel", hint=f"an {what} name or a 1-based index")
    if not 1 <= k <= len(names):
        raise sec.fail(
            f"channel = {k}; expected 1..{len(names)} (1-based; {what}s: {', '.join(names)})"
        )
    return k - 1


def parse_fault(secs: list[Section], plant: NonlinearPlant) -> FaultProfile | None:
    """``[[fault]]``: the actuator fault on the plant's inputs (``None`` without a term); the
    ``kind = "parameter"`` tables are :func:`parse_disturbance`'s."""
    actuator = [sec for sec in secs if fault_kind(sec) == "actuator"]
    return _profile(actuator, plant.input_names, "input", "fault")


def user_disturbances(plant: NonlinearPlant) -> tuple[str, ...]:
    """The disturbance inputs ``[plant] disturbances`` declared (not parameter deviations nor
    known signals)."""
    q = plant.n_disturbances - len(plant.parameter_faults) - plant.n_signals
    return plant.disturbance_names[:q]


def parse_disturbance(
    secs: list[Section], plant: NonlinearPlant, fault_secs: list[Section] | None = None
) -> FaultProfile | None:
    """The profile of every disturbance input but the known signals: ``[[disturbance]]``
    terms of the same shapes as a fault's on the plant's declared ``disturbances``, and the
    deviations ``δθ`` of the ``kind = "parameter"`` faults (``None`` without a term)."""
    names = user_disturbances(plant)
    if secs and not names:
        raise secs[0].error(
            "[[disturbance]] drives a disturbance input, but [plant] declares none; add "
            'disturbances = ["d"] to [plant] and use d in its equations'
        )
    user = _profile(secs, names, "disturbance", "disturbance")
    terms = list(user.terms) if user is not None else []
    for sec in fault_secs or []:
        if fault_kind(sec) != "parameter":
            continue
        pname = sec.string("parameter")
        channel = plant.disturbance_names.index(delta_name(pname))
        try:
            terms += parameter_terms(sec, channel, plant.params[pname])
        except ConfigError:
            raise
        except TsfaultError as exc:
            raise sec.wrap(exc) from None
    if not terms:
        return None
    if len(terms) > MAX_FAULT_TERMS:
        raise (fault_secs or secs)[0].error(f"more than {MAX_FAULT_TERMS} disturbance terms")
    return FaultProfile(plant.n_disturbances, tuple(terms), "config")


def _profile(
    secs: list[Section], names: tuple[str, ...], what: str, table: str
) -> FaultProfile | None:
    if not secs:
        return None
    if len(secs) > MAX_FAULT_TERMS:
        raise secs[0].error(f"{len(secs)} [[{table}]] terms; at most {MAX_FAULT_TERMS} allowed")
    terms = []
    for sec in secs:
        shape = sec.string("shape", choices=schema_tables.SHAPES, hint=f"the {table}'s time shape")
        if table == "fault":
            sec.check_table(schema_tables.FAULT, kind="actuator", shape=shape)
        else:
            sec.check_table(schema_tables.DISTURBANCE, shape=shape)
        t_on = sec.number("t_on", 0.0, minimum=0.0)
        t_off = sec.number("t_off", math.inf, allow_inf=True)
        if not t_off > t_on:
            raise sec.fail(f"t_off = {t_off:g} must exceed t_on = {t_on:g}")
        try:
            terms.append(
                FaultTerm(
                    shape,
                    _channel(sec, names, what),
                    sec.number("amplitude", hint=f"the {table}'s size"),
                    t_on=t_on,
                    t_off=t_off,
                    t_ref=sec.number("t_ref", t_on),
                    omega=sec.number("omega", 0.0),
                    phase=sec.number("phase", 0.0),
                    rate=sec.number("rate", 0.0),
                )
            )
        except ConfigError:
            raise
        except TsfaultError as exc:
            raise sec.wrap(exc) from None
    return FaultProfile(len(names), tuple(terms), "config")


def parse_noise(sec: Section | None, names: tuple[str, ...], what: str) -> NoiseSpec | None:
    if sec is None:
        return None
    sec.check_table(schema_tables.NOISE if what == "state" else schema_tables.MEASUREMENT_NOISE)
    sample_time = sec.number("sample_time", NOISE_SAMPLE_TIME, positive=True)
    chans = sec.names("channels", what, default=names)
    for c in chans:
        if c not in names:
            raise sec.fail(
                f"channels names {c!r}, which is not a{'n' if what[0] in 'aeiou' else ''} "
                f"{what}; expected some of: {', '.join(names)}"
            )
    index = tuple(names.index(c) for c in chans)
    if sec.has("power") == sec.has("sigma"):
        raise sec.fail(
            "needs exactly one of power (the noise power, = sigma**2 * sample_time) and sigma "
            f"(the standard deviation of one held sample); one number, or one per {what}"
        )
    key = "power" if sec.has("power") else "sigma"
    per = _per_channel(sec, key, chans)
    powers = per if key == "power" else tuple(v * v * sample_time for v in per)
    try:
        if len(set(powers)) <= 1 and not isinstance(sec.raw(key), list):
            return NoiseSpec(powers[0] if powers else 0.0, sample_time, index)
        return NoiseSpec(max(powers, default=0.0), sample_time, index, powers=powers)
    except TsfaultError as exc:
        raise sec.wrap(exc) from None


def _per_channel(sec: Section, key: str, chans: tuple[str, ...]) -> tuple[float, ...]:
    """``key`` as one value per channel: a number for all, or an array in channel order."""
    if not isinstance(sec.raw(key), list):
        return (sec.number(key, minimum=0.0, hint="the band-limited white noise " + key),) * len(
            chans
        )
    values = sec.array(key)
    if values.shape != (len(chans),) or not (values >= 0).all():
        raise sec.fail(
            f"{key} is {values.tolist()}; expected one value >= 0 per channel "
            f"({', '.join(chans)})"
        )
    return tuple(float(v) for v in values)


def parse_simulation(
    sec: Section,
    plant: NonlinearPlant,
    fault: FaultProfile | None,
    noise: NoiseSpec | None,
    meas: NoiseSpec | None,
    name: str,
    disturbance: FaultProfile | None = None,
    signals: tuple = (),
) -> ScenarioParts:
    sec.check_table(schema_tables.SIMULATION)
    n = plant.n_states
    names = ", ".join(plant.state_names)
    t_final = sec.number("t_final", 10.0, positive=True)
    dt = sec.number("dt", DEFAULT_DT, positive=True)
    if dt > t_final:
        raise sec.fail(f"dt = {dt:g} exceeds t_final = {t_final:g}")
    method = sec.string("method", "rk4", choices=ALL_METHODS)
    seed = sec.integer("seed", 0, minimum=0)
    stride = sec.integer("record_stride", 1, minimum=1)
    ratio = t_final / dt
    if not math.isfinite(ratio) or ratio // stride + 1 > MAX_RECORDED:
        raise sec.fail(
            f"t_final / dt = {t_final:g} / {dt:g} = {ratio:.4g} steps, recorded every {stride}: "
            f"more than {MAX_RECORDED} samples; shorten t_final, increase dt or record_stride"
        )
    steps = round(ratio)
    if steps // stride + 1 > MAX_RECORDED:
        raise sec.fail(
            f"t_final / dt = {steps} steps, recorded every {stride}: more than {MAX_RECORDED} "
            "samples; increase dt or record_stride"
        )
    bound = sec.number("bound", 1e8, positive=True)
    x0 = sec.vector(
        "x0", n, what=f"one value per state: {names}", hint=f"the initial state ({names})"
    )
    x0_spread = None
    if sec.has("x0_spread"):  # tsfault montecarlo's default: one number, one per state, a table
        raw = sec.raw("x0_spread")
        if isinstance(raw, dict | list):
            raw = dict(raw) if isinstance(raw, dict) else list(raw)
        try:
            from tsfault.app.studies import x0_spread_of

            x0_spread = x0_spread_of(raw, plant.state_names)
        except (TypeError, ValueError, TsfaultError) as exc:
            raise sec.fail(
                f"x0_spread = {raw!r}: {exc} (a number, one per state, or {{ state = spread }})"
            ) from None
    xhat0 = None
    if sec.has("xhat0"):
        xhat0 = tuple(float(v) for v in sec.vector("xhat0", n, what=f"one per state: {names}"))
    default_window = fit_window(DEFAULT_WINDOW, t_final)
    if sec.has("eval_window"):
        w = sec.array("eval_window")
        if w.shape != (2,) or not w[0] < w[1]:
            raise sec.fail(f"eval_window is {w.tolist()}; expected [start, end] with start < end")
        window = (float(w[0]), float(w[1]))
        if window[0] >= t_final or window[1] > t_final * (1 + 1e-12):
            edge = "starts" if window[0] >= t_final else "ends"
            when = window[0] if window[0] >= t_final else window[1]
            raise sec.fail(
                f"eval_window {edge} at {when:g}, after t_final = {t_final:g}"
                f"{' (or at it)' if edge == 'starts' else ''}; move it inside the horizon "
                f"[0, {t_final:g}]"
            )
    else:
        window = (float(default_window[0]), float(default_window[1]))
    try:
        scenario = Scenario(
            x0=tuple(float(v) for v in x0),
            t_final=t_final,
            dt=dt,
            method=method,
            fault=fault,
            disturbance=disturbance,
            signals=signals,
            process_noise=noise,
            measurement_noise=meas,
            seed=seed,
            record_stride=stride,
            bound=bound,
            name=name,
            allow_partial_step=bool(sec.boolean("allow_partial_step", False)),
        )
    except TsfaultError as exc:
        raise sec.wrap(exc) from None
    return ScenarioParts(scenario, xhat0, window, x0_spread)
