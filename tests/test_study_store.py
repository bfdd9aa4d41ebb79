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

from tsfault.app.study_store import STORE, StudyStore, setup_hash
from tsfault.cli import main
from tsfault.errors import StoreError, UsageError

MC = ["montecarlo", "ex1-constant-s2-noise", "--runs", "16", "--x0-spread", "0.05", "--seed", "5"]


def _table(path):
    """The study's table without the machine's timings."""
    data = json.loads(path.read_text())
    for row in data["runs"]:
        row.pop("wall_time_s")
        row.pop("compile_time_s", None)
    return data


def test_resume_after_sigkill_gives_the_uninterrupted_table(tmp_path, capsys):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main([*MC, "--jobs", "1", "--out", str(whole)]) in (0, 3)
    cmd = [sys.executable, "-m", "tsfault", *MC, "--jobs", "2", "--out", str(killed)]
    env = {**os.environ, "TSFAULT_PROGRESS": "every"}  # a line per run, to follow
    with subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    ) as p:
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


# -- keyed by content --------------------------------------------------------------------------

TOML_FAULT = """
[[fault]]
input = 0
kind = "step"
amplitude = {amplitude}
t_on = 1.0
"""


def test_an_edited_file_is_another_study_and_the_refusal_names_the_key(tmp_path):
    case = tmp_path / "plant.toml"
    case.write_text(TOML_FAULT.format(amplitude=0.5))
    setup = {"command": "montecarlo", "case": str(case), "runs": 8}
    with StudyStore(tmp_path / "out", setup, resume=False) as store:
        store.put([0], [{"seed": 0, "diverged": False, "fault_rmse": [0.06]}])
    case.write_text(TOML_FAULT.format(amplitude=5))
    with pytest.raises(UsageError, match=r"holds another study \(case\.fault\[0\]\.amplitude: "
                       r"0\.5 → 5\)"):  # fmt: skip
        StudyStore(tmp_path / "out", setup, resume=True)


def test_the_same_file_moved_is_the_same_study(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "elsewhere" / "a.toml"
    a.write_text(TOML_FAULT.format(amplitude=0.5))
    b.parent.mkdir()
    b.write_text(a.read_text())
    with StudyStore(tmp_path, {"command": "bench", "cases": [str(a)]}, resume=False) as store:
        store.put([0], [{"rows": [], "traces": []}])
    with StudyStore(tmp_path, {"command": "bench", "cases": [str(b)]}, resume=True) as store:
        assert store.done() == {0}


def test_a_store_another_program_wrote_is_a_named_error(tmp_path):
    with sqlite3.connect(tmp_path / STORE) as db:
        db.execute("CREATE TABLE runs (id INTEGER, payload BLOB)")
    with pytest.raises(StoreError, match="not a study store of tsfault"):
        StudyStore(tmp_path, {"command": "montecarlo"}, resume=True)
    (tmp_path / STORE).write_bytes(b"not a database at all" * 100)
    with pytest.raises(StoreError, match="not a study store of tsfault"):
        StudyStore(tmp_path, {"command": "montecarlo"}, resume=True)


@pytest.mark.parametrize("text", ['{"seed": 1, "diverged": fal', "{}", "[1, 2]"])
def test_a_damaged_row_is_a_named_error(tmp_path, text):
    setup = {"command": "montecarlo"}
    with StudyStore(tmp_path, setup, resume=False, required=("diverged",)) as store:
        store.put([0], [{"seed": 0, "diverged": False}])
    with sqlite3.connect(tmp_path / STORE) as db:
        db.execute("UPDATE runs SET metrics = ? WHERE idx = 0", (text,))
    with StudyStore(tmp_path, setup, resume=True, required=("diverged",)) as store:
        with pytest.raises(StoreError, match="the stored row of run 0 is damaged"):
            list(store)


def test_montecarlo_resume_after_an_edit_refuses_and_names_the_key(tmp_path, capsys):
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "examples" / "mass_spring_damper_s2.toml"
    case = tmp_path / "msd.toml"
    case.write_text(src.read_text())
    out = tmp_path / "mc"
    args = ["montecarlo", str(case), "--runs", "2", "--out", str(out)]
    assert main(args) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["what"]["setup_hash"]) == 20
    case.write_text(src.read_text().replace("amplitude = -0.5", "amplitude = -5.0"))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert "amplitude: -0.5 → -5.0" in err and "holds another study" in err


def test_bench_resume_after_an_edit_refuses_and_names_the_key(tmp_path, capsys):
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "examples" / "mass_spring_damper_s2.toml"
    case = tmp_path / "msd.toml"
    case.write_text(src.read_text())
    out = tmp_path / "bench"
    args = ["bench", "--case", str(case), "--estimator", "s2", "--t-final", "0.3", "--jobs", "1"]
    assert main([*args, "--out", str(out)]) == 0
    case.write_text(src.read_text().replace("amplitude = -0.5", "amplitude = -5.0"))
    capsys.readouterr()
    assert main([*args, "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "amplitude: -0.5 → -5.0" in err and "holds another study" in err
