"""Workers die with their parent: a study killed with SIGKILL leaves no worker running (within
5 s) and no half-written file."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tsfault.app.parallel import parallel_map
from tsfault.app.study_store import STORE

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _alive(pid: int) -> bool:
    """Running (a zombie waiting to be reaped is dead)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _wait_dead(pids, timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [p for p in pids if _alive(p)]
        if not alive:
            return []
        time.sleep(0.05)
    return [p for p in pids if _alive(p)]


def test_montecarlo_workers_die_with_a_killed_parent(tmp_path):
    out = tmp_path / "mc"
    cmd = [sys.executable, "-m", "tsfault", "montecarlo", "ex1-constant-s2-noise"]
    cmd += ["--runs", "200", "--jobs", "2", "--out", str(out)]
    env = {**os.environ, "TSFAULT_PROGRESS": "every"}  # a line per run, to follow
    with subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    ) as proc:
        try:
            for line in proc.stderr:  # one line per finished run: wait until the workers run
                if line.startswith("montecarlo: 5/200"):
                    break
            else:
                pytest.fail(f"montecarlo ended early with status {proc.wait()}")
            assert proc.poll() is None
            workers = _children(proc.pid)
            assert len(workers) >= 2  # the pool's processes (and its resource helpers)
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            t0 = time.monotonic()
            assert _wait_dead(workers, 5.0) == [], "workers outlived their parent by 5 s"
            print(f"workers gone {time.monotonic() - t0:.2f} s after the parent")
        finally:
            if proc.poll() is None:
                proc.kill()
    # nothing half-written: no table, no manifest, no temporary file; the store of the
    # finished runs is consistent (SQLite rolls an interrupted transaction back) and complete
    names = {p.name for p in out.iterdir()} if out.exists() else set()
    assert names <= {STORE, f"{STORE}-journal"}
    if names:
        with sqlite3.connect(out / STORE) as db:
            rows = db.execute("SELECT idx, metrics FROM runs").fetchall()
        assert all(json.loads(m)["case"] == "ex1-constant-s2-noise" for _i, m in rows)
        assert len(rows) >= 5  # the parent had counted 5 finished runs


def test_the_watchdog_alone_ends_an_orphan(tmp_path):
    """Without the kernel's death signal: the watchdog thread sees the new parent."""
    code = textwrap.dedent(
        """
        import os, threading, time
        import tsfault.app.parallel as parallel
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            threading.Thread(target=parallel._watch, args=(parent,), daemon=True).start()
            time.sleep(60)
            os._exit(0)
        print(pid, flush=True)
        time.sleep(60)
        """
    )
    with subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True) as proc:
        child = int(proc.stdout.readline())
        assert _alive(child)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _wait_dead([child], 5.0) == []


def test_parallel_map_order_and_progress_reach_n_of_n():
    seen = []

    def progress(items):
        for i in items:
            seen.append(i)
            yield i
        seen.append("closed")

    items = list(range(9))
    assert parallel_map(lambda x: x * 3, items, jobs=2, chunk=2, progress=progress) == [
        3 * x for x in items
    ]
    assert seen == [*range(9), "closed"]  # every item counted, and the bar closed


def _pid_of(item):
    return item, os.getpid()


def test_first_here_false_runs_every_item_in_the_workers():
    here = os.getpid()
    first = parallel_map(_pid_of, range(5), jobs=2)
    assert first[0] == (0, here) and all(pid != here for _i, pid in first[1:])
    at_once = parallel_map(_pid_of, range(5), jobs=2, first_here=False)
    assert [i for i, _pid in at_once] == list(range(5))
    assert all(pid != here for _i, pid in at_once)  # each worker compiles its own kernels
    alone = parallel_map(_pid_of, range(3), jobs=1, first_here=False)
    assert alone == [(i, here) for i in range(3)]


def _summary(path):
    rows = json.loads(path.read_text())
    for row in rows:
        row.pop("wall_time_s")
        row.pop("compile_time_s", None)
    return rows


