"""Generated kernels on disk: one Python module per source, compiled by numba and cached.

The module's file name is a hash of its source and of the compiled helpers it imports (their
files' contents and numba's version), so a setup whose structure was seen before, in this
process or an earlier one, loads numba's cached machine code and compiles nothing. Run-time
values (gains, τ, x0, noise, fault amplitudes, plant parameters) are not in the source.

The folder is ``$TSFAULT_CACHE_DIR``, else ``$XDG_CACHE_HOME/tsfault/kernels``, else
``~/.cache/tsfault/kernels``. Files appear whole (temporary name, then rename). A function's
first call compiles it under a lock file of its kernel (:func:`compile_once`): processes that
need one kernel at the same time compile it once, different kernels compile in parallel.

Every entry is checked before it is used. A module file whose text is not the source its name
stands for (edited, truncated, emptied, overwritten) is written again; machine code numba
cached for it (``__pycache__/k_<key>.*``) that cannot be loaded (unreadable index, damaged
bitcode, an empty file) is removed and compiled again on the first call. Either way a one-line
:class:`KernelCacheWarning` names the file, and the run goes on with correct code: a damaged
cache never crashes a run and never runs code other than the setup's own.

A kernel module's dispatchers load numba's cached code the short way
(:func:`tsfault.cache.numba_load.light_loading`; its :func:`~tsfault.cache.numba_load.stats`
count them).
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import threading
import warnings
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: no lock, a kernel needed by two processes compiles twice
    fcntl = None  # type: ignore[assignment]
from types import ModuleType
from typing import cast

import numba

from tsfault.cache import numba_load, store
from tsfault.files import atomic_write

_LOADED: dict[str, ModuleType] = {}
_LOCK = threading.Lock()


def cache_dir() -> Path:
    """The folder of the kernels (:func:`tsfault.cache.store.folder`)."""
    return store.folder("kernels")


def _fingerprint(modules: list[str]) -> str:
    """Hash of the helper modules' source files (numba does not track them) and numba."""
    h = hashlib.sha256(numba.__version__.encode())
    for name in sorted(set(modules)):
        file = getattr(sys.modules.get(name), "__file__", None)
        h.update(name.encode())
        if file:
            h.update(Path(file).read_bytes())
    return h.hexdigest()


def source_key(source: str, modules: list[str]) -> str:
    h = hashlib.sha256(source.encode())
    h.update(_fingerprint(modules).encode())
    return h.hexdigest()[:20]


class KernelCacheWarning(UserWarning):
    """A cached kernel file was damaged or changed; it was rebuilt (the message names it)."""


def _numba_files(folder: Path, key: str) -> list[Path]:
    return sorted((folder / "__pycache__").glob(f"k_{key}.*"))


def _purge_numba_files(folder: Path, key: str) -> list[Path]:
    removed = []
    for path in _numba_files(folder, key):
        try:
            path.unlink()
            removed.append(path)
        except FileNotFoundError:  # another process removed it first
            pass
    return removed


def _ensure_source(path: Path, source: str, key: str) -> None:
    """Write ``path`` unless it holds exactly ``source``; a file that differs is rebuilt, with
    numba's machine code of it, and a warning."""
    want = source.encode("utf-8")
    try:
        have = path.read_bytes()
    except FileNotFoundError:
        atomic_write(path, [source], encoding="utf-8")
        return
    if have == want:
        return
    atomic_write(path, [source], encoding="utf-8")
    _purge_numba_files(path.parent, key)
    warnings.warn(
        f"kernel cache: {path} was not the source its name stands for (changed, truncated or "
        "damaged); it was written again and is compiled anew",
        KernelCacheWarning,
        stacklevel=4,
    )


def _import(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None  # a .py path always has a loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    numba_load.light_loading(mod)
    return mod


class _Guarded:
    """A kernel module whose compiled functions, on their first call, survive damaged numba
    cache files: the failing call removes them, imports the module afresh (so numba compiles
    it again) and is repeated once. After a function's first successful call its attribute is
    the plain compiled function (no cost per call)."""

    def __init__(self, module: ModuleType, path: Path, key: str) -> None:
        self._module = module
        self._path = path
        self._key = key
        self._retried = False

    def __getattr__(self, name: str):
        value = getattr(self._module, name)
        if not callable(value) or name.startswith("__"):
            return value

        raw = None

        def first_call(*args, **kwargs):
            nonlocal raw
            if raw is not None:  # a caller kept this function (functools.partial): no check
                return raw(*args, **kwargs)
            try:
                compile_once(self._path.parent, self._key, getattr(self._module, name), args)
                out = getattr(self._module, name)(*args, **kwargs)
            except Exception as exc:
                if self._retried or not _numba_files(self._path.parent, self._key):
                    raise
                self._rebuild(exc)
                out = getattr(self._module, name)(*args, **kwargs)
            raw = getattr(self._module, name)
            self.__dict__[name] = raw
            return out

        return first_call

    def _rebuild(self, exc: Exception) -> None:
        self._retried = True
        removed = _purge_numba_files(self._path.parent, self._key)
        warnings.warn(
            f"kernel cache: numba's cached code of {self._path.name} could not be loaded "
            f"({type(exc).__name__}: {str(exc)[:120]}); removed "
            f"{', '.join(p.name for p in removed) or 'nothing'} and compiled anew",
            KernelCacheWarning,
            stacklevel=4,
        )
        module = _import(self._path, f"tsfault_kernels.k_{self._key}_rebuilt")
        path, key = self._path, self._key
        self.__dict__.clear()  # the functions already handed out by the old module
        self.__dict__.update(_module=module, _path=path, _key=key, _retried=True)


def compile_once(folder: Path, key: str, fn, args: tuple) -> None:
    """Compile (or load) ``fn``'s machine code for ``args`` holding a lock file of the kernel
    and function in the cache folder: processes that need the same kernel at once (the
    workers of a study, of ``reproduce``, of the tests) compile it once; the others wait and
    load it from the cache. Different kernels compile in parallel."""
    if not hasattr(fn, "typeof_pyval") or fcntl is None:  # not a numba dispatcher
        return
    types = tuple(fn.typeof_pyval(a) for a in args)
    if types in fn.overloads:
        return
    lock = folder / f"k_{key}.{fn.__name__}.lock"
    try:
        handle = open(lock, "a+b")  # held across the compile
    except OSError:  # a read-only cache folder: compile without the lock
        fn.compile(types)
        return
    with handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            fn.compile(types)
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def load(source: str, modules: list[str]) -> ModuleType:
    """The module of ``source`` (written to the cache folder once, checked, imported once per
    process)."""
    key = source_key(source, modules)
    with _LOCK:
        mod = _LOADED.get(key)
        if mod is not None:
            return mod
        path = cache_dir() / f"k_{key}.py"
        _ensure_source(path, source, key)
        mod = cast(ModuleType, _Guarded(_import(path, f"tsfault_kernels.k_{key}"), path, key))
        _LOADED[key] = mod
        return mod
