"""Loading numba's cached machine code without numba's start-up cost, and counting compiles.

Numba's ``Cache.load_overload`` first *refreshes* the target context: it imports and installs
every lowering and typing registry (numpy's array implementations, random, typed containers,
...), about 1 s of CPU in a new process, although linking cached machine code needs none of
them, only numba's runtime (NRT). :func:`light_loading` makes the dispatchers of a module load
their cached overloads after initialising the runtime alone; a cache miss compiles exactly as
before (numba's compiler refreshes the context itself before it compiles). Measured with a
one-array kernel under load 4: the first call of a cached function in a new process took
1.15 s with numba's loading, 0.23 s with this one (``tests/test_kernel_cache.py`` checks that
the numbers are the same bits). ``TSFAULT_NUMBA_LIGHT_LOAD=0`` restores numba's own loading
(``benchmarks/bench_core.py`` measures both).

:func:`stats` counts the generated kernels this process compiled (and the seconds numba spent
on them) and the functions it loaded from the cache, for ``tsfault reproduce``'s report.
"""

from __future__ import annotations

import os
import time
from types import ModuleType
from typing import Any

from numba.core import event
from numba.core.dispatcher import Dispatcher

__all__ = ["light_loading", "stats"]


def _light_enabled() -> bool:
    value = os.environ.get("TSFAULT_NUMBA_LIGHT_LOAD", "").strip().lower()
    return value not in {"0", "off", "no", "false"}


def light_loading(module: ModuleType) -> None:
    """Let the numba dispatchers of ``module`` (its ``njit(cache=True)`` functions) load their
    cached overloads without refreshing the whole target context (module docstring). Left as
    numba made them if this numba's cache object lacks the methods the short path uses, or
    with ``TSFAULT_NUMBA_LIGHT_LOAD=0``."""
    if not _light_enabled():
        return
    kernel = module.__name__.startswith("tsfault_kernels.")
    for value in vars(module).values():
        cache: Any = getattr(value, "_cache", None)
        if not (
            isinstance(value, Dispatcher)
            and hasattr(cache, "_load_overload")
            and hasattr(cache, "_guard_against_spurious_io_errors")
        ):
            continue

        def load_overload(sig, target_context, cache=cache, kernel=kernel):
            from numba.core.runtime import rtsys

            rtsys.initialize(target_context)  # what running the loaded code needs
            with cache._guard_against_spurious_io_errors():
                out = cache._load_overload(sig, target_context)
            _STATS["loaded"] += kernel and out is not None
            return out

        cache.load_overload = load_overload


_STATS = {"loaded": 0, "compiled": 0, "compile_s": 0.0}


class _CompileTimer(event.Listener):
    """Counts the top-level numba compilations of kernel modules and their duration."""

    def __init__(self) -> None:
        self._depth = 0
        self._t0 = 0.0

    def on_start(self, ev) -> None:
        if self._depth == 0 and _is_kernel(ev.data):
            self._t0 = time.perf_counter()
            self._depth = 1
        elif self._depth:
            self._depth += 1

    def on_end(self, ev) -> None:
        if not self._depth:
            return
        self._depth -= 1
        if self._depth == 0:
            _STATS["compiled"] += 1
            _STATS["compile_s"] += time.perf_counter() - self._t0


def _is_kernel(data) -> bool:
    func = getattr((data or {}).get("dispatcher"), "py_func", None)
    return str(getattr(func, "__module__", "")).startswith("tsfault_kernels.")


event.register("numba:compile", _CompileTimer())


def stats() -> dict[str, float]:
    """``{"compiled", "compile_s", "loaded"}``: the generated kernels this process compiled
    (top-level numba compilations of ``tsfault_kernels.*`` functions), the seconds numba spent
    on them, and the kernel functions it loaded from the cache."""
    return dict(_STATS)
