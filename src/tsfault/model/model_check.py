"""How far a T–S model is from its plant: the blended model ``Σ h_i (A_i x + B_i u + a_i)``
against ``f(x, u)``, and ``Σ h_i C_i x`` against ``h(x)``, at random points of the declared
region (paper (3) and (11) against (2)). Exact for a sector model (about 1e-12); for a
Jacobian model it is the linearisation error that ``tsfault check`` reports."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tsfault.errors import InvalidValueError
from tsfault.model.expressions import parse_expression
from tsfault.model.plant import NonlinearPlant
from tsfault.model.sector import SectorModel
from tsfault.model.tape import compile_tape
from tsfault.model.ts_model import TSModel

__all__ = ["SectorCheck", "check_sector_model"]


@dataclass(frozen=True, eq=False)
class SectorCheck:
    """Blended model against the plant at ``samples`` random points of the region.

    ``max_error``: largest ``|f(x, u) - sum_i h_i (A_i x + B_i u + a_i)|_inf``; ``max_output_error``
    the same for ``h``; ``max_relative_error``: ``max_error`` divided by ``max(1, |f|_inf)``
    at each point; ``worst_point`` the ``(x, u)`` of ``max_error``.
    """

    samples: int
    max_error: float
    max_output_error: float
    max_relative_error: float
    worst_point: np.ndarray

    def summary(self) -> str:
        return (
            f"blended model vs plant at {self.samples} points of the region: max |f - f_TS| = "
            f"{self.max_error:.3g} (relative {self.max_relative_error:.3g}), max |h - h_TS| = "
            f"{self.max_output_error:.3g}"
        )


def check_sector_model(
    model: SectorModel | TSModel,
    plant: NonlinearPlant,
    *,
    samples: int = 2000,
    seed: int = 0,
) -> SectorCheck:
    """Compare the blended T–S model with ``plant`` at random points of the declared region.

    States with finite bounds are sampled uniformly in them, the others in ``[-1, 1]``; inputs
    in ``[-1, 1]``. The weights come from the model's premise variables parsed exactly as the
    simulator parses them. Works for any :class:`TSModel` whose premise variables are strings
    in the state names (for a sector model the error is ~1e-12).
    """
    ts = model.model if isinstance(model, SectorModel) else model
    if not isinstance(ts, TSModel):
        raise InvalidValueError(f"model is {type(model).__name__}; expected a SectorModel")
    n, m = plant.n_states, plant.n_inputs
    rng = np.random.default_rng(seed)
    bounds = plant.bounds or tuple((-math.inf, math.inf) for _ in range(n))
    lo = np.array([b[0] if math.isfinite(b[0]) and math.isfinite(b[1]) else -1.0 for b in bounds])
    hi = np.array([b[1] if math.isfinite(b[0]) and math.isfinite(b[1]) else 1.0 for b in bounds])
    x = lo + (hi - lo) * rng.random((samples, n))
    u = rng.uniform(-1.0, 1.0, (samples, m))
    syms = {s.name: s for s in plant.states}
    zexprs = [
        parse_expression(v, syms, what=f"premise variable {v!r}") for v in ts.premise.variables
    ]
    z = compile_tape(zexprs, plant.states).rows(x)
    h = ts.premise.weights(z)
    f_plant = plant.f_tape().rows(np.hstack([x, u]))
    y_plant = plant.h_tape().rows(x)
    f_ts = np.einsum("ti,inj,tj->tn", h, ts.A, x) + np.einsum("ti,inj,tj->tn", h, ts.B, u)
    if ts.is_affine:
        f_ts += h @ ts.affine
    y_ts = np.einsum("ti,ipj,tj->tp", h, ts.C, x)
    err = np.max(np.abs(f_plant - f_ts), axis=1)
    rel = err / np.maximum(1.0, np.max(np.abs(f_plant), axis=1))
    k = int(np.argmax(err))
    worst = np.concatenate([x[k], u[k]])
    worst.setflags(write=False)
    return SectorCheck(
        samples=int(samples),
        max_error=float(err[k]),
        max_output_error=float(np.max(np.abs(y_plant - y_ts))),
        max_relative_error=float(np.max(rel)),
        worst_point=worst,
    )
