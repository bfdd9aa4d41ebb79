"""Run a prepared case: simulate, summarise, write files — the one path every command uses."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from tsfault.cases import CaseSetup
from tsfault.errors import InvalidValueError
from tsfault.io import read_trajectory, write_json, write_trajectory
from tsfault.metrics import summarise
from tsfault.sim.estimate import estimate_from_data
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


def estimate_recording(
    setup: CaseSetup, path: Path, *, method: str = "rk4", name: str = ""
) -> SimulationResult:
    """Run ``setup``'s estimator on a recording: a CSV with columns ``t``, ``u1..``, ``y1..``
    and optionally ``x1..`` (states, for measured premise variables) and ``mu1..`` (a known
    fault, for the error metrics) — the columns ``tsfault simulate`` writes."""
    if setup.estimator is None:
        raise InvalidValueError(f"{name or 'the case'} has no estimator to run on the data")
    cols = read_trajectory(Path(path))
    plant = setup.plant

    def block(prefix: str, width: int, *, required: bool):
        names = [f"{prefix}{j + 1}" for j in range(width)]
        missing = [c for c in names if c not in cols]
        if not missing:
            return np.column_stack([cols[c] for c in names])
        if required:
            raise InvalidValueError(
                f"{path}: columns {', '.join(missing)} are missing; expected t, "
                f"{prefix}1..{prefix}{width} (and optionally x1.., mu1..)"
            )
        return None

    if "t" not in cols:
        raise InvalidValueError(f"{path}: no column 't'")
    return estimate_from_data(
        plant,
        setup.estimator,
        cols["t"],
        block("u", plant.n_inputs, required=True),
        block("y", plant.n_outputs, required=True),
        x=block("x", plant.n_states, required=False),
        mu=block("mu", plant.n_inputs, required=False),
        xhat0=setup.xhat0,
        method=method,
    )


def parallel_map(
    fn: Callable,
    items: Sequence,
    *,
    jobs: int = 1,
    progress: Callable[[Iterable], Iterable] | None = None,
) -> list:
    """``[fn(item) for item in items]``, in order, with ``jobs`` forked worker processes.

    The first item runs in this process, so the compiled kernel is compiled (or loaded) once
    and inherited by the forked workers; where ``fork`` is unavailable everything runs here.
    ``progress`` wraps an iterable (a progress bar) and is advanced once per finished item.
    """
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InvalidValueError(f"jobs = {jobs!r}; expected an integer >= 1")
    items = list(items)
    results: list = [None] * len(items)
    ticks = iter(progress(range(len(items)))) if progress else None

    def tick() -> None:
        if ticks is not None:
            next(ticks, None)

    if not items:
        return results
    results[0] = fn(items[0])
    tick()
    rest = range(1, len(items))
    if jobs > 1 and len(rest) > 1 and "fork" in mp.get_all_start_methods():
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork")) as pool:
            futures = {pool.submit(fn, items[i]): i for i in rest}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                tick()
    else:
        for i in rest:
            results[i] = fn(items[i])
            tick()
    return results
