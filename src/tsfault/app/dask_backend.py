"""Run a study's tasks on a Dask distributed cluster (the extra ``tsfault[dask]``).

:func:`dask_tasks` is the Dask counterpart of the forked pool of :mod:`tsfault.app.parallel`: the
same tasks (spans of consecutive items), the same results, yielded as each task finishes.
The function is sent to the cluster once (``Client.scatter``): each worker holds one copy for
all its tasks, so what the function builds lazily on its first call (a study's compiled
kernel, see :class:`tsfault.app.studies.McRun`) is built once per worker, not once per task. The
results depend only on the items (a run's seed, offset and parameters), never on which worker
ran them, so a study gives the same table on any backend.

``scheduler = None`` starts a :class:`dask.distributed.LocalCluster` of ``workers`` processes
(one thread each) for the study and closes it at the end (``--backend dask-local``); an
address (``tcp://host:8786``) connects to a running cluster, whose workers need the same
tsfault (and numpy, numba) installed (``--backend dask --scheduler ADDRESS``; see the
documentation's "Studies on a cluster").
"""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import struct
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from tsfault.errors import MissingDependencyError, UsageError

#: What ``pip install`` needs for this backend.
EXTRA = "tsfault[dask]"


def require():
    """``dask.distributed``, or MissingDependencyError naming the extra to install."""
    try:
        import dask.distributed as dd
    except ImportError as exc:
        raise MissingDependencyError(
            f"the dask backend needs dask.distributed ({exc.name or exc} is not installed): "
            f"pip install '{EXTRA}'"
        ) from None
    return dd


#: How long a scheduler has to answer a new connection (s).
PROBE_SECONDS = 10.0


def _probe(scheduler: str, seconds: float | None = None) -> None:
    """UsageError unless a Dask scheduler answers at ``scheduler`` within ``seconds``.

    A Dask server writes its handshake as soon as it accepts a connection; the first 8 bytes
    are the length of that message. Dask's own client waits for it without a bound (a port
    that accepts and never speaks hangs it) and allocates whatever length a stranger's bytes
    spell (gigabytes), so the first 8 bytes are read here, with a timeout, before it connects.
    """
    seconds = PROBE_SECONDS if seconds is None else seconds
    scheme, sep, rest = scheduler.partition("://")
    if not sep:
        scheme, rest = "tcp", scheduler
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(
            f"--scheduler {scheduler}: expected a Dask scheduler's address, tcp://HOST:PORT "
            "(e.g. tcp://127.0.0.1:8786)"
        )
    where = f"--scheduler {scheduler}"
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=seconds) as sock:
            sock.settimeout(seconds)
            head = b""
            while len(head) < 8:
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    raise UsageError(f"{where}: the server closed the connection without a word")
                head += chunk
    except TimeoutError:
        raise UsageError(
            f"{where}: no answer within {seconds:g} s (the port accepts connections but says "
            "nothing, as a Dask scheduler would); give the address of a running `dask scheduler`"
        ) from None
    except OSError as exc:
        raise UsageError(
            f"{where}: cannot reach the Dask scheduler ({exc.strerror or exc}); start one (dask "
            "scheduler) and its workers (dask worker ADDRESS), or use --backend dask-local"
        ) from None
    (length,) = struct.unpack("<Q", head)
    if not 0 < length < 2**24:  # a handshake is a few hundred bytes
        raise UsageError(
            f"{where}: the server there does not speak Dask's protocol (its first message "
            f"would be {length} bytes long); give the address of a Dask scheduler"
        )


