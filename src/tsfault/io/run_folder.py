"""A run folder: its files, and ``manifest.json`` written last; :func:`read_record` loads it
back (:func:`tsfault.read_run` makes a :class:`tsfault.Run` of it).

Writing a folder goes through :func:`recording`: on entry the temporary files of an earlier
run killed while it wrote are removed, and the manifest of an older run in the folder is
replaced by one that says ``finished: false`` (so old files can never pass for new ones; a new
folder is not created before the first file); each file is written whole
(:mod:`tsfault.files`); when every file is written, the manifest says ``finished: true`` and
lists each file with its size. A run killed at any moment therefore leaves a folder without a
manifest or with one that says unfinished, and :func:`read_record` refuses it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from tsfault.errors import DataColumnError, RunFolderError
from tsfault.files import remove_stale_temporaries
from tsfault.sim.columns import channel_columns
from tsfault.sim.result import SimulationResult

MANIFEST = "manifest.json"
#: Version of the manifest layout.
FORMAT = 1


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _write_manifest(out: Path, record: dict[str, Any]) -> Path:
    from tsfault.io.trajectory import write_json

    return write_json(record, out / MANIFEST)


@contextlib.contextmanager
def recording(out: str | Path, what: Mapping[str, Any]) -> Iterator[list[Path]]:
    """Write a run folder: yields the list the caller appends each written file to; the
    manifest (``what`` ran, tsfault's version, the files and their sizes) is written last,
    and says ``finished: true`` only if the block ended without an exception."""
    from tsfault import __version__

    out = Path(out)
    remove_stale_temporaries(out)  # of an earlier run killed while it wrote
    record: dict[str, Any] = {
        "format": FORMAT,
        "tsfault": __version__,
        "what": dict(what),
        "started": _now(),
        "finished": False,
    }
    if (out / MANIFEST).exists():  # an older run's: it no longer describes the folder
        _check_ours(out / MANIFEST)
        _write_manifest(out, record)
    written: list[Path] = []
    yield written
    files = {}
    for path in written:
        rel = Path(path).relative_to(out).as_posix()
        files[rel] = Path(path).stat().st_size
    _write_manifest(out, {**record, "finished": True, "ended": _now(), "files": files})


def _check_ours(path: Path) -> None:
    """RunFolderError unless ``path`` is a manifest tsfault wrote (a JSON object with its
    ``format`` and ``tsfault`` keys): another program's ``manifest.json`` is never replaced."""
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        record = None
    if not (isinstance(record, dict) and "format" in record and "tsfault" in record):
        raise RunFolderError(
            f"{path}: a manifest.json that tsfault did not write (no 'format' and 'tsfault' "
            "keys); it is not replaced: give --out a folder of its own"
        )


def frozen_record(value: Any) -> Any:
    """A read-only copy: mappings become mapping proxies, lists tuples."""
    if isinstance(value, dict):
        return MappingProxyType({k: frozen_record(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(frozen_record(v) for v in value)
    return value


@dataclass(frozen=True)
class RunRecord:
    """A finished run folder's files, read back: ``metrics`` (the ``metrics.json`` record,
    read-only), ``trajectory`` (column name -> read-only array of ``trajectory.csv``),
    ``manifest``."""

    path: Path
    metrics: Mapping[str, Any]
    trajectory: Mapping[str, np.ndarray]
    manifest: Mapping[str, Any]


def _is_int(value: Any, equal: int | None = None) -> bool:
    """``value`` is an int (not a bool) >= 0, and ``equal`` if given."""
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
    return ok and (equal is None or value == equal)


def _plain_name(name: str) -> bool:
    """A file name inside the folder itself (no path, no ``..``)."""
    return bool(name) and name not in (".", "..") and "/" not in name and "\\" not in name


def read_manifest(folder: str | Path) -> Mapping[str, Any]:
    """The manifest of a finished run folder; RunFolderError if there is none, if the run did
    not finish, or if a file it lists is missing or has another size (truncated)."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: not a folder")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(
            f"{folder}: no {MANIFEST}: the run did not finish, or the folder was not written "
            "by tsfault"
        ) from None
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: unreadable manifest ({exc})") from None
    if not isinstance(manifest, dict) or not _is_int(manifest.get("format"), FORMAT):
        raise RunFolderError(f"{path}: not a tsfault manifest of format {FORMAT}")
    if manifest.get("finished") is not True:
        raise RunFolderError(
            f"{folder}: the run did not finish (started {manifest.get('started')}, "
            "stopped before its files were complete); run it again"
        )
    files = manifest.get("files", {})
    if not isinstance(files, dict) or not all(
        _plain_name(name) and _is_int(size) for name, size in files.items()
    ):
        raise RunFolderError(
            f"{path}: 'files' is not a table of the folder's file names and their sizes in "
            "bytes; the manifest is damaged: run again"
        )
    for name, size in files.items():
        file = folder / name
        if not file.is_file():
            raise RunFolderError(f"{folder}: {name} is listed in {MANIFEST} but missing")
        if file.stat().st_size != size:
            raise RunFolderError(
                f"{folder}: {name} has {file.stat().st_size} bytes; the manifest says {size} "
                "(changed or truncated after the run)"
            )
    return frozen_record(manifest)


def read_record(folder: str | Path) -> RunRecord:
    """Load the run folder ``folder`` (``tsfault simulate/run/estimate --out``): its metrics
    and trajectory as an immutable :class:`RunRecord`; refuses (RunFolderError) an unfinished or
    changed folder."""
    from tsfault.io.trajectory import read_trajectory

    folder = Path(folder)
    manifest = read_manifest(folder)
    for name in ("metrics.json", "trajectory.csv"):
        if name not in manifest.get("files", {}):
            raise RunFolderError(f"{folder}: {MANIFEST} lists no {name}; not a run folder")
    try:
        metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{folder}: metrics.json is unreadable ({exc})") from None
    if not isinstance(metrics, dict):
        raise RunFolderError(f"{folder}: metrics.json is not a JSON object")
    columns = {}
    for name, values in read_trajectory(folder / "trajectory.csv").items():
        array = np.array(values, dtype=np.float64)
        array.setflags(write=False)
        columns[name] = array
    return RunRecord(folder, frozen_record(metrics), MappingProxyType(columns), manifest)


def _names_from_header(header) -> dict[str, tuple[str, ...]]:
    """Default names (``x1..``, ``u1..``, ``y1..``) counted from a header without metrics."""
    count = {k: sum(1 for c in header if c.startswith(k) and c[len(k) :].isdigit()) for k in "xuy"}
    return {
        "states": tuple(f"x{j + 1}" for j in range(count["x"])),
        "inputs": tuple(f"u{j + 1}" for j in range(count["u"])),
        "outputs": tuple(f"y{j + 1}" for j in range(count["y"])),
    }


def result_from_columns(
    cols: Mapping[str, np.ndarray], metrics: Mapping[str, Any], *, where: str | Path
) -> SimulationResult:
    """The :class:`~tsfault.sim.result.SimulationResult` of a run's ``trajectory.csv``
    columns and its ``metrics.json`` record (``where``: the file, named in errors)."""
    traj = where
    names = metrics.get("channels") or _names_from_header(list(cols))
    blocks = channel_columns(names["states"], names["inputs"], names["outputs"])
    n_t = cols["t"].shape[0]

    def block(key: str, *, optional: bool = False) -> np.ndarray:
        missing = [c for c in blocks[key] if c not in cols]
        if missing and optional:
            return np.empty((n_t, 0))
        if missing:
            raise DataColumnError(f"{traj}: no column {missing[0]!r} of the run's {key} block")
        return (
            np.column_stack([cols[c] for c in blocks[key]]) if blocks[key] else np.empty((n_t, 0))
        )

    t = cols["t"]
    diverged = bool(metrics.get("diverged", False))
    result = SimulationResult(
        t=t,
        x=block("x"),
        xhat=block("xhat", optional=True),
        u=block("u"),
        y=block("y"),
        mu=block("mu"),
        muhat=block("muhat"),
        status="diverged" if diverged else "ok",
        message=metrics.get("message") or "",
        diverged_at=metrics.get("diverged_at"),
        dt=float(metrics.get("dt") or (t[1] - t[0] if n_t > 1 else 0.0)),
        steps=int(metrics.get("steps") or max(n_t - 1, 0)),
        meta={
            "names": {k: tuple(v) for k, v in names.items()},
            "units": dict(metrics.get("units") or {}),
        },
    )
    return result
