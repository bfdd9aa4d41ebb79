"""Controllers for closed-loop scenarios.

* :class:`PDCController` — parallel distributed compensation ``u = Σ_i h_i(z) 𝒦_i x̂``
  (the paper's Example 1 controller, gains of Chang and Yeh (2006)).
* :class:`ExpressionController` — ``u = κ(x̂, t)`` given as sympy expressions in the state
  symbols and time (the backstepping tracking law of Example 2 is one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from tsfault.control.base import Feedback
from tsfault.errors import ExpressionError, InvalidValueError, NotApplicableError, ShapeError
from tsfault.model.codegen import CodeWriter
from tsfault.model.tape import compile_tape


def check_feedback(feedback: str) -> None:
    """InvalidValueError unless ``feedback`` is ``"estimate"`` or ``"state"``."""
    if feedback not in ("estimate", "state"):
        raise InvalidValueError(f"feedback = {feedback!r}; expected 'estimate' or 'state'")


@dataclass(frozen=True)
class PDCController:
    """``u = Σ_i h_i(z) K_i x_fb`` with gains (L, m, n); ``x_fb`` is ``x̂`` or ``x``."""

    gains: np.ndarray
    feedback: Feedback = "estimate"
    name: str = "pdc"

    def __post_init__(self) -> None:
        g = np.asarray(self.gains, dtype=float)
        if g.ndim != 3:
            raise InvalidValueError(f"PDC gains have shape {g.shape}; expected (L, m, n)")
        if not np.all(np.isfinite(g)):
            raise InvalidValueError("PDC gains have non-finite entries")
        g = np.ascontiguousarray(g)
        g.setflags(write=False)
        object.__setattr__(self, "gains", g)
        check_feedback(self.feedback)

    def emit(self, w: CodeWriter, plant, model, xfb: str, h: str, u: str) -> None:
        """Source of ``u`` from the feedback state ``xfb`` and the weights ``h``."""
        n, m = plant.n_states, plant.n_inputs
        if model is None:
            raise NotApplicableError("a PDC controller needs a T–S model for its weights h_i")
        L = model.n_rules
        if self.gains.shape != (L, m, n):
            raise ShapeError(f"PDC gains have shape {self.gains.shape}; expected ({L}, {m}, {n})")
        K, at = w.param("ctrl_K", self.gains), w.at
        w.comment("PDC controller u = Σ_i h_i K_i x_fb; rules with h_i = 0 skipped")
        w.line(f"for a in range({m}):")
        w.line(f"    {at(u, 'a')} = 0.0")
        w.line(f"for i in range({L}):")
        w.line(f"    if {at(h, 'i')} != 0.0:")
        w.line(f"        for a in range({m}):")
        w.line("            acc = 0.0")
        w.line(f"            for b in range({n}):")
        w.line(f"                acc += {at(K, 'i', 'a', 'b')} * {at(xfb, 'b')}")
        w.line(f"            {at(u, 'a')} += {at(h, 'i')} * acc")


@dataclass(frozen=True)
class ExpressionController:
    """``u = κ(x_fb, t)``: one sympy expression per input over ``states`` and ``time``."""

    exprs: tuple[sp.Expr, ...]
    states: tuple[sp.Symbol, ...]
    time: sp.Symbol
    feedback: Feedback = "estimate"
    name: str = "expression"
    gains_note: str = ""
    #: what the law makes the outputs track: one expression in ``time`` per output (``None``:
    #: a regulator); only for metrics (the tracking error of fault-tolerant control)
    reference: tuple[sp.Expr, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "exprs", tuple(sp.sympify(e) for e in self.exprs))
        object.__setattr__(self, "states", tuple(self.states))
        allowed = {*self.states, self.time}
        for k, e in enumerate(self.exprs):
            extra = e.free_symbols - allowed
            if extra:
                raise ExpressionError(
                    f"controller expression u{k + 1} uses {sorted(map(str, extra))}, which are "
                    f"neither states nor time"
                )
        check_feedback(self.feedback)
        if self.reference is not None:
            object.__setattr__(self, "reference", time_signals(self.reference, self.time))

    def emit(self, w: CodeWriter, plant, model, xfb: str, h: str, u: str) -> None:
        """Source of ``u = κ(x_fb, t)``, the expressions inlined over the plant's states."""
        m = plant.n_inputs
        if len(self.exprs) != m:
            raise ShapeError(
                f"controller has {len(self.exprs)} expression(s); the plant has {m} input(s)"
            )
        subs = dict(zip(self.states, plant.states, strict=True))
        exprs = [e.subs(subs, simultaneous=True) for e in self.exprs]
        tape = compile_tape(exprs, (*plant.states, self.time))
        w.comment("controller u = kappa(x_fb, t)")
        inputs = [w.at(xfb, b) for b in range(plant.n_states)] + ["t"]
        w.tape(tape, "c_", inputs, [w.at(u, a) for a in range(m)])


def time_signals(exprs, time: sp.Symbol, what: str = "reference") -> tuple[sp.Expr, ...]:
    """``exprs`` as sympy expressions in ``time`` only (a controller's references ``r(t)``);
    ExpressionError naming the one that uses another symbol."""
    out = tuple(sp.sympify(r) for r in exprs)
    for k, r in enumerate(out):
        extra = r.free_symbols - {time}
        if extra:
            raise ExpressionError(
                f"{what} {k + 1} = {r} uses {sorted(map(str, extra))}; expected only the time "
                f"{time}"
            )
    return out


Controller = PDCController | ExpressionController | None
