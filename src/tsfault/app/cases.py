"""Built-in cases: the paper's examples wired into runnable scenarios.

A case (its name and description are listed in :mod:`tsfault.app.case_registry`) is built
here into everything :func:`tsfault.sim.simulate.simulate` needs. The examples' numbers live in
:mod:`tsfault.examples`; this module only assembles them. Names:

``ex1-<fault>-<estimator>`` / ``ex2-<estimator>``, with ``-noise`` for the paper's
band-limited white noise. Estimators: ``luenberger`` (no fault estimate, a baseline), ``s2``
(strategy 2 as the paper runs it: the nonlinear form of Remark 4, which "replaces" (52)–(53)),
``s2-ts`` (strategy 2 in the T–S form (52)–(53) of Theorem 4). ``-paper-gains`` uses the
published observer gains; otherwise gains are designed for (56) (docs/paper-notes.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

from tsfault.app.case_registry import S1_VARIANTS, get_case
from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.design.format import format_design
from tsfault.design.observer_gains import DesignResult, check_gains, design_observer_gains
from tsfault.design.smo_gains import check_theorem1, design_theorem1
from tsfault.errors import DesignError, NotApplicableError
from tsfault.estimators.inverse_observer import NonlinearInverseObserver, TSInverseObserver
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.estimators.rsmo import SlidingModeObserver
from tsfault.inverse.linear import ts_inverse
from tsfault.metrics import DEFAULT_WINDOW
from tsfault.sim.signals import NoiseSpec
from tsfault.sim.simulate import Scenario

DEFAULT_DT = 1e-4

#: Default noise of the ``-noise`` variants: the paper's "band-limited white noise with power
#: 0.001" on every state equation (Example 1: ω1, ω2; Example 2: ω(t) added to ẋ). The sample
#: time is not given in the paper; 1 ms is our choice (docs/paper-notes.md).
NOISE_SAMPLE_TIME = 1e-3

#: Decay rates α of the designed strategy-2 gains (docs/paper-notes.md): Example 1 has a plant
#: zero at −1.89 that no gain moves, so α = 1 < 1.89; Example 2 α = 5 (ten times the
#: reference frequency 0.5 rad/s).
DESIGN_ALPHA = {1: 1.0, 2: 5.0}

#: Filter time constant τ of (45). Example 1 gives τ = 0.005; Example 2 gives none, we use the
#: same value.
TAU = {1: 0.005, 2: 0.005}


@dataclass(frozen=True)
class CaseSetup:
    """Everything one run needs; ``design`` returns the gain report of ``tsfault design``."""

    plant: Any
    scenario: Scenario
    # an Estimator and a Controller (see tsfault.control.base); Any because the callers
    # dataclasses.replace() their fields, which mypy cannot check on the Estimator base class
    estimator: Any = None
    controller: Any = None
    xhat0: Any = None
    eval_window: tuple[float, float] = DEFAULT_WINDOW
    design: Callable[[], str] | None = field(default=None, compare=False, repr=False)
    notes: dict[str, Any] = field(default_factory=dict)
    ftc: Any = None  # a tsfault.control.ftc.FTC: run the loop with fault compensation


def build_case(
    name: str,
    *,
    dt: float | None = None,
    t_final: float | None = None,
    seed: int | None = None,
    method: str | None = None,
    noise_power: float | None = None,
    tau: float | None = None,
    allow_partial_step: bool | None = None,
) -> CaseSetup:
    """Build case ``name``, optionally overriding step, horizon, seed, method, noise and τ."""
    return override_setup(
        get_case(name).build(),
        name=f"case {name!r}",
        dt=dt,
        t_final=t_final,
        seed=seed,
        method=method,
        noise_power=noise_power,
        tau=tau,
        allow_partial_step=allow_partial_step,
    )


def override_setup(
    setup: CaseSetup,
    *,
    name: str,
    dt: float | None = None,
    t_final: float | None = None,
    seed: int | None = None,
    method: str | None = None,
    noise_power: float | None = None,
    tau: float | None = None,
    allow_partial_step: bool | None = None,
) -> CaseSetup:
    """``setup`` with the given overrides (None keeps the setup's value): step, horizon (and
    the evaluation window cut to it, :func:`fit_window`), seed, method, band-limited white
    noise of power ``noise_power`` on every state, the derivative filter's τ, and
    ``allow_partial_step`` (see :class:`~tsfault.sim.simulate.Scenario`). ``name`` (e.g.
    ``"case 'ex2-s2'"``) is used in the message when ``tau`` does not apply."""
    changes: dict[str, Any] = {}
    overrides = (("dt", dt), ("t_final", t_final), ("seed", seed), ("method", method))
    for key, value in (*overrides, ("allow_partial_step", allow_partial_step)):
        if value is not None:
            changes[key] = value
    if noise_power is not None:
        n = setup.plant.n_states
        changes["process_noise"] = NoiseSpec(noise_power, NOISE_SAMPLE_TIME, tuple(range(n)))
    if changes:
        setup = replace(setup, scenario=replace(setup.scenario, **changes))
    if t_final is not None:
        setup = replace(setup, eval_window=fit_window(setup.eval_window, t_final))
    if tau is not None:
        if not hasattr(setup.estimator, "tau"):
            raise NotApplicableError(f"{name} has no derivative filter; --tau does not apply")
        setup = replace(setup, estimator=replace(setup.estimator, tau=tau))
    return setup


def fit_window(window: tuple[float, float], t_final: float) -> tuple[float, float]:
    """The evaluation window cut to the horizon; ``[t_final/2, t_final]`` if it starts later."""
    lo, hi = window
    if t_final <= lo:
        return (t_final / 2, t_final)
    return (lo, min(hi, t_final))


def _noise(power: float, n_states: int) -> NoiseSpec:
    return NoiseSpec(power=power, sample_time=NOISE_SAMPLE_TIME, channels=tuple(range(n_states)))


# ------------------------------------------------------------------------------------------
# gains and their reports
# ------------------------------------------------------------------------------------------


@lru_cache(maxsize=8)
def designed_s2_gains(example: int) -> DesignResult:
    """Gains for (56) designed on the published T–S model of ``example`` (cached)."""
    model = _example(example).ts_model_published()
    inv = ts_inverse(model)
    return design_observer_gains(
        inv.A_bar, model.C, alpha=DESIGN_ALPHA[example], name=f"example {example} (56)"
    )


def _s2_report(model, gains, designed: DesignResult | None) -> Callable[[], str]:
    def report() -> str:
        inv = ts_inverse(model)
        head = (
            f"T–S inverse (47)-(51) of {model.name or 'the model'}: vector relative degree "
            f"r = {inv.r}; cond D_i = {', '.join(f'{c:.3g}' for c in inv.cond)}"
        )
        if designed is not None:
            return head + "\n" + format_design(designed)
        return head + "\ngiven gains:\n" + check_gains(inv.A_bar, model.C, gains).summary()

    return report


def _luenberger_report(model, gains) -> Callable[[], str]:
    def report() -> str:
        return (
            "Luenberger observer: check of A_i - K_i C_j (the matrices of (22) with nu = 0)\n"
            + check_gains(model.A, model.C, gains).summary()
        )

    return report


def _theorem1_report(model, gains, F) -> Callable[[], str]:
    def report() -> str:
        check = check_theorem1(model, gains, F)
        try:
            design_theorem1(model)
            verdict = "a design satisfying Theorem 1 exists (design_theorem1)"
        except (DesignError, NotApplicableError) as exc:
            verdict = f"no gains satisfy Theorem 1 for this model: {exc}"
        return (
            "Theorem 1 check of the given K_i, F_i (sliding-mode observer (20)-(24)):\n"
            + check.summary()
            + "\n\nDesign by Theorem 1: "
            + verdict
        )

    return report


def _example(k: int):
    from tsfault.examples import paper_example1, paper_example2

    return {1: paper_example1, 2: paper_example2}[k]


def _estimator(kind: str, example: int, plant, model, gains):
    tau = TAU[example]
    if kind == "luenberger":
        return TSLuenbergerObserver(model, gains, premise_source="state")
    if kind == "s2":
        return NonlinearInverseObserver(plant, model, gains, tau=tau, premise_source="state")
    if kind == "s2-ts":
        return TSInverseObserver(model, gains, tau=tau, premise_source="state")
    if kind in S1_VARIANTS:
        ex = _example(example)
        published = kind == "s1-paper"
        make = SlidingModeObserver.published if published else SlidingModeObserver
        return make(
            plant,
            model,
            gains,
            ex.SLIDING_F,
            rho=ex.RHO,
            eta=ex.ETA,
            tau=ex.TAU,
            premise_source="state",
            name=kind,
            **({"beta": ex.BETA} if published else {}),  # the example's β (= 10, as published)
        )
    raise ValueError(kind)  # pragma: no cover - internal


# ------------------------------------------------------------------------------------------
# the cases
# ------------------------------------------------------------------------------------------


def ex1_setup(fault: str, kind: str, noise: bool, method: str = "rk4") -> CaseSetup:
    ex = _example(1)
    plant = ex.plant()
    model = ex.ts_model_published()
    designed = None
    if kind == "luenberger":
        gains = ex.OBSERVER_GAINS
        report = _luenberger_report(model, gains)
    elif kind in S1_VARIANTS:
        gains = ex.OBSERVER_GAINS
        report = _theorem1_report(model, gains, ex.SLIDING_F)
    else:
        designed = designed_s2_gains(1)
        gains = designed.gains
        report = _s2_report(model, gains, designed)
    scenario = Scenario(
        x0=tuple(ex.X0),
        t_final=ex.T_FINAL,
        dt=DEFAULT_DT,
        method=method,
        fault=ex.fault_profile(fault),
        process_noise=_noise(ex.NOISE_POWER, plant.n_states) if noise else None,
        name=f"example 1, {fault} fault",
    )
    return CaseSetup(
        plant=plant,
        scenario=scenario,
        estimator=_estimator(kind, 1, plant, model, gains),
        controller=PDCController(ex.PDC_GAINS, feedback="estimate"),
        xhat0=tuple(ex.XHAT0),
        design=report,
        notes={
            "gains": "paper" if designed is None else f"designed, alpha = {designed.alpha:g}",
            "units": dict(ex.UNITS),
        },
    )


def ex2_setup(kind: str, paper_gains: bool, noise: bool, feedback: str) -> CaseSetup:
    ex = _example(2)
    plant = ex.plant()
    model = ex.ts_model_published()
    designed = None
    if paper_gains:
        gains = ex.PAPER_OBSERVER_GAINS
    else:
        designed = designed_s2_gains(2)
        gains = designed.gains
    if kind == "luenberger":
        report = _luenberger_report(model, gains)
    else:
        report = _s2_report(model, gains, designed)
    scenario = Scenario(
        x0=tuple(ex.X0),
        t_final=ex.T_FINAL,
        dt=DEFAULT_DT,
        method="rk4",
        fault=ex.fault_profile("paper"),
        process_noise=_noise(ex.NOISE_POWER, plant.n_states) if noise else None,
        name="example 2, paper faults",
    )
    controller = ExpressionController(
        ex.backstepping_controller(),
        plant.states,
        ex.T,
        feedback=feedback,
        name="backstepping on " + ("x̂" if feedback == "estimate" else "x"),
        reference=ex.REFERENCE,
    )
    return CaseSetup(
        plant=plant,
        scenario=scenario,
        estimator=_estimator(kind, 2, plant, model, gains),
        controller=controller,
        xhat0=tuple(ex.XHAT0),
        design=report,
        notes={
            "gains": "paper" if designed is None else f"designed, alpha = {designed.alpha:g}",
            "units": dict(ex.UNITS),
        },
    )
