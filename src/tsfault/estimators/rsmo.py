"""Strategy 1: the T–S robust sliding-mode observer with the nonlinear inverse (paper §3).

Local observers, one per rule, on the local states ``x_i = h_i x`` (12):

``x̂_i' = A_i x̂_i + h_i B_i u − K_i (ŷ_i − y_i) + h_i B_i ν_i``, ``ŷ_i = C_i x̂_i``,
``y_i = h_i y`` (20)–(21); sliding surface ``s_i = F_i (C_i x̂_i − y_i)`` (23); switching law

``ν_i = −(s_iᵀ M_i h_i B_i)ᵀ / ‖s_iᵀ M_i h_i B_i‖ · (ρ_i ‖s_i‖ ‖M_i h_i B_i‖ + Δ_i)``,
``Δ_i = η (1/2)^β ‖s_i‖^{2β}``, ``M_i = F_i C_i`` (24), ``ν_i = 0`` where the denominator is 0;

``x̂ = Σ_i x̂_i`` (34), and the fault ``μ̂ = g_k^{-1}(x̂, y, y_e', …, y_e^{(k)}) − u`` (46)
with the derivative filter (45) and the inverse (37)–(40) of the plant.

Two named deviations a working variant may use: ``boundary_layer`` (default 0: the law as
published) replaces ``g/‖g‖`` by ``g/max(‖g‖, boundary_layer)``; ``combination="blended"``
(default ``"local"``: (20) and (34) as published) runs one observer
``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (C_i x̂ − y) + B_i ν_i]`` with ``s_i = F_i (C_i x̂ − y)``
instead of the local observers, whose states ``h_i x`` do not obey (14) when ``h_i`` varies
(Lemma 1 only shows that their *sum* obeys (9)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.estimators.luenberger import PremiseSource, init_observer, positive
from tsfault.inverse.nonlinear import NonlinearInverse, nonlinear_inverse, rank_CB
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel


@dataclass(frozen=True)
class SlidingModeObserver:
    """Strategy 1: RSMO (20)–(24), (34) with the nonlinear inverse (46).

    ``gains`` K_i (L, n, p); ``sliding`` F_i (L, q, p) (a scalar or a (L,) vector is taken as
    q = p = 1); ``rho`` (L,) or a scalar; ``eta`` in (0, 1) and ``beta`` > 0 as in (24).
    Refuses a plant with rank(CB) < m (Assumption 1 and the paper's remark on Example 2).
    """

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    sliding: np.ndarray
    rho: np.ndarray | float = 5.0
    eta: float = 0.1
    beta: float = 10.0
    tau: float = 0.005
    boundary_layer: float = 0.0
    combination: Literal["local", "blended"] = "local"
    inverse: NonlinearInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s1"

    def __post_init__(self) -> None:
        m = self.model
        L, p = m.n_rules, m.n_outputs
        rank_CB(m, require=True)
        init_observer(self, with_tau=True)
        F = np.asarray(self.sliding, dtype=float)
        if F.ndim <= 1 and p == 1:
            F = np.broadcast_to(F.reshape(-1), (L,)).reshape(L, 1, 1)
        if F.ndim != 3 or F.shape[0] != L or F.shape[2] != p:
            raise ShapeError(f"sliding matrices F have shape {F.shape}; expected ({L}, q, {p})")
        F = np.ascontiguousarray(F)
        F.setflags(write=False)
        object.__setattr__(self, "sliding", F)
        rho = np.broadcast_to(np.asarray(self.rho, dtype=float).reshape(-1), (L,)).copy()
        if not np.all(np.isfinite(rho)) or np.any(rho < 0):
            raise InvalidValueError(f"rho = {self.rho!r}; expected finite values >= 0")
        rho.setflags(write=False)
        object.__setattr__(self, "rho", rho)
        eta = float(self.eta)
        if not (math.isfinite(eta) and 0.0 <= eta < 1.0):  # (24): 0 < eta < 1; 0 switches Δ off
            raise InvalidValueError(f"eta = {self.eta!r}; expected a value in [0, 1)")
        object.__setattr__(self, "eta", eta)
        object.__setattr__(self, "beta", positive("beta", self.beta))
        layer = float(self.boundary_layer)
        if not (math.isfinite(layer) and layer >= 0):
            raise InvalidValueError(f"boundary_layer = {layer!r}; expected a finite value >= 0")
        object.__setattr__(self, "boundary_layer", layer)
        if self.combination not in ("local", "blended"):
            raise InvalidValueError(
                f"combination = {self.combination!r}; expected 'local' or 'blended'"
            )
        if self.inverse is None:
            object.__setattr__(self, "inverse", nonlinear_inverse(self.plant))

    @property
    def order(self) -> int:
        return self.inverse.order

    @property
    def local(self) -> bool:
        return self.combination == "local"

    @property
    def n_local(self) -> int:
        """Estimator states: one local copy of the state per rule (local form), else n."""
        n = self.model.n_states
        return self.model.n_rules * n if self.local else n
