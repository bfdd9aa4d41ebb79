"""Prepared runs on disk: a ``tsfault simulate`` or ``run`` seen before loads its run and
derives nothing again.

Everything a run derives from its case or TOML file before the time loop starts — the plant's
tapes, the T–S model and its premises, the inverse system, the certified gains, the generated
source and its parameter vectors, the initial state and the signal tables — ends up in one
:class:`~tsfault.sim.frozen.FrozenRun`. It is stored, with what the metrics take from the setup
(the target's name, the evaluation window, the seed, noise, τ and notes, and the target's
warnings), under a key of every input it depends on:

* what was typed (the case name or the path) and the overrides (``dt``, ``t_final``, ``seed``,
  ``method``, ``noise_power``, ``tau``, ``allow_partial_step``);
* for a configuration, the bytes of the TOML file and of every file it names (a ``[[signal]]``
  CSV: any string value that names an existing file beside it);
* the code: tsfault's source files and the versions of numpy, SciPy, sympy, numba, cvxpy and
  Clarabel (:func:`tsfault.cache.store.code_fingerprint`).

A warm command loads the entry and the compiled kernel and runs; it imports neither sympy nor
cvxpy nor scipy.optimize. The entry holds exactly the float64 and int64 arrays the live run
used, and its rows become a result through the same code, so a cached run equals an uncached
one bit for bit. A run that does not end ``ok``, or that needs the setup's objects (a
fault-tolerant-control comparison, a poor run's noise gain), runs the live setup. An entry
that cannot be read is removed and rebuilt, with a :class:`RunCacheWarning`.
``TSFAULT_RUN_CACHE=0`` turns the cache off.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tsfault.cache import store
from tsfault.sim.frozen import FrozenRun
from tsfault.sim.result import SimulationResult

__all__ = ["Ran", "RunCacheWarning", "entry_path", "remember", "run", "run_key"]

#: Version of the key and the entry's app part.
FORMAT = 1


class RunCacheWarning(UserWarning):
    """A stored run could not be used; it was removed and is rebuilt (the message names it)."""


def _named_files(data: Any, base: Path) -> list[Path]:
    """The existing files that string values of a parsed TOML ``data`` name, beside it."""
    found: list[Path] = []
    if isinstance(data, dict):
        for value in data.values():
            found += _named_files(value, base)
    elif isinstance(data, list):
        for value in data:
            found += _named_files(value, base)
    elif isinstance(data, str) and 0 < len(data) < 4096 and "\n" not in data:
        try:
            path = base / data
            if path.is_file():
                found.append(path)
        except (OSError, ValueError):
            pass
    return found


def run_key(spec: str, overrides: dict[str, Any]) -> str:
    """The key of a run of ``spec`` with ``overrides`` (module docstring); the errors of
    :func:`tsfault.app.resolve.locate` for a name that is neither a file nor a case."""
    from tsfault.app.resolve import locate

    path, case = locate(spec)
    given = {k: v for k, v in overrides.items() if v is not None}  # None keeps the target's
    h = hashlib.sha256(f"run {FORMAT}; {store.code_fingerprint()}".encode())
    h.update(json.dumps({"spec": str(spec), "overrides": given}, sort_keys=True).encode())
    h.update(f"; case {None if case is None else case.name}".encode())
    if path is not None:
        raw = Path(path).read_bytes()
        h.update(f"; config {path} {len(raw)}".encode())
        h.update(raw)
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
            data = {}
        for named in sorted(set(_named_files(data, Path(path).parent))):
            h.update(f"; file {named}".encode())
            h.update(named.read_bytes())
    return h.hexdigest()[:32]


def entry_path(key: str) -> Path:
    return store.folder("runs") / f"run_{key}.npz"


@dataclass(frozen=True)
class Stored:
    """A stored run and what the metrics take from its setup."""

    frozen: FrozenRun
    name: str
    window: tuple[float, float]
    extra: dict[str, Any]
    warnings: tuple[str, ...]


def load(key: str) -> Stored | None:
    """The stored run of ``key``; ``None`` if there is none, or (with a warning, the file
    removed) if it cannot be used."""
    path = entry_path(key)
    if not path.exists():
        return None
    try:
        meta, arrays = store.read_entry(path)
        app = meta["app"]
        if app["format"] != FORMAT or app["key"] != key:
            raise ValueError("an entry of another key or layout")
        return Stored(
            frozen=FrozenRun.from_entry(meta, arrays),
            name=str(app["name"]),
            window=(float(app["window"][0]), float(app["window"][1])),
            extra=dict(app["extra"]),
            warnings=tuple(str(w) for w in app["warnings"]),
        )
    except (store.EntryError, KeyError, TypeError, ValueError, IndexError) as exc:
        _discard(path, exc)
        return None


def _discard(path: Path, exc: Exception) -> None:
    warnings.warn(
        f"run cache: {path} could not be used ({type(exc).__name__}: {str(exc)[:160]}); it "
        "was removed and the run is prepared again",
        RunCacheWarning,
        stacklevel=3,
    )
    try:
        path.unlink()
    except OSError:
        pass


def remember(key: str, prep, *, name: str, setup, warnings: list[str]) -> Path | None:
    """Store the prepared run ``prep`` of ``setup`` under ``key``; its path, or ``None`` when
    the run is not one to store (:func:`~tsfault.sim.frozen.freeze`) or the folder is not
    writable."""
    from tsfault.app.runner import run_extra
    from tsfault.sim.frozen import freeze

    frozen = freeze(prep)
    if frozen is None:
        return None
    meta, arrays = frozen.to_entry()
    meta["app"] = {
        "format": FORMAT,
        "key": key,
        "name": name,
        "window": [float(v) for v in setup.eval_window],
        "extra": run_extra(setup, {}),
        "warnings": list(warnings),
    }
    try:
        return store.write_entry(entry_path(key), meta, arrays)
    except (TypeError, ValueError):  # a note that is not plain JSON (a non-finite number)
        return None


@dataclass(frozen=True)
class Ran:
    """A run of a target: its name, result, ``metrics.json`` record, the target's warnings,
    ``setup()`` (the setup, built when asked for) and whether it came from the cache."""

    name: str
    result: SimulationResult
    metrics: dict[str, Any]
    warnings: tuple[str, ...]
    setup: Callable[[], Any]
    cached: bool


def run(spec: str, overrides: dict[str, Any], *, ftc=None) -> Ran:
    """Run ``spec`` (a built-in case or a TOML file) with ``overrides``: from the stored run if
    there is one and it ends ``ok``, else from its setup (storing the prepared run)."""
    key = None
    if ftc is None and store.enabled("run"):
        key = run_key(spec, overrides)
        hit = load(key)
        result = None
        if hit is not None:
            try:
                result = hit.frozen.simulate()
            except (ValueError, KeyError, TypeError, OSError) as exc:  # never fails a run
                _discard(entry_path(key), exc)
        if hit is not None and result is not None:
            from tsfault.metrics import summarise

            metrics = summarise(result, case=hit.name, window=hit.window, extra=hit.extra)
            return Ran(hit.name, result, metrics, hit.warnings, _builder(spec, overrides), True)
    from tsfault.app.resolve import resolve
    from tsfault.app.runner import run_setup

    target = resolve(spec)
    setup = target.setup(**overrides)
    found = tuple(target.warnings())
    keep = None
    if key is not None and getattr(setup, "ftc", None) is None:

        def keep(prep) -> None:
            remember(key, prep, name=target.name, setup=setup, warnings=list(found))

    result, metrics = run_setup(setup, case=target.name, ftc=ftc, remember=keep)
    return Ran(target.name, result, metrics, found, lambda: setup, False)


def _builder(spec: str, overrides: dict[str, Any]) -> Callable[[], Any]:
    def build():
        from tsfault.app.resolve import resolve

        return resolve(spec).setup(**overrides)

    return build