def test_reproduce_killed_midway_leaves_whole_files_and_resumes(tmp_path):
    from tsfault.cli import main
    from tsfault.errors import RunFolderError
    from tsfault.io.run_folder import MANIFEST, read_manifest

    out, whole = tmp_path / "rep", tmp_path / "whole"
    cases = ["ex1-luenberger", "ex1-constant-s1", "ex1-constant-s2"]
    args = [arg for c in cases for arg in ("--case", c)]
    cmd = [sys.executable, "-m", "tsfault", "reproduce", "--jobs", "2", "--out", str(out), *args]
    env = {**os.environ, "TSFAULT_PROGRESS": "every"}  # a line per case, to follow
    with subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    ) as proc:
        try:
            for line in proc.stderr:
                if line.startswith("reproduce: 1/3"):
                    break
            else:
                pytest.fail(f"reproduce ended early with status {proc.wait()}")
            deadline = time.monotonic() + 10  # the pool forks after the first case
            while len(workers := _children(proc.pid)) < 2 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert len(workers) >= 2 and proc.poll() is None  # the later cases in the pool
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            assert _wait_dead(workers, 5.0) == [], "workers outlived their parent by 5 s"
        finally:
            if proc.poll() is None:
                proc.kill()
    time.sleep(0.5)  # a surviving worker would go on writing here
    with pytest.raises(RunFolderError, match="did not finish"):
        read_manifest(out)  # the study as a whole did not finish
    assert not (out / "summary.json").exists() and not (out / "report.html").exists()
    finished = []
    for folder in sorted(p for p in out.iterdir() if p.is_dir()):
        try:
            manifest = read_manifest(folder)  # every listed file whole, sizes as recorded
        except RunFolderError as exc:
            assert "did not finish" in str(exc) or f"no {MANIFEST}" in str(exc)
            continue
        finished.append(folder)
        named = {p.name for p in folder.iterdir() if not p.name.endswith(".tmp")}
        assert named == {MANIFEST, *manifest["files"]}
    assert finished
    kept = {f: f.joinpath("trajectory.csv").stat().st_mtime_ns for f in finished}
    assert main(["reproduce", "--jobs", "2", "--out", str(out), "--resume", *args]) == 0
    assert all(f.joinpath("trajectory.csv").stat().st_mtime_ns == t for f, t in kept.items())
    assert main(["reproduce", "--jobs", "1", "--out", str(whole), *args]) == 0
    assert _summary(out / "summary.json") == _summary(whole / "summary.json")
    read_manifest(out)  # finished now


def test_a_worker_reuses_freed_arrays_instead_of_faulting_fresh_pages():
    code = textwrap.dedent(
        """
        import resource, sys
        import numpy as np
        from tsfault.app.parallel import reuse_freed_memory
        if sys.argv[1] == "reuse":
            assert reuse_freed_memory()
        def run():  # a run's records and their copies (20 MB), allocated and freed
            return [np.full((100_001, k), np.nan) for k in (5, 4, 2, 2, 1, 1, 1, 1, 4)]
        run()
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(20):
            run()
        print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
        """
    )
    faults = {
        how: int(subprocess.run([sys.executable, "-c", code, how], capture_output=True,
                                text=True, check=True).stdout)
        for how in ("reuse", "default")
    }  # fmt: skip
    assert faults["default"] > 20 * 2000  # most of the 20 MB in fresh pages each time
    assert faults["reuse"] < 100


def test_a_stored_map_hands_over_whole_tasks_and_keeps_nothing():
    seen: list[tuple[tuple[int, ...], list]] = []
    items = list(range(11))

    def store(idx, vals):
        seen.append((tuple(idx), list(vals)))

    out = parallel_map(
        lambda x: x * x, items, jobs=2, chunk=3, done={4, 5}, keep=False, on_result=store
    )
    assert out is None
    got = {i: v for idx, vals in seen for i, v in zip(idx, vals, strict=True)}
    assert got == {i: i * i for i in items if i not in (4, 5)}  # each once, none of the done
    assert sum(len(idx) for idx, _v in seen) == 9 and all(len(idx) <= 3 for idx, _v in seen)
