"""What ``tsfault design`` adds to a certificate: the decay rate achieved, a hint when the
decay rate α limits accuracy, and, for strategy 1, the gains in TOML with a suggested ρ.

**Suggested ρ (strategy 1).** The switching law (24) injects ``ρ_i ‖s_i‖ ‖M_i B_i‖`` against
the fault, which reaches the sliding variable as ``M_i B_i μ`` (error system (22)): the
injection grows linearly with ``‖s_i‖``, so it cannot hold ``s_i = 0`` against a fault; it
holds the band ``‖s_i‖ ≲ μ̄ / (ρ_i ‖M_i B_i‖)`` for a fault bound ``|μ| ≤ μ̄``. In output
terms (``s_i = F_i (ŷ − y)``) that is ``‖ŷ − y‖ ≲ μ̄ / (ρ_i σ_min(F_i) ‖M_i B_i‖)``. Without
switching, the observer ``A_i^0 = A_i − K_i C_i`` would leave the static output bias
``‖C_i (A_i^0)^-1 B_i‖ μ̄`` (a Luenberger observer's answer to a constant input). The
suggestion is the ρ that shrinks that bias :data:`BIAS_REDUCTION` (100) times in every rule::

    ρ = max_i  100 / (σ_min(F_i) ‖C_i (A_i^0)^-1 B_i‖ ‖M_i B_i‖)

The fault bound cancels (everything is linear in μ); it sets the band printed beside ρ. On
the two strategy-1 examples the fault RMSE falls like 1/ρ until a floor set by the derivative
filter and the noise, and the suggestion lands near that floor: Example 1 ρ = 9.39 (the
published 5: 0.175, 9.39: 0.110, the floor about 0.087 from ρ = 20), the mass–spring–damper
ρ = 59.2 (its shipped 20: 0.025, 59.2: 0.022, the floor 0.021). The
band's rate ``ρ ‖M_i B_i‖²`` (1/s) must also stay well inside the integrator's stability
(fixed-step RK4: ``rate · dt < 2.78``); a ρ with ``rate · dt > 1`` is flagged.

**Decay-rate hint.** After a fault starts, the estimation error decays at least as
``e^(−α t)`` (the certified decay rate α of the LMI design), in practice as ``e^(−σ t)`` with
``σ = min −Re λ(Ā_i − K_i C_j) ≥ α`` (the slowest frozen closed-loop mode). When the error left
at the start of the evaluation window, ``e^(−σ T)`` with ``T`` from the first fault onset to the
window's start, is above :data:`TRANSIENT_LEFT` (1 %), the transient may set the RMSE, and α
limits accuracy *if* the model allows a larger α: the design is solved again at ``2α``, and
the hint is printed only when that succeeds. It names the cost too: larger gains amplify
noise. It is a hint, not a verdict. On the shipped examples (T = 1 s): a plant zero caps α on
most of them (no hint); the two-tank example at α = 0.5 gets the hint, and α = 1 lowers its
fault RMSE 10× (7.2e-4 to 7.1e-5); the DC motor at α = 2 gets none (σ = 112: α does not
matter there, and α = 0.5 to 8 change its RMSE by 0.5 %). Strategy 1 gets no α hint: its
accuracy is set by ρ (the mass–spring–damper at α = 1, 2, 4 with ρ = 20: fault RMSE 0.025,
0.026, 0.078), so it gets the suggested ρ instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

#: How many times the suggested ρ shrinks the static output bias of the observer without
#: switching, ``‖C_i (A_i^0)^-1 B_i‖ μ̄``.
BIAS_REDUCTION = 100.0

#: The decay hint is printed when ``e^(−α T)`` exceeds this at the window's start.
TRANSIENT_LEFT = 0.01


def toml_array(values) -> str:
    """A nested list of floats in TOML, one row of the outer axis per line, each float written
    exactly (``repr``), so that pasting it back gives the same numbers."""
    a = np.asarray(values, dtype=float)

    def text(x) -> str:
        if np.ndim(x) == 0:
            return repr(float(x))
        return "[" + ", ".join(text(v) for v in x) + "]"

    if a.ndim <= 1:
        return text(a)
    rows = ",\n  ".join(text(v) for v in a)
    return f"[\n  {rows},\n]"


def suggest_rho(model, gains, sliding) -> tuple[float, np.ndarray]:
    """``(ρ, ρ_i per rule)`` of the module's rule; ``ρ = max ρ_i``. A rule whose
    ``A_i^0 = A_i − K_i C_i`` is singular (no static bias) gets ``ρ_i = nan`` and is left out."""
    per_rule = []
    for i in range(model.n_rules):
        A, B, C = model.A[i], model.B[i], model.C[i]
        A0 = A - gains[i] @ C
        F = np.asarray(sliding[i])
        try:
            static = float(np.linalg.norm(C @ np.linalg.solve(A0, B), 2))
        except np.linalg.LinAlgError:
            per_rule.append(math.nan)
            continue
        smin = float(np.linalg.svd(F, compute_uv=False).min())
        mb = float(np.linalg.norm(F @ C @ B))  # Frobenius, as the observer's (24)
        per_rule.append(
            BIAS_REDUCTION / (smin * static * mb) if smin * static * mb > 0 else math.nan
        )
    rho_i = np.array(per_rule)
    finite = rho_i[np.isfinite(rho_i)]
    return (float(finite.max()) if finite.size else math.nan), rho_i


def output_band(model, sliding, rho: float, fault_bound: float) -> float:
    """The largest ``μ̄ / (ρ σ_min(F_i) ‖M_i B_i‖)`` over the rules: the output error band
    that switching with gain ``rho`` leaves against a fault bounded by ``fault_bound``."""
    worst = 0.0
    for i in range(model.n_rules):
        F = np.asarray(sliding[i])
        smin = float(np.linalg.svd(F, compute_uv=False).min())
        mb = float(np.linalg.norm(F @ model.C[i] @ model.B[i]))
        worst = max(worst, fault_bound / (rho * smin * mb))
    return worst


def sliding_rate(model, sliding, rho: float) -> float:
    """The fastest rate ``ρ ‖M_i B_i‖²`` (1/s) of the sliding band's dynamics."""
    return max(
        rho * float(np.linalg.norm(np.asarray(sliding[i]) @ model.C[i] @ model.B[i])) ** 2
        for i in range(model.n_rules)
    )


