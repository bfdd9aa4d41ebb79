"""Where tsfault keeps what it derived once, and how an entry is written and read.

Three kinds of entries share one root folder:

* ``kernels`` — generated time loops and numba's machine code (:mod:`tsfault.sim.kernel_cache`);
* ``designs`` — certified observer gains (:mod:`tsfault.design.cache`);
* ``runs`` — a command's prepared run: everything derived from a case or a TOML file before the
  time loop starts (:mod:`tsfault.app.run_cache`).

The root is ``$TSFAULT_CACHE_DIR`` if set (the kernels then live in the root itself, designs and
runs in sub-folders), else ``$XDG_CACHE_HOME/tsfault``, else ``~/.cache/tsfault`` (each kind
in its sub-folder). ``TSFAULT_<KIND>_CACHE=0`` (``off``, ``no``, ``false``) turns the design or
run cache off.

An entry is one ``.npz`` file (loaded without pickle): a JSON record ``meta`` and named float
or integer arrays, written whole (temporary name, then :func:`os.replace`). Reading an entry
that is missing, truncated or not an entry raises :class:`EntryError`; the caller rebuilds it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from tsfault.files import atomic_path

__all__ = [
    "KINDS",
    "EntryError",
    "clear",
    "code_fingerprint",
    "enabled",
    "folder",
    "info",
    "read_entry",
    "root",
    "version",
    "write_entry",
]

#: The kinds of entries, each in its folder (:func:`folder`).
KINDS = ("kernels", "designs", "runs")


class EntryError(Exception):
    """A cache entry that cannot be used (missing, damaged, or of another layout)."""


def root() -> Path:
    """The cache's root folder (module docstring)."""
    env = os.environ.get("TSFAULT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tsfault"


def folder(kind: str) -> Path:
    """The folder of entries of ``kind`` (one of :data:`KINDS`)."""
    if kind not in KINDS:
        raise ValueError(f"cache kind {kind!r}; expected one of {KINDS}")
    if kind == "kernels" and os.environ.get("TSFAULT_CACHE_DIR"):
        return root()
    return root() / kind


def enabled(kind: str) -> bool:
    """False if ``TSFAULT_<KIND>_CACHE`` (``kind`` singular: ``DESIGN``, ``RUN``) is ``0``,
    ``off``, ``no`` or ``false``."""
    value = os.environ.get(f"TSFAULT_{kind.upper()}_CACHE", "").strip().lower()
    return value not in {"0", "off", "no", "false"}


def version(dists: str | tuple[str, ...]) -> str:
    """``"name version"`` of the first of ``dists`` that is installed, else ``"absent"``."""
    from importlib import metadata

    for dist in (dists,) if isinstance(dists, str) else dists:
        try:
            return f"{dist} {metadata.version(dist)}"
        except metadata.PackageNotFoundError:
            continue
    return "absent"


#: Distributions whose versions key every derived entry (cvxpy is installed as ``cvxpy`` or,
#: without its bundled solvers, ``cvxpy-base``).
LIBRARIES = ("numpy", "scipy", "sympy", "numba", ("cvxpy", "cvxpy-base"), "clarabel")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of tsfault's source (every ``.py`` file of the package, by content), its version,
    the versions of :data:`LIBRARIES`, Python and the platform: an entry derived by other code
    never matches."""
    import platform

    import tsfault

    package = Path(tsfault.__file__).resolve().parent
    h = hashlib.sha256(f"tsfault {tsfault.__version__}; python {sys.version}".encode())
    h.update(f"; {sys.platform} {platform.machine()}".encode())
    for dist in LIBRARIES:
        h.update(f"; {version(dist)}".encode())
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def write_entry(path: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path | None:
    """Write ``meta`` (JSON, floats exact) and ``arrays`` to ``path``, whole; the path, or
    ``None`` if the folder is not writable (a cache is only a shortcut)."""
    if "meta" in arrays:
        raise ValueError("an entry's array may not be named 'meta'")
    content = {k: np.asarray(v) for k, v in arrays.items()}
    content["meta"] = np.array(json.dumps(meta, allow_nan=False))  # key order kept
    try:
        with atomic_path(path) as tmp, open(tmp, "xb") as fh:
            np.savez(fh, **content)  # type: ignore[arg-type]  # numpy's stub: **kwds as bool
    except OSError:
        return None
    return path


def read_entry(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(meta, arrays)`` of the entry at ``path`` (EntryError if it cannot be used)."""
    try:
        with path.open("rb") as fh, np.load(fh, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"][()]))
            arrays = {k: np.array(z[k]) for k in z.files if k != "meta"}
    except FileNotFoundError:
        raise EntryError(f"{path}: no such entry") from None
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        raise EntryError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict):
        raise EntryError(f"{path}: not a cache entry")
    return meta, arrays


def _files(kind: str) -> list[Path]:
    where = folder(kind)
    if not where.is_dir():
        return []
    if kind == "kernels":
        found = [*where.glob("k_*.py"), *where.glob("k_*.lock")]
        found += (where / "__pycache__").glob("k_*")
    else:
        found = list(where.glob("*.npz"))
    return sorted(p for p in found if p.is_file())


def info() -> list[dict[str, Any]]:
    """One record per kind: ``kind``, ``folder``, ``files``, ``bytes``, ``enabled``."""
    out = []
    for kind in KINDS:
        files = _files(kind)
        size = 0
        for p in files:
            try:
                size += p.stat().st_size
            except OSError:  # removed meanwhile
                pass
        on = True if kind == "kernels" else enabled(kind[:-1])
        out.append(
            {"kind": kind, "folder": str(folder(kind)), "files": len(files), "bytes": size,
             "enabled": on}
        )  # fmt: skip
    return out


def clear(kinds: tuple[str, ...] = KINDS) -> int:
    """Remove the entries of ``kinds``; the number of files removed. Only tsfault's own files
    are touched (``k_*`` kernels, their numba files and compile locks, ``*.npz`` entries)."""
    removed = 0
    for kind in kinds:
        for path in _files(kind):
            try:
                path.unlink()
                removed += 1
            except FileNotFoundError:
                pass
        if kind == "kernels":  # numba's index of the removed modules
            pyc = folder(kind) / "__pycache__"
            if pyc.is_dir() and not any(pyc.iterdir()):
                shutil.rmtree(pyc, ignore_errors=True)
    return removed
