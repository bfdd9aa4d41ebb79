"""The T–S Luenberger observer, the part both of the paper's strategies share.

``x̂' = Σ_i h_i(z) [A_i x̂ + B_i u − K_i (ŷ − y)]``, ``ŷ = Σ_i h_i(z) C_i x̂`` — (52) without
its fault term ``B_i μ̂``, and the blended form of the local observers (20)–(21) with ``ν = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.ts_model import TSModel

PremiseSource = Literal["state", "estimate"]


def gain_stack(name: str, gains, n_rules: int, rows: int, cols: int) -> np.ndarray:
    """Validate a gain stack of shape (n_rules, rows, cols); a single matrix is repeated."""
    g = np.asarray(gains, dtype=float)
    if g.ndim == 2 and g.shape == (rows, cols):
        g = np.repeat(g[None], n_rules, axis=0)
    if g.shape != (n_rules, rows, cols):
        raise ShapeError(f"{name} has shape {g.shape}; expected ({n_rules}, {rows}, {cols})")
    if not np.all(np.isfinite(g)):
        raise InvalidValueError(f"{name} has non-finite entries")
    g = np.ascontiguousarray(g)
    g.setflags(write=False)
    return g


def check_premise_source(source: str) -> None:
    if source not in ("state", "estimate"):
        raise InvalidValueError(f"premise_source = {source!r}; expected 'state' or 'estimate'")


def positive(name: str, value: float) -> float:
    """``value`` as a float, or InvalidValueError unless it is finite and > 0."""
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InvalidValueError(f"{name} = {value!r}; expected a finite value > 0")
    return v


def init_observer(obs, *, with_tau: bool = False) -> None:
    """Shared checks of the observers' frozen fields: gains (L, n, p), premise source, τ."""
    m = obs.model
    gains = gain_stack("observer gains K", obs.gains, m.n_rules, m.n_states, m.n_outputs)
    object.__setattr__(obs, "gains", gains)
    check_premise_source(obs.premise_source)
    if with_tau:
        object.__setattr__(obs, "tau", positive("filter time constant tau", obs.tau))


@dataclass(frozen=True)
class TSLuenbergerObserver:
    """T–S observer with gains ``K_i`` of shape (L, n, p).

    ``premise_source``: ``"state"`` evaluates ``h_i(z)`` on the measured premise variables (the
    paper's assumption in both examples), ``"estimate"`` on ``x̂``.
    """

    model: TSModel
    gains: np.ndarray
    premise_source: PremiseSource = "state"
    name: str = "luenberger"

    def __post_init__(self) -> None:
        init_observer(self)

    def rhs(self, xhat, u, y, h) -> np.ndarray:
        """Reference (numpy) evaluation of ``x̂'`` for one set of weights ``h`` (L,)."""
        A, B, C = self.model.blend(h)
        K = np.tensordot(np.asarray(h, float), self.gains, axes=1)
        xhat = np.asarray(xhat, float)
        return A @ xhat + B @ np.atleast_1d(u) - K @ (C @ xhat - np.atleast_1d(y))
