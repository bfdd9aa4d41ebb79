"""Resumable studies: finished runs are stored as they finish; --resume after a SIGKILL gives
the same table as an uninterrupted study."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys

import pytest

from tsfault.cli import main
from tsfault.errors import UsageError
from tsfault.study_store import STORE, StudyStore, setup_hash

MC = ["montecarlo", "ex1-constant-s2-noise", "--runs", "16", "--x0-spread", "0.05", "--seed", "5"]


def _table(path):
    """The study's table without the machine's timings."""
    data = json.loads(path.read_text())
    for row in data["runs"]:
        row.pop("wall_time_s")
    return data


def test_resume_after_sigkill_gives_the_uninterrupted_table(tmp_path, capsys):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main([*MC, "--jobs", "1", "--out", str(whole)]) in (0, 3)
    cmd = [sys.executable, "-m", "tsfault", *MC, "--jobs", "2", "--out", str(killed)]
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as p:
        try:
            for line in p.stderr:
                if line.startswith("montecarlo: 6/16"):
                    break
            else:
                pytest.fail(f"montecarlo ended early with status {p.wait()}")
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
        finally:
            if p.poll() is None:
                p.kill()
    assert not (killed / "montecarlo.json").exists()
    with sqlite3.connect(killed / STORE) as db:
        stored = db.execute("SELECT idx, seed, params, setup_hash FROM runs").fetchall()
    assert 6 <= len(stored) < 16
    assert len({h for *_r, h in stored}) == 1 and all(json.loads(p) for _i, _s, p, _h in stored)
    capsys.readouterr()
    assert main([*MC, "--jobs", "2", "--out", str(killed), "--resume"]) in (0, 3)
    ticks = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("montecarlo:")]
    assert ticks[-1] == "montecarlo: 16/16 runs"
    assert _table(killed / "montecarlo.json") == _table(whole / "montecarlo.json")
    with sqlite3.connect(killed / STORE) as db:
        assert db.execute("SELECT count(*) FROM runs").fetchone()[0] == 16


def test_the_store_refuses_another_study_and_starts_afresh_without_resume(tmp_path):
    setup = {"command": "montecarlo", "runs": 3}
    with StudyStore(tmp_path, setup, resume=False) as store:
        store.put([2, 0], [{"seed": 3}, {"seed": 1, "fault_rmse": [0.1 + 0.2], "x": float("nan")}])
    with StudyStore(tmp_path, setup, resume=True) as store:
        assert store.done() == {0, 2} and len(store) == 2
        row = store[0]
        assert [r["seed"] for r in store] == [1, 3]  # in the study's order
        with pytest.raises(IndexError, match="run 1 is not"):
            store[1]
    assert row["fault_rmse"] == [0.1 + 0.2] and row["x"] != row["x"]  # exact; NaN kept
    with pytest.raises(UsageError, match="holds another study"):
        StudyStore(tmp_path, {**setup, "runs": 4}, resume=True)
    with StudyStore(tmp_path, setup, resume=False) as store:
        assert store.done() == set() and list(store) == []
    assert setup_hash(setup) == setup_hash(dict(reversed(setup.items())))
