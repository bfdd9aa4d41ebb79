"""Map a function over items in forked worker processes that die with their parent.

A study (Monte Carlo, sweep, bench, reproduce) maps one function over its runs.
:func:`parallel_map` forks the workers after the first item ran in this process, so the
compiled kernel is loaded once and inherited; the function and the items reach the workers by
the fork (they are never pickled and may hold compiled kernels), only results travel back.
:func:`parallel_tasks` yields each task's results as it finishes (a study stores them and
keeps none in memory); on a Dask :class:`Backend` the tasks run on a cluster instead
(:mod:`tsfault.app.dask_backend`).

A worker must not outlive its parent: a parent killed with SIGKILL cannot tell its pool to
stop, and the workers would wait for tasks forever, or go on writing files. Each worker
therefore (1) asks the Linux kernel to send it SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), which also stops a worker busy in compiled code, and (2) runs a
watchdog thread that exits the worker within :data:`WATCH_INTERVAL` seconds of the parent's
death (it sees the parent's pid change), on systems without ``prctl``.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from tsfault.errors import InvalidValueError, UsageError

#: Seconds between two looks of a worker's watchdog at its parent.
WATCH_INTERVAL = 0.25

_PR_SET_PDEATHSIG = 1

#: glibc ``mallopt`` parameters (malloc.h) and the values a study's worker sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Arrays up to this size come from the heap, not from a fresh ``mmap`` (glibc's largest).
MMAP_THRESHOLD = 32 * 2**20
#: Free memory at the heap's top is kept up to this size instead of being returned at once.
TRIM_THRESHOLD = 512 * 2**20


def parallel_map(
    fn: Callable,
    items: Sequence,
    *,
    jobs: int = 1,
    progress: Callable[[Iterable], Iterable] | None = None,
    chunk: int = 1,
    done: Mapping[int, Any] | None = None,
    on_result: Callable[[Sequence[int], Sequence], None] | None = None,
    keep: bool = True,
    backend: Backend | None = None,
    first_here: bool = True,
) -> list | None:
    """``[fn(item) for item in items]``, in order, with ``jobs`` forked worker processes.

    The first item to compute runs in this process (see the module docstring); where ``fork`` is
    unavailable everything runs here. ``first_here = False``: the workers fork at once and run
    every item (items that need different kernels, as the cases of ``reproduce``: each worker
    compiles the kernels of its own items, in parallel). Each task is ``chunk`` consecutive
    items (many short runs per task instead of one message per run). ``done`` (index -> result,
    or only the indices with ``keep = False``): results known already (a resumed study), not
    computed again. ``on_result(indices, results)`` is called in this process as each task's
    results arrive (to store them, one transaction per task). ``keep = False``: the results are
    not kept (a stored study reads them back from its store; memory stays flat) and ``None`` is
    returned. ``progress`` wraps an iterable (a progress bar): it is advanced once per finished
    item (the ``done`` ones first) and exhausted at the end, so a bar reaches N/N and closes.
    ``backend``: where the tasks run (:class:`Backend`; default the forked workers of this
    machine).
    """
    items = list(items)
    done = done if done is not None else {}
    results: list | None = [None] * len(items) if keep else None
    if keep:
        for i in done:
            results[i] = done[i]
    ticks = iter(progress(range(len(items)))) if progress else iter(())
    for _ in done:
        next(ticks, None)
    tasks = parallel_tasks(
        fn, items, jobs=jobs, chunk=chunk, skip=done, backend=backend, first_here=first_here
    )
    for indices, values in tasks:
        if results is not None:
            for i, value in zip(indices, values, strict=True):
                results[i] = value
        if on_result is not None:
            on_result(indices, values)
        for _ in indices:
            next(ticks, None)
    for _ in ticks:  # the last step of a bar: it counts the final item and closes
        pass
    return results


def parallel_tasks(
    fn: Callable,
    items: Sequence,
    *,
    jobs: int = 1,
    chunk: int = 1,
    skip: Iterable[int] = (),
    backend: Backend | None = None,
    first_here: bool = True,
) -> Iterator[tuple[tuple[int, ...], list]]:
    """``(indices, [fn(items[i]) for i in indices])`` for each finished task, in the order the
    tasks finish; the items whose index is in ``skip`` are not computed. See
    :func:`parallel_map` for ``jobs``, ``chunk``, ``backend`` and ``first_here``; on a Dask
    backend every task runs on the cluster (``fn`` and the items are pickled: see
    :mod:`tsfault.app.dask_backend`)."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InvalidValueError(f"jobs = {jobs!r}; expected an integer >= 1")
    if not (isinstance(chunk, int) and chunk >= 1):
        raise InvalidValueError(f"chunk = {chunk!r}; expected an integer >= 1")
    items = list(items)
    skip = set(skip)
    todo = [i for i in range(len(items)) if i not in skip]
    if not todo:
        return
    if backend is not None and backend.kind != "local":
        from tsfault.app.dask_backend import dask_tasks

        spans = [tuple(todo[k : k + chunk]) for k in range(0, len(todo), chunk)]
        # never more workers than tasks (a local cluster of 1000 processes for 4 runs helps no one)
        workers = min(jobs, len(spans))
        yield from dask_tasks(fn, items, spans, scheduler=backend.scheduler, workers=workers)
        return
    forks = jobs > 1 and "fork" in mp.get_all_start_methods()
    rest = todo
    if first_here or not forks or len(todo) < 2:
        yield (todo[0],), apply(fn, [items[todo[0]]])
        rest = todo[1:]
    if forks and len(rest) > 1:
        spans = [tuple(rest[k : k + chunk]) for k in range(0, len(rest), chunk)]
        with ProcessPoolExecutor(
            max_workers=min(jobs, len(spans)),
            mp_context=mp.get_context("fork"),
            initializer=_start_worker,
            initargs=(os.getpid(), fn, items),
        ) as pool:
            futures = {pool.submit(_run_span, span): span for span in spans}
            for fut in as_completed(futures):
                yield futures.pop(fut), fut.result()
    else:
        for k in range(0, len(rest), chunk):
            span = tuple(rest[k : k + chunk])
            yield span, apply(fn, [items[i] for i in span])


