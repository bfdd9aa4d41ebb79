"""The ``[estimator]`` table: which observer, its gains (given or designed) and parameters.

``kind`` is ``none`` or any registered estimator kind (:mod:`tsfault.estimators.registry`):
``luenberger`` (no fault estimate), ``s2`` (strategy 2, Remark 4 form), ``s2-ts`` (strategy 2,
T–S form (52)–(53)), ``s1`` (strategy 1, sliding-mode observer (20)–(24) with the nonlinear
inverse). The keys a kind takes beyond ``kind``, ``name``, ``gains``, ``design`` and
``premise_source`` are its class's ``parameters``; ``[estimator.design]`` takes its
``design_options`` (e.g. ``alpha``, ``margin``, ``max_gain_norm``, ``cond_weight``; for ``s1``
``method = "relaxed" | "theorem1"`` and ``sliding_rate``). Gains: ``gains = [...]`` (L, n, p)
or (n, p), or ``[estimator.design]``. Nothing here knows an estimator by name.
"""

from __future__ import annotations

import difflib
import inspect
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from tsfault.config import schema_tables
from tsfault.config.reader import Section
from tsfault.design.backoff import NoDesignError
from tsfault.errors import ConfigError, ShapeError, TsfaultError
from tsfault.estimators import registry
from tsfault.estimators.base import INVERSE_OUTPUTS_KEY, Param
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.simulate import Scenario

_COMMON = ("kind", "name", "gains", "design", "premise_source")


def kinds() -> tuple[str, ...]:
    """``none`` and every registered estimator kind (read at call time: kinds registered after
    this module was imported are accepted too)."""
    return ("none", *registry.kinds())


def estimator_keys(kind: str) -> tuple[str, ...]:
    """The keys ``[estimator]`` takes with ``kind``."""
    if kind == "none":
        return ("kind",)
    return (*_COMMON, *registry.get(kind).parameters)


@dataclass(frozen=True, eq=False)
class EstimatorSpec:
    """What ``[estimator]`` asks for, validated (gains given, or a design to run)."""

    kind: str
    name: str
    gains: np.ndarray | None
    design: Mapping[str, Any] | None
    premise_source: str
    params: Mapping[str, Any]
    #: the ``[estimator.design]`` keys the file gives (the others hold their defaults)
    design_given: frozenset[str] = frozenset()

    @property
    def searches_alpha(self) -> bool:
        """Whether the design searches its decay rate (:mod:`tsfault.design.backoff`): the
        file asks for a design without ``alpha`` and the kind's default α is positive."""
        if self.design is None or "alpha" in self.design_given:
            return False
        return float(self.design.get("alpha") or 0.0) > 0.0

    @property
    def tau(self) -> float | None:
        return self.params.get("tau")


def _gains(sec: Section, L: int, n: int, p: int, *, own_rows: bool = False) -> np.ndarray:
    """``gains`` (L, n, p), or (n, p) for every rule; ``own_rows``: any row count (the kind
    checks it, e.g. the PI observer's n + dim ξ)."""
    g = sec.array("gains")
    if own_rows and g.ndim in (2, 3) and g.shape[-1] == p and g.shape[-2] >= 1:
        return np.repeat(g[None], L, axis=0) if g.ndim == 2 else g
    if g.shape == (n, p):
        g = np.repeat(g[None], L, axis=0)
    if g.shape != (L, n, p):
        raise sec.fail(
            f"gains has shape {g.shape}; expected ({L}, {n}, {p}) = (rules, states, outputs) "
            f"or ({n}, {p}) for every rule"
        )
    return g


def _value(sec: Section, key: str, prm: Param) -> Any:
    if prm.kind == "number":
        return sec.number(
            key, prm.default, minimum=prm.minimum, positive=prm.positive, below=prm.below
        )
    if prm.kind == "choice":
        return sec.string(key, prm.default, choices=prm.choices)
    if prm.kind == "outputs":
        return sec.names(key, "output", hint=prm.help)
    value = sec.array(key, prm.default, hint=prm.help)
    return np.asarray(value, dtype=float)


def _values(sec: Section, params: Mapping[str, Param]) -> dict[str, Any]:
    """The given keys, and the defaults of the others (keys without a default stay absent)."""
    return {
        k: _value(sec, k, prm) for k, prm in params.items() if sec.has(k) or prm.default is not None
    }