def strategy1_text(model, gains, sliding, rho_used, *, fault_bound: float | None, dt: float) -> str:
    """The K_i, F_i and suggested ρ as lines to paste into ``[estimator]`` (kind = "s1")."""
    rho, rho_i = suggest_rho(model, gains, sliding)
    lines = [
        "strategy 1, the K_i and F_i used and a suggested rho, to paste into [estimator] "
        '(kind = "s1", in place of design = {...}):',
        f"gains = {toml_array(gains)}",
        f"F = {toml_array(sliding)}",
    ]
    if not math.isfinite(rho):
        lines.append("# no suggested rho: every A_i - K_i C_i is singular")
        return "\n".join(lines)
    lines.append(f"rho = {_round(rho)}")
    per = ", ".join(f"{r:.3g}" for r in rho_i)
    lines.append(
        f"# suggested: shrinks the static output bias |C_i (A_i - K_i C_i)^-1 B_i| mu_max of "
        f"the observer without switching\n#   {BIAS_REDUCTION:g} times in every rule (per rule "
        f"{per}; the rho used now is {_fmt_rho(rho_used)})"
    )
    if fault_bound is not None and fault_bound > 0:
        band = output_band(model, sliding, rho, fault_bound)
        lines.append(
            f"# for the configured faults (|mu| <= {fault_bound:.4g}) the output error band is "
            f"|y^ - y| <~ {band:.3g}"
        )
    rate = sliding_rate(model, sliding, rho)
    if rate * dt > 1.0:
        lines.append(
            f"# warning: the band's rate rho |M_i B_i|^2 = {rate:.3g} /s times dt = {dt:g} is "
            f"{rate * dt:.2g} > 1: lower dt below {1 / rate:.2g} s (RK4 is unstable above 2.78)"
        )
    return "\n".join(lines)


def decay_text(result) -> str | None:
    """The decay rate an LMI design achieved (``result`` or its ``lmi``), or None."""
    lmi = getattr(result, "lmi", result)
    alpha = getattr(lmi, "alpha", None)
    if alpha is None or not hasattr(lmi, "decay_of_P"):
        return None
    slowest = getattr(lmi, "max_real_part", None)
    tail = (
        f"; slowest closed-loop eigenvalue real part {slowest:.4g}" if slowest is not None else ""
    )
    return (
        f"decay rate achieved: the estimation error decays at least as exp(-alpha t) with "
        f"alpha = {alpha:g} requested, {lmi.decay_of_P:.4g} certified by the P found{tail}"
    )


def slowest_rate(result) -> float:
    """``σ = −max Re λ(Ā_i − K_i C_j)`` of an LMI design, at least its certified ``alpha``."""
    lmi = getattr(result, "lmi", result)
    return max(float(lmi.alpha), -float(getattr(lmi, "max_real_part", -lmi.alpha)))


def decay_hint(
    alpha: float, rate: float, onset_to_window: float, feasible: Callable[[float], bool]
) -> str | None:
    """The hint of the module's rule, or None: ``exp(-rate T)`` left at the window's start
    above :data:`TRANSIENT_LEFT` (``rate``: the slowest closed-loop decay, at least the
    requested ``alpha``) and ``feasible(2 alpha)`` (asked only then: it solves again)."""
    left = math.exp(-rate * max(onset_to_window, 0.0))
    if left <= TRANSIENT_LEFT or not feasible(2 * alpha):
        return None
    T = onset_to_window
    if T > 0:
        where = (
            f"exp(-{rate:.3g} T) = {left:.2g} of the error is left when the evaluation window "
            f"starts (T = {T:g} s after the first fault onset; a rate >= "
            f"{math.log(1 / TRANSIENT_LEFT) / T:.2g} would leave 1 %)"
        )
    else:
        where = "the evaluation window starts before the fault, so it holds the whole transient"
    return (
        f"hint: alpha may limit accuracy: {where}, and the design at alpha = {2 * alpha:g} is "
        "feasible too. Try design = { alpha = " + f"{2 * alpha:g}" + " }: faster decay, but "
        "larger gains amplify noise (compare the runs)"
    )


def _round(rho: float) -> str:
    """ρ to three significant digits (a suggestion, not a certificate)."""
    return f"{float(f'{rho:.3g}'):g}"


def _fmt_rho(rho) -> str:
    r = np.asarray(rho, dtype=float).reshape(-1)
    return f"{r[0]:g}" if np.all(r == r[0]) else "[" + ", ".join(f"{v:g}" for v in r) + "]"


def first_onset(scenario) -> float | None:
    """The earliest ``t_on`` of the scenario's fault terms, or None without faults."""
    terms = getattr(getattr(scenario, "fault", None), "terms", ())
    return min((t.t_on for t in terms), default=None)


def fault_bound(scenario) -> float | None:
    """``max ‖μ(t)‖`` of the scenario's faults over its horizon (on a grid of 20001 points),
    or None without faults."""
    fault = getattr(scenario, "fault", None)
    if fault is None or not getattr(fault, "terms", ()):
        return None
    t = np.linspace(0.0, scenario.t_final, 20001)
    return float(np.max(np.linalg.norm(fault.values(t), axis=1)))
