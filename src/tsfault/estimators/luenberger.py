"""The T–S Luenberger observer, the part both of the paper's strategies share.

``x̂' = Σ_i h_i(z) [A_i x̂ + B_i u − K_i (ŷ − y)]``, ``ŷ = Σ_i h_i(z) C_i x̂`` — (52) without
its fault term ``B_i μ̂``, and the blended form of the local observers (20)–(21) with ``ν = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.estimators.base import Dims, Estimator, Names
from tsfault.model.codegen import CodeWriter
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


@numba.njit(cache=True, error_model="numpy")
def ts_observer_rhs(h, A, B, C, K, xs, v, y, innov, dxs):  # pragma: no cover - compiled
    """``dxs = Σ_i h_i [A_i xs + B_i v − K_i (ŷ − y)]``, ``ŷ = Σ_i h_i C_i xs`` (52).

    Rules with ``h_i = 0`` are skipped; ``innov`` (p,) receives ``ŷ − y``.
    """
    L, n, m = B.shape
    p = C.shape[1]
    for jj in range(p):
        acc = 0.0
        for i in range(L):
            if h[i] > 0.0:
                for b in range(n):
                    acc += h[i] * C[i, jj, b] * xs[b]
        innov[jj] = acc - y[jj]
    for r in range(n):
        acc = 0.0
        for i in range(L):
            if h[i] > 0.0:
                ai = 0.0
                for b in range(n):
                    ai += A[i, r, b] * xs[b]
                for a in range(m):
                    ai += B[i, r, a] * v[a]
                for jj in range(p):
                    ai -= K[i, r, jj] * innov[jj]
                acc += h[i] * ai
        dxs[r] = acc


def emit_ts_observer(w: CodeWriter, dims: Dims, model: TSModel, gains, *, with_fault: bool):
    """Source of the T–S observer (52) (``with_fault``: the input is ``u + μ̂``)."""
    A = w.param("obs_A", model.A)
    B = w.param("obs_B", model.B)
    C = w.param("obs_C", model.C)
    K = w.param("obs_K", gains)
    v = w.work("obs_v", dims.m)
    innov = w.work("obs_innov", dims.p)
    fn = w.helper(ts_observer_rhs)
    u, mh = Names.u, Names.muhat
    w.comment("T–S observer (52)" + (" with the fault estimate" if with_fault else ""))
    w.line(f"for a in range({dims.m}):")
    w.line(f"    {v}[a] = {u}[a] + {mh}[a]" if with_fault else f"    {v}[a] = {u}[a] + 0.0")
    w.line(f"{fn}({Names.h}, {A}, {B}, {C}, {K}, {Names.xs}, {v}, {Names.y}, {innov}, "
           f"{Names.dxs})")  # fmt: skip


@dataclass(frozen=True)
class TSLuenbergerObserver(Estimator):
    """T–S observer with gains ``K_i`` of shape (L, n, p).

    ``premise_source``: ``"state"`` evaluates ``h_i(z)`` on the measured premise variables (the
    paper's assumption in both examples), ``"estimate"`` on ``x̂``.
    """

    model: TSModel
    gains: np.ndarray
    premise_source: PremiseSource = "state"
    name: str = "luenberger"
    tunables = ("gains",)

    def __post_init__(self) -> None:
        init_observer(self)

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        emit_ts_observer(w, dims, self.model, self.gains, with_fault=False)

    def rhs(self, xhat, u, y, h) -> np.ndarray:
        """Reference (numpy) evaluation of ``x̂'`` for one set of weights ``h`` (L,)."""
        A, B, C = self.model.blend(h)
        K = np.tensordot(np.asarray(h, float), self.gains, axes=1)
        xhat = np.asarray(xhat, float)
        return A @ xhat + B @ np.atleast_1d(u) - K @ (C @ xhat - np.atleast_1d(y))
