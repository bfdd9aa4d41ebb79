"""Run a prepared case: simulate, summarise, write files — the one path every command uses."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tsfault.cases import CaseSetup
from tsfault.io import write_json, write_trajectory
from tsfault.metrics import summarise
from tsfault.sim.result import SimulationResult
from tsfault.sim.simulate import simulate


def run_setup(
    setup: CaseSetup, *, case: str, extra: dict[str, Any] | None = None
) -> tuple[SimulationResult, dict[str, Any]]:
    """Simulate ``setup`` and return ``(result, metrics)`` (the ``metrics.json`` record)."""
    result = simulate(
        setup.plant,
        setup.scenario,
        estimator=setup.estimator,
        controller=setup.controller,
        xhat0=setup.xhat0,
    )
    metrics = summarise(
        result,
        case=case,
        window=setup.eval_window,
        extra={
            "seed": setup.scenario.seed,
            "noise_power": getattr(setup.scenario.process_noise, "power", 0.0),
            "tau": getattr(setup.estimator, "tau", None),
            **setup.notes,
            **(extra or {}),
        },
    )
    return result, metrics


def write_run(
    result: SimulationResult, metrics: dict[str, Any], out: Path, *, every: int = 1
) -> tuple[Path, Path]:
    """Write ``out/metrics.json`` and ``out/trajectory.csv`` (every ``every``-th sample)."""
    out = Path(out)
    return (
        write_json(metrics, out / "metrics.json"),
        write_trajectory(result, out / "trajectory.csv", every=every),
    )
