"""Files: ``trajectory.csv`` and ``metrics.json``.

Both appear whole: written under a temporary name in the target folder, then renamed
(:func:`os.replace`), so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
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


#: Number format of ``trajectory.csv`` (that of ``np.savetxt(..., fmt="%.10g")``).
_FMT = "%.10g"

#: Rows formatted per ``%`` operation.
_CHUNK_ROWS = 2048


def _atomic_write(path: Path, chunks: Iterable[str], *, encoding: str) -> Path:
    """Write the text ``chunks`` to ``path``: a temporary file in its folder, then a rename.

    The temporary file is created like ``open(path, "w")`` creates one (mode 0o666 less the
    umask), so the result has the permissions a plain write would give it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(6).hex()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w", encoding=encoding) as fh:
            for chunk in chunks:
                fh.write(chunk)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def csv_chunks(data: np.ndarray, header: str) -> Iterable[str]:
    """The text ``np.savetxt(f, data, delimiter=",", header=header, comments="", fmt="%.10g")``
    writes, in pieces: the same ``%`` formatting of each value, applied to many rows at once.
    """
    yield header + "\n"
    data = np.asarray(data, dtype=np.float64)
    if data.ndim == 1:
        data = data[:, None]
    if data.size == 0:
        return
    row = ",".join([_FMT] * data.shape[1]) + "\n"
    block = row * _CHUNK_ROWS
    for start in range(0, data.shape[0], _CHUNK_ROWS):
        part = data[start : start + _CHUNK_ROWS]
        fmt = block if part.shape[0] == _CHUNK_ROWS else row * part.shape[0]
        yield fmt % tuple(part.ravel().tolist())


def write_trajectory(result: SimulationResult, path: Path, *, every: int = 1) -> Path:
    """Write ``trajectory.csv`` (every ``every``-th sample; NaN written as ``nan``).

    The bytes are those of ``np.savetxt(path, data, delimiter=",", header=..., comments="",
    fmt="%.10g")``; the file appears whole (temporary name, then rename).
    """
    data = trajectory_array(result)[:: max(int(every), 1)]
    header = ",".join(trajectory_columns(result))
    return _atomic_write(Path(path), csv_chunks(data, header), encoding="latin1")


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
    """Write ``data`` as indented JSON (NaN and inf as ``null``); the file appears whole."""
    text = json.dumps(_clean(data), indent=2, allow_nan=False) + "\n"
    return _atomic_write(Path(path), [text], encoding="utf-8")
