"""Map a function over items in forked worker processes that die with their parent.

A study (Monte Carlo, sweep, bench, reproduce) maps one function over its runs.
:func:`parallel_map` forks the workers after the first item ran in this process, so the
compiled kernel is loaded once and inherited; the function and the items reach the workers by
the fork (they are never pickled and may hold compiled kernels), only results travel back.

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
from typing import Any

from tsfault.errors import InvalidValueError

#: Seconds between two looks of a worker's watchdog at its parent.
WATCH_INTERVAL = 0.25

_PR_SET_PDEATHSIG = 1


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
) -> list | None:
    """``[fn(item) for item in items]``, in order, with ``jobs`` forked worker processes.

    The first item to compute runs in this process (see the module docstring); where
    ``fork`` is unavailable everything runs here. Each task is ``chunk`` consecutive items
    (many short runs per task instead of one message per run). ``done`` (index -> result, or
    only the indices with ``keep = False``): results known already (a resumed study), not
    computed again. ``on_result(indices, results)`` is called in this process as each task's
    results arrive (to store them, one transaction per task). ``keep = False``: the results
    are not kept (a stored study reads them back from its store; memory stays flat) and
    ``None`` is returned. ``progress`` wraps an iterable (a progress bar): it is advanced once
    per finished item (the ``done`` ones first) and exhausted at the end, so a bar reaches N/N
    and closes.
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
    for indices, values in parallel_tasks(fn, items, jobs=jobs, chunk=chunk, skip=done):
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
) -> Iterator[tuple[tuple[int, ...], list]]:
    """``(indices, [fn(items[i]) for i in indices])`` for each finished task, in the order the
    tasks finish; the items whose index is in ``skip`` are not computed. See
    :func:`parallel_map` for ``jobs`` and ``chunk``."""
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InvalidValueError(f"jobs = {jobs!r}; expected an integer >= 1")
    if not (isinstance(chunk, int) and chunk >= 1):
        raise InvalidValueError(f"chunk = {chunk!r}; expected an integer >= 1")
    items = list(items)
    skip = set(skip)
    todo = [i for i in range(len(items)) if i not in skip]
    if not todo:
        return
    yield (todo[0],), [fn(items[todo[0]])]
    rest = todo[1:]
    if jobs > 1 and len(rest) > 1 and "fork" in mp.get_all_start_methods():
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
            yield span, [fn(items[i]) for i in span]


#: In a worker: the ``(fn, items)`` of its pool, set once by the pool's initializer.
_TASK: tuple[Callable, list] | None = None


def _start_worker(parent: int, fn: Callable, items: list) -> None:
    global _TASK
    _TASK = (fn, items)
    die_with_parent(parent)


def _run_span(span: Sequence[int]) -> list:
    fn, items = _TASK
    return [fn(items[i]) for i in span]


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
