"""Parameter studies over built-in cases: noise power × filter time constant, and seeds.

Every point is a full, independent simulation; the study returns the metrics of each run so a
user sees the trade-off (a short filter time constant τ follows the output derivatives more
closely but amplifies noise, see (45)).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tsfault.cases import build_case
from tsfault.runner import run_setup


def noise_tau_grid(
    case: str,
    *,
    noise_powers: Sequence[float],
    taus: Sequence[float],
    seeds: Sequence[int] = (0,),
) -> list[dict[str, Any]]:
    """Run ``case`` for every (noise power, τ, seed); one metrics dict per run."""
    rows = []
    for power in noise_powers:
        for tau in taus:
            for seed in seeds:
                setup = build_case(case, noise_power=power, tau=tau, seed=seed)
                rows.append(run_setup(setup, case=case)[1])
    return rows


def grid_table(rows: list[dict[str, Any]]) -> str:
    """Text table: rows = noise power, columns = τ, cells = fault RMSE per channel (seed mean)."""
    powers = sorted({r["noise_power"] for r in rows})
    taus = sorted({r["tau"] for r in rows})
    width = 24
    head = "noise power \\ tau".ljust(18) + "".join(f"{t:<{width}g}" for t in taus)
    lines = [head]
    for p in powers:
        cells = []
        for t in taus:
            sel = [r for r in rows if r["noise_power"] == p and r["tau"] == t]
            if any(r["diverged"] or r["fault_rmse"] is None for r in sel):
                cells.append("diverged".ljust(width))
                continue
            mean = np.mean([r["fault_rmse"] for r in sel], axis=0)
            cells.append(("[" + ", ".join(f"{v:.3g}" for v in mean) + "]").ljust(width))
        lines.append(f"{p:<18g}" + "".join(cells))
    return "\n".join(lines)
