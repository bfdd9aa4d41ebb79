"""Parameter studies over built-in cases: noise power × filter time constant, and seeds.

Every point is a full, independent simulation; the study returns the metrics of each run so a
user sees the trade-off (a short filter time constant τ follows the output derivatives more
closely but amplifies noise, see (45)).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from tsfault.cases import build_case
from tsfault.errors import InvalidValueError
from tsfault.runner import parallel_map, run_setup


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


def monte_carlo(
    case: str,
    *,
    runs: int,
    noise_power: float | None = None,
    x0_spread: float = 0.0,
    seed: int = 0,
    t_final: float | None = None,
    jobs: int = 1,
    progress=None,
) -> list[dict[str, Any]]:
    """``runs`` independent runs of ``case``: a fresh noise realisation each (noise power
    ``noise_power``, or the case's own noise) and, with ``x0_spread > 0``, an initial state
    drawn uniformly within ``± x0_spread`` of the case's ``x0``. One metrics dict per run,
    in order; every run's seed and offset is recorded, so any run can be repeated alone.
    """
    if not (isinstance(runs, int) and runs >= 1):
        raise InvalidValueError(f"runs = {runs!r}; expected an integer >= 1")
    if not (np.isfinite(x0_spread) and x0_spread >= 0):
        raise InvalidValueError(f"x0_spread = {x0_spread!r}; expected a finite value >= 0")
    probe = build_case(case, noise_power=noise_power, t_final=t_final)
    noisy = probe.scenario.process_noise is not None and probe.scenario.process_noise.power > 0
    if not noisy and x0_spread == 0:
        raise InvalidValueError(
            f"case {case!r} is noise-free and x0_spread is 0: every run would be identical; "
            "give a noise power or an initial-state spread"
        )
    rng = np.random.default_rng(seed)
    n = probe.plant.n_states
    seeds = rng.integers(0, 2**31 - 1, size=runs)
    offsets = (
        rng.uniform(-x0_spread, x0_spread, size=(runs, n)) if x0_spread else np.zeros((runs, n))
    )
    items = [(int(s), tuple(float(v) for v in o)) for s, o in zip(seeds, offsets, strict=True)]
    run = functools.partial(_mc_run, case=case, noise_power=noise_power, t_final=t_final)
    return parallel_map(run, items, jobs=jobs, progress=progress)


def _mc_run(item, *, case: str, noise_power: float | None, t_final: float | None) -> dict[str, Any]:
    seed, offset = item
    setup = build_case(case, noise_power=noise_power, seed=seed, t_final=t_final)
    if any(offset):
        x0 = tuple(a + b for a, b in zip(setup.scenario.x0, offset, strict=True))
        setup = replace(setup, scenario=replace(setup.scenario, x0=x0))
    return run_setup(setup, case=case, extra={"x0_offset": list(offset)})[1]


def mc_statistics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, standard deviation and 5/50/95 % quantiles of the fault RMSE per channel over the
    runs that did not diverge; how many diverged."""
    ok = [
        r
        for r in rows
        if not r["diverged"] and r["fault_rmse"] is not None and None not in r["fault_rmse"]
    ]
    out: dict[str, Any] = {
        "runs": len(rows),
        "diverged": sum(r["diverged"] for r in rows),
        "evaluated": len(ok),
    }
    if ok:
        f = np.array([r["fault_rmse"] for r in ok])
        out.update(
            {
                "fault_rmse_mean": f.mean(axis=0).tolist(),
                "fault_rmse_std": f.std(axis=0, ddof=1).tolist() if len(ok) > 1 else None,
                "fault_rmse_p5": np.quantile(f, 0.05, axis=0).tolist(),
                "fault_rmse_p50": np.quantile(f, 0.5, axis=0).tolist(),
                "fault_rmse_p95": np.quantile(f, 0.95, axis=0).tolist(),
            }
        )
    return out