#: The backends of :class:`Backend`.
BACKENDS = ("local", "dask", "dask-local")


@dataclass(frozen=True)
class Backend:
    """Where a study's tasks run: ``"local"``, forked worker processes of this machine;
    ``"dask-local"``, a Dask ``LocalCluster`` of ``jobs`` worker processes started for the
    study; ``"dask"``, the Dask cluster whose scheduler is at ``scheduler``
    (``tcp://host:8786``). The results are the same on every backend."""

    kind: str = "local"
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise UsageError(f"backend {self.kind!r}; expected one of {', '.join(BACKENDS)}")
        if self.kind == "dask" and not self.scheduler:
            raise UsageError(
                "--backend dask needs --scheduler ADDRESS (the Dask scheduler, e.g. "
                "tcp://host:8786); --backend dask-local starts a cluster on this machine"
            )
        if self.kind != "dask" and self.scheduler:
            raise UsageError(
                f"--scheduler is for --backend dask (the backend is {self.kind}); give "
                "--backend dask --scheduler ADDRESS"
            )


#: In a worker: the ``(fn, items)`` of its pool, set once by the pool's initializer.
_TASK: tuple[Callable, list] | None = None


def _start_worker(parent: int, fn: Callable, items: list) -> None:
    global _TASK
    _TASK = (fn, items)
    die_with_parent(parent)
    reuse_freed_memory()


def reuse_freed_memory() -> bool:
    """Make this process's ``malloc`` (glibc) reuse freed arrays instead of returning them to
    the system and faulting fresh pages in for the next run's: a run of 1e5 steps allocates
    about 20 MB of records, which glibc would otherwise ``mmap`` and ``munmap`` each time
    (about 2500 page faults and 4-5 ms of system time per run of Example 1). The process
    keeps the memory of its largest run (its peak memory is unchanged); the numbers do not
    change. Returns whether the settings took effect (False off glibc)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
        return bool(ok and libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError, TypeError):
        return False


def _run_span(span: Sequence[int]) -> list:
    fn, items = _TASK
    return apply(fn, [items[i] for i in span])


def apply(fn: Callable, items: Sequence) -> list:
    """``[fn(item) for item in items]``; a ``fn`` with a ``map_span`` method (e.g. Monte Carlo
    runs that go through the kernel together, :mod:`tsfault.sim.lanes`) gets the task's items
    at once."""
    span_fn = getattr(fn, "map_span", None)
    return span_fn(list(items)) if span_fn is not None else [fn(item) for item in items]


def die_with_parent(parent: int) -> None:
    """Make this process end when process ``parent`` (its parent) ends: SIGKILL from the
    kernel where ``prctl`` exists, and a watchdog thread everywhere."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError, TypeError):
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="tsfault-watchdog", daemon=True).start()


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_INTERVAL)
    os._exit(1)