@contextlib.contextmanager
def _children_ignore_interrupts() -> Iterator[None]:
    """SIGINT ignored while the local cluster starts its worker processes, which inherit that
    (an ignored signal stays ignored across exec). Ctrl-C in a terminal goes to the whole
    process group; this way only this process acts on it and closes the cluster, instead of
    every worker printing its own KeyboardInterrupt traceback. The price: a Ctrl-C during the
    cluster's start (a few seconds, announced on stderr) is ignored. (Blocking the signal
    instead of ignoring it does not reach the workers: their spawner does not keep the mask.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _quiet_after_interrupt() -> None:
    """Closing a cluster under Ctrl-C makes Dask's scheduler, nanny and event loop log the
    tasks it cancels (tracebacks of ``KeyError``, "Task exception was never retrieved"); the
    study is stopped on purpose, so from now on this process does not show them."""
    for name in ("distributed", "asyncio", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A client of the cluster at ``scheduler``, or of a local cluster of ``workers``
    processes started (and closed) here; UsageError if the scheduler cannot be reached."""
    dd = require()
    if scheduler is None:
        cluster = None
        try:
            print(
                f"tsfault: starting a local Dask cluster of {workers} worker processes (Ctrl-C "
                "stops the study once it is up)",
                file=sys.stderr,
            )
            with _children_ignore_interrupts():
                cluster = dd.LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None,
                    # the workers' own log lines (heartbeats, a nanny killing a slow worker
                    # at close) are not the user's business; a task's error reaches the client
                    silence_logs=logging.CRITICAL,
                )  # fmt: skip
            with dd.Client(cluster) as client:
                yield client
        except KeyboardInterrupt:
            _quiet_after_interrupt()
            raise
        finally:
            if cluster is not None:
                cluster.close()
        return
    _probe(scheduler)
    try:
        client = dd.Client(scheduler, timeout="10s")
    except Exception as exc:
        raise UsageError(
            f"--scheduler {scheduler}: cannot connect to a Dask scheduler there "
            f"({type(exc).__name__}: {exc}); start one (dask scheduler) and its workers "
            "(dask worker ADDRESS), or use --backend dask-local"
        ) from None
    with client:
        yield client


def dask_tasks(
    fn: Callable,
    items: Sequence,
    spans: Sequence[tuple[int, ...]],
    *,
    scheduler: str | None,
    workers: int,
) -> Iterator[tuple[tuple[int, ...], list]]:
    """``(span, [fn(items[i]) for i in span])`` for each span, as the tasks finish on the
    cluster (see the module docstring)."""
    if not spans:
        return
    dd = require()
    with dask_client(scheduler, workers) as client:
        check_versions(client.run(versions))
        remote_fn = client.scatter(fn, broadcast=True, hash=False)
        futures = {
            client.submit(_run_items, remote_fn, [items[i] for i in span], pure=False): span
            for span in spans
        }
        for fut in dd.as_completed(futures):
            yield futures.pop(fut), fut.result()


#: The packages whose versions a worker must share with this process (the numbers depend on
#: them: the generated kernels, numpy's random streams, numba's compiled code).
SHARED = ("tsfault", "numpy", "numba")


def versions() -> dict[str, str]:
    """The versions of :data:`SHARED` in this process."""
    import importlib.metadata as md

    return {name: md.version(name) for name in SHARED}


def check_versions(found: dict[str, dict[str, str]]) -> None:
    """UsageError if a worker (``found``: worker address -> :func:`versions`) has another
    version of a package of :data:`SHARED` than this process, or none connected."""
    if not found:
        raise UsageError("the Dask cluster has no worker: start one (dask worker ADDRESS)")
    here = versions()
    for worker, theirs in sorted(found.items()):
        diff = [f"{k} {theirs.get(k)} (here {v})" for k, v in here.items() if theirs.get(k) != v]
        if diff:
            raise UsageError(
                f"Dask worker {worker} has {', '.join(diff)}: install the same versions on "
                "every worker (pip install tsfault==VERSION on each), so that the study "
                "gives the same numbers as here"
            )


def _run_items(fn: Callable, items: list) -> list:
    from tsfault.app.parallel import apply, reuse_freed_memory

    reuse_freed_memory()  # as a forked worker does (cheap: two mallopt calls)
    return apply(fn, items)