def _output_indices(sec: Section, key: str, names, plant: NonlinearPlant) -> tuple[int, ...]:
    """Output names as 0-based indices; ConfigError (with a did-you-mean) for another name."""
    known = cast(tuple[str, ...], plant.output_names)  # NonlinearPlant.__post_init__ fills it in
    for y in names:
        if y not in known:
            close = difflib.get_close_matches(y, known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise sec.fail(f"{key} names {y!r}, which is not an output ({', '.join(known)}){hint}")
    if not names:
        raise sec.fail(f"{key} is empty; expected output names, e.g. [{known[0]!r}]")
    return tuple(known.index(y) for y in names)


def inverse_kinds() -> tuple[str, ...]:
    """The kinds that use an inverse system (they take ``inverse_outputs``)."""
    return tuple(
        sorted(k for k in registry.kinds() if INVERSE_OUTPUTS_KEY in registry.get(k).parameters)
    )


def _check_inverse_outputs(sec: Section, kind: str) -> None:
    """The one rule for ``inverse_outputs``: accepted by the kinds that use an inverse system
    (they declare the parameter), refused with the reason by every other kind."""
    if not sec.has(INVERSE_OUTPUTS_KEY) or INVERSE_OUTPUTS_KEY in estimator_keys(kind):
        return
    raise sec.fail(
        f"{INVERSE_OUTPUTS_KEY} chooses the outputs of an inverse system, and kind = {kind!r} "
        f"does not use one; the kinds that do (and take the key): {', '.join(inverse_kinds())}. "
        "Remove the key, or choose one of those kinds"
    )


def parse_estimator(
    sec: Section | None, plant: NonlinearPlant, model: TSModel | None
) -> EstimatorSpec | None:
    if sec is None:
        return None
    choices = kinds()
    kind = sec.string("kind", choices=choices, hint=", ".join(choices))
    _check_inverse_outputs(sec, kind)
    estimator_table, design_table = schema_tables.estimator_tables()
    sec.check_table(estimator_table, kind=kind)
    if kind == "none":
        return None
    if model is None:
        raise sec.error(
            f"[estimator] kind = {kind!r} needs a T–S model: add a [ts] table (and [[premise]] "
            "unless method = 'sector')"
        )
    cls = registry.get(kind)
    L, n, p = model.n_rules, model.n_states, model.n_outputs
    has_g, has_d = sec.has("gains"), sec.has("design")
    if has_g == has_d:
        raise sec.fail(
            "needs exactly one of 'gains' (an array (rules, states, outputs)) and 'design' "
            "(e.g. design = {alpha = 1.0})" + ("; found both" if has_g else "")
        )
    gains = _gains(sec, L, n, p, own_rows=cls.gains_rows_own) if has_g else None
    design = None
    given: frozenset[str] = frozenset()
    if has_d:
        d = cast(Section, sec.table("design"))  # has_d: the table is there
        d.check_table(design_table, kind=kind)
        design = types.MappingProxyType(_values(d, cls.design_options))
        given = frozenset(k for k in cls.design_options if d.has(k))
    sources = schema_tables.ESTIMATOR_PREMISE_SOURCES
    premise_source = sec.string("premise_source", "state", choices=sources)
    name = sec.string("name", kind)
    params = _values(sec, cls.parameters)
    for key, prm in cls.parameters.items():
        if prm.kind == "outputs" and key in params:
            params[key] = _output_indices(sec, key, params[key], plant)
    reason = cls.applies_to(plant, model, params)
    if reason is not None:
        raise sec.error(f"[estimator] kind = {kind!r} does not apply to this plant: {reason}")
    return EstimatorSpec(kind, name, gains, design, premise_source, types.MappingProxyType(params),
                         given)  # fmt: skip


@dataclass(frozen=True, eq=False)
class BuiltEstimator:
    estimator: Any
    gains_note: str
    report: Callable[[], str]


def _scenario_kw(fn, scenario) -> dict[str, Any]:
    """``{"scenario": scenario}`` for a design or build that reads the scenario's declared
    noise (the EKF's Q_x and R), else nothing."""
    if scenario is None or "scenario" not in inspect.signature(fn).parameters:
        return {}
    return {"scenario": scenario}


def build_estimator(
    spec: EstimatorSpec,
    plant: NonlinearPlant,
    model: TSModel,
    sec: Section,
    name: str,
    *,
    scenario: Scenario | None = None,
    eval_window: tuple[float, float] | None = None,
) -> BuiltEstimator:
    """The estimator of ``spec``: gains designed if asked, objects constructed. The report
    (``tsfault design``) ends with :func:`design_advice` for ``scenario`` and ``eval_window``."""
    cls = registry.get(spec.kind)
    params = dict(spec.params)
    result = choice = None
    if spec.gains is not None:
        gains, note = spec.gains, "given"
    else:
        assert spec.design is not None  # a spec has gains or a design (parse_estimator checks)
        try:
            kw = _scenario_kw(cls.design, scenario)
            if spec.searches_alpha:
                opts = {k: v for k, v in spec.design.items()
                        if k != "alpha" and (k != "method" or k in spec.design_given)}  # fmt: skip
                cap = float(spec.design["alpha"])
                designed = cls.design_backoff(plant, model, params, opts, cap=cap, label=name,
                                              **kw)  # fmt: skip
            else:
                designed = cls.design(plant, model, params, spec.design, label=name, **kw)
        except NoDesignError as exc:
            raise sec.error(
                f"[estimator.design] failed: {exc}. No decay rate helps: change margin, "
                "max_gain_norm or the design method, or give the gains"
            ) from None
        except TsfaultError as exc:
            raise sec.error(
                f"[estimator.design] failed: {exc}. To change: lower [estimator.design] alpha "
                "(or margin), raise max_gain_norm, change the design method, or give the gains"
            ) from None
        gains, result, choice = designed.gains, designed.result, designed.choice
        params.update(designed.params)
        note = "designed"
        if designed.choice is not None:
            note += f", {designed.choice.text}"
        elif "alpha" in spec.design:
            note += f", alpha = {spec.design['alpha']:g}"
        if "method" in spec.design:
            note += f" ({spec.design['method']})"
    try:
        est = cls.build(
            plant, model, gains, name=spec.name, premise_source=spec.premise_source,
            **_scenario_kw(cls.build, scenario), **params,
        )  # fmt: skip
    except ConfigError:
        raise
    except ShapeError as exc:
        raise sec.error(f"[estimator] kind = {spec.kind!r}: {exc}") from None
    except TsfaultError as exc:
        raise sec.error(
            f"[estimator] kind = {spec.kind!r} does not apply to this plant: {exc}"
        ) from None

    if choice is not None:
        object.__setattr__(est, "design_choice", choice.text)

    def report() -> str:
        text = f"estimator {spec.name!r}: {cls.description}\n" + est.certificate(result)
        if choice is not None:
            text += f"\nback-off search: {choice.text}"
        advice = design_advice(spec, plant, model, est, result, scenario, eval_window)
        return "\n".join([text, *advice])

    return BuiltEstimator(est, note, report)


def design_advice(spec, plant, model, est, result, scenario, eval_window) -> list[str]:
    """The lines :mod:`tsfault.design.advice` adds to the design report: the decay rate a
    design achieved, the α hint, and for strategy 1 the gains in TOML with a suggested ρ."""
    from tsfault.design import advice

    lines = []
    decay = advice.decay_text(result)
    if decay is not None:
        lines.append(decay)
        onset = advice.first_onset(scenario)
        alpha = spec.design.get("alpha") if spec.design is not None else None
        if spec.kind != "s1" and alpha is not None and onset is not None and eval_window:
            rate = advice.slowest_rate(result)
            T = eval_window[0] - onset
            hint = advice.decay_hint(alpha, rate, T, lambda a: _feasible(spec, plant, model, a))
            lines += [hint] if hint else []
    if spec.kind == "s1":
        bound = advice.fault_bound(scenario)
        dt = scenario.dt if scenario is not None else 1e-4
        lines.append(
            advice.strategy1_text(model, est.gains, est.sliding, est.rho, fault_bound=bound, dt=dt)
        )
    return lines


def _feasible(spec: EstimatorSpec, plant, model, alpha: float) -> bool:
    """Whether the design of ``spec`` succeeds at decay rate ``alpha``."""
    cls = registry.get(spec.kind)
    try:
        options = {**(spec.design or {}), "alpha": alpha}
        cls.design(plant, model, dict(spec.params), options, label="hint")
    except TsfaultError:
        return False
    return True
