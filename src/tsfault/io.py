"""Files: ``trajectory.csv`` and ``metrics.json``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from tsfault.sim.result import SimulationResult


def trajectory_columns(result: SimulationResult) -> list[str]:
    """Column names: ``t, x1.., xhat1.., u1.., y1.., mu1.., muhat1..``."""
    cols = ["t"]
    for prefix, arr in (
        ("x", result.x),
        ("xhat", result.xhat),
        ("u", result.u),
        ("y", result.y),
        ("mu", result.mu),
        ("muhat", result.muhat),
    ):
        cols += [f"{prefix}{j + 1}" for j in range(arr.shape[1])]
    return cols


def trajectory_array(result: SimulationResult) -> np.ndarray:
    return np.column_stack(
        [result.t, result.x, result.xhat, result.u, result.y, result.mu, result.muhat]
    )


def write_trajectory(result: SimulationResult, path: Path, *, every: int = 1) -> Path:
    """Write ``trajectory.csv`` (every ``every``-th sample; NaN written as ``nan``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = trajectory_array(result)[:: max(int(every), 1)]
    np.savetxt(
        path,
        data,
        delimiter=",",
        header=",".join(trajectory_columns(result)),
        comments="",
        fmt="%.10g",
    )
    return path


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """Read a ``trajectory.csv`` back as a dict of columns."""
    path = Path(path)
    with path.open() as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, j] for j, name in enumerate(header)}


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf become None, numpy scalars become Python numbers."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(data: Any, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(data), indent=2, allow_nan=False) + "\n")
    return path
