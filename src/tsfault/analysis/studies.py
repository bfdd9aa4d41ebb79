"""The numbers of a study, from its rows (one ``metrics.json`` record per run): a Monte Carlo
study's fault-RMSE statistics and a sweep's cells. Each reads the rows once (a study's store
streams through; only the fault RMSEs are kept), so the CLI's table, its JSON and the figures
(:mod:`tsfault.plots.studies`) show the same numbers."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np


def _evaluated(r: dict[str, Any]) -> bool:
    return not r["diverged"] and r["fault_rmse"] is not None and None not in r["fault_rmse"]


def mc_statistics(rows: Iterable[dict[str, Any]], *, keep: bool = False) -> dict[str, Any]:
    """Mean, standard deviation and 5/50/95 % quantiles of the fault RMSE per channel over the
    runs that did not diverge; how many diverged. ``keep``: also ``"fault_rmse_runs"``, the
    evaluated runs' fault RMSEs (runs × channels), for a histogram."""
    runs = diverged = 0
    ok = []
    for r in rows:
        runs += 1
        diverged += bool(r["diverged"])
        if _evaluated(r):
            ok.append(r["fault_rmse"])
    out: dict[str, Any] = {"runs": runs, "diverged": diverged, "evaluated": len(ok)}
    if ok:
        f = np.array(ok)
        out.update(
            {
                "fault_rmse_mean": f.mean(axis=0).tolist(),
                "fault_rmse_std": f.std(axis=0, ddof=1).tolist() if len(ok) > 1 else None,
                "fault_rmse_p5": np.quantile(f, 0.05, axis=0).tolist(),
                "fault_rmse_p50": np.quantile(f, 0.5, axis=0).tolist(),
                "fault_rmse_p95": np.quantile(f, 0.95, axis=0).tolist(),
            }
        )
        if keep:
            out["fault_rmse_runs"] = f
    return out


def grid_cells(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One cell per (noise power, τ) of a sweep, in that order: ``runs`` (seeds), ``diverged``
    (how many diverged) and ``fault_rmse_mean`` per channel over the seeds (None when a run of
    the cell diverged or has no fault estimate)."""
    cells: dict[tuple[float, float], list] = {}
    for r in rows:
        cell = cells.setdefault((float(r["noise_power"]), float(r["tau"])), [])
        cell.append((bool(r["diverged"]), r["fault_rmse"] if _evaluated(r) else None))
    out = []
    for (power, tau), runs in sorted(cells.items()):
        good = [v for _d, v in runs if v is not None]
        out.append(
            {
                "noise_power": power,
                "tau": tau,
                "runs": len(runs),
                "diverged": sum(d for d, _v in runs),
                "fault_rmse_mean": (
                    np.mean(np.array(good, dtype=float), axis=0).tolist()
                    if good and len(good) == len(runs)
                    else None
                ),
            }
        )
    return out
