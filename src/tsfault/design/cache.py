"""Certified designs on disk, so that a design solved once is not solved again in every process.

A design is stored under a key that hashes everything its numbers depend on: the kind of
design, the input matrices (their float64 bytes and shapes), the options (alpha, margins,
weights, tolerances), the solver's name, the source of the design code
(:mod:`~tsfault.design.lmi`, :mod:`~tsfault.design.observer_gains`, this module), the tsfault
version and the versions of cvxpy, Clarabel, SciPy and NumPy. The file also holds the inputs
and options themselves, compared exactly on loading (a hash collision cannot hand back the
design of other matrices).

A stored design is never trusted as it is: the caller runs on it the same numpy re-check a
fresh solution gets (:func:`tsfault.design.observer_gains.design_observer_gains`) and solves
afresh if that check fails. A file that cannot be read, or that does not match, is a miss.
Floats are stored as float64 (``.npz``, loaded without pickle; scalars as JSON, whose float
``repr`` round-trips), so a loaded design is bit-identical to the solve that produced it.

The folder is ``$TSFAULT_CACHE_DIR/designs`` if ``TSFAULT_CACHE_DIR`` is set (the generated
kernels live in ``$TSFAULT_CACHE_DIR`` itself, :mod:`tsfault.sim.kernel_cache`), else
``$XDG_CACHE_HOME/tsfault/designs``, else ``~/.cache/tsfault/designs`` (next to
``.../tsfault/kernels``). ``TSFAULT_DESIGN_CACHE=0`` (or ``off``, ``no``, ``false``) turns the
cache off. Files appear whole (:func:`tsfault.cache.store.write_entry`).
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from tsfault.cache import store as entries

__all__ = ["cache_dir", "design_key", "enabled", "load", "store"]

#: Version of the file layout (part of the key).
FORMAT = 1

#: Modules whose source is part of the key (the design code).
_SOURCES = ("lmi.py", "observer_gains.py", "cache.py")

#: Distributions whose versions are part of the key (:func:`tsfault.cache.store.version`).
_DISTRIBUTIONS = (("cvxpy", "cvxpy-base"), "clarabel", "scipy", "numpy")


def cache_dir() -> Path:
    """The folder of stored designs (see the module docstring)."""
    return entries.folder("designs")


def enabled() -> bool:
    """False if ``TSFAULT_DESIGN_CACHE`` is ``0``, ``off``, ``no`` or ``false``."""
    return entries.enabled("design")


@functools.lru_cache(maxsize=1)
def _fingerprint() -> str:
    import platform
    import sys

    from tsfault import __version__
    from tsfault.design.lmi import SOLVER

    h = hashlib.sha256(f"format {FORMAT}; solver {SOLVER}; tsfault {__version__}".encode())
    h.update(f"; {sys.platform} {platform.machine()}".encode())
    for dist in _DISTRIBUTIONS:
        h.update(f"; {entries.version(dist)}".encode())
    here = Path(__file__).resolve().parent
    for name in _SOURCES:
        h.update(name.encode())
        h.update((here / name).read_bytes())
    return h.hexdigest()


def _canonical(options: dict[str, Any]) -> str:
    # json writes floats with repr (exact round trip); non-finite values are refused
    return json.dumps(options, sort_keys=True, allow_nan=False)


def _inputs(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in arrays.items()}


def design_key(kind: str, arrays: dict[str, np.ndarray], options: dict[str, Any]) -> str:
    """Hash of a design's inputs, options and the code and libraries that compute it."""
    h = hashlib.sha256(kind.encode())
    for name, arr in sorted(_inputs(arrays).items()):
        h.update(f"; {name} {arr.shape}".encode())
        h.update(arr.tobytes())
    h.update(_canonical(options).encode())
    h.update(_fingerprint().encode())
    return h.hexdigest()[:32]


def _path(kind: str, key: str) -> Path:
    return cache_dir() / f"{kind}_{key}.npz"


def load(
    kind: str, arrays: dict[str, np.ndarray], options: dict[str, Any]
) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The stored ``(arrays, scalars)`` of this design, or ``None`` (missing or unusable file).

    A file counts only if its key, kind, options and input arrays (bit for bit) match. The
    result is not checked here: the caller re-checks it as it would a fresh solution.
    """
    inputs = _inputs(arrays)
    canonical = _canonical(options)
    key = design_key(kind, inputs, options)
    try:
        meta, stored = entries.read_entry(_path(kind, key))
    except entries.EntryError:
        return None
    if not (
        meta.get("format") == FORMAT
        and meta.get("kind") == kind
        and meta.get("key") == key
        and meta.get("options") == canonical
        and isinstance(meta.get("scalars"), dict)
        and isinstance(meta.get("outputs"), list)
    ):
        return None
    for name, arr in inputs.items():
        have = stored.get(f"in_{name}")
        if have is None or have.dtype != np.float64 or have.shape != arr.shape:
            return None
        if have.tobytes() != arr.tobytes():
            return None
    out = {}
    for name in meta["outputs"]:
        value = stored.get(f"out_{name}")
        if value is None or value.dtype != np.float64:
            return None
        out[name] = value
    return out, meta["scalars"]


def store(
    kind: str,
    arrays: dict[str, np.ndarray],
    options: dict[str, Any],
    outputs: dict[str, np.ndarray],
    scalars: dict[str, Any],
) -> Path | None:
    """Write a certified design (float64 arrays ``outputs``, JSON ``scalars``); its path.

    Returns ``None`` if the folder is not writable (the cache is only a shortcut).
    """
    inputs = _inputs(arrays)
    key = design_key(kind, inputs, options)
    meta = {
        "format": FORMAT,
        "kind": kind,
        "key": key,
        "options": _canonical(options),
        "outputs": sorted(outputs),
        "scalars": scalars,
    }
    content = {f"in_{k}": v for k, v in inputs.items()}
    content.update({f"out_{k}": np.asarray(v, dtype=np.float64) for k, v in outputs.items()})
    return entries.write_entry(_path(kind, key), meta, content)
