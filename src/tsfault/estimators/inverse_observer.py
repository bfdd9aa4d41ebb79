"""Strategy 2: the T–S fuzzy observer integrated with the inverse system (paper §4).

Two forms, both with the derivative filter (45) of time constant ``τ`` and order
``a = max r_j``:

* :class:`TSInverseObserver` — Theorem 4, (52)–(53):
  ``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (ŷ − y) + B_i μ̂]``,
  ``μ̂ = Σ h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂) − u`` (with the typo of (53) corrected: the
  printed ``^{-1}`` on the vector of filtered derivatives is a minus sign).
* :class:`NonlinearInverseObserver` — Remark 4: ``x̂' = f(x̂, u + μ̂) − Σ h_i K_i (ŷ − y)``,
  ``μ̂ = g^{-1}(x̂, y, y_e', …, y_e^{(a)}) − u``, with ``g^{-1}`` from the plant's Lie
  derivatives (:func:`tsfault.inverse.nonlinear.nonlinear_inverse`).

The gains ``K_i`` are those of (56): ``Σ_i Σ_j h_i h_j (Ā_i − K_i C_j)`` stable; see
:mod:`tsfault.design.observer_gains`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsfault.estimators.luenberger import PremiseSource, init_observer
from tsfault.inverse.linear import TSInverse, ts_inverse
from tsfault.inverse.nonlinear import NonlinearInverse, nonlinear_inverse
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel


@dataclass(frozen=True)
class TSInverseObserver:
    """Strategy 2 in the T–S form (52)–(53); gains (L, n, p)."""

    model: TSModel
    gains: np.ndarray
    tau: float = 0.005
    inverse: TSInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s2"

    def __post_init__(self) -> None:
        init_observer(self, with_tau=True)
        if self.inverse is None:
            object.__setattr__(self, "inverse", ts_inverse(self.model))

    @property
    def order(self) -> int:
        return self.inverse.order


@dataclass(frozen=True)
class NonlinearInverseObserver:
    """Strategy 2 in the nonlinear form of Remark 4.

    ``model`` supplies the weights ``h_i`` that blend the gains (L, n, p); ``plant`` supplies
    ``f``, ``h`` and the inverse ``g^{-1}``.
    """

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    tau: float = 0.005
    inverse: NonlinearInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s2-nonlinear"

    def __post_init__(self) -> None:
        init_observer(self, with_tau=True)
        if self.inverse is None:
            object.__setattr__(self, "inverse", nonlinear_inverse(self.plant))

    @property
    def order(self) -> int:
        return self.inverse.order
