"""The Dask backend: the same studies on a dask.distributed cluster of 2 worker processes give
the same table as the local backend, bit for bit; a missing extra or a bad backend is a clear
error."""

from __future__ import annotations

import json
import sys

import pytest
from dask.distributed import LocalCluster

from tsfault.app.parallel import Backend
from tsfault.app.studies import noise_tau_grid
from tsfault.cli import main
from tsfault.errors import MissingDependencyError, UsageError

MC = ["montecarlo", "ex1-constant-s2-noise", "--runs", "5", "--x0-spread", "0.05", "--seed", "2"]


def _table(path):
    data = json.loads(path.read_text())
    for row in data["runs"] if isinstance(data, dict) else data:
        row.pop("wall_time_s")
        row.pop("compile_time_s", None)
    return data


@pytest.fixture(scope="module")
def scheduler():
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        yield cluster.scheduler_address


def test_montecarlo_on_a_cluster_gives_the_local_table(tmp_path, scheduler, capsys):
    local, remote = tmp_path / "local", tmp_path / "dask"
    assert main([*MC, "--jobs", "2", "--out", str(local)]) == 0
    assert main([*MC, "--backend", "dask", "--scheduler", scheduler, "--out", str(remote)]) == 0
    assert _table(remote / "montecarlo.json") == _table(local / "montecarlo.json")
    assert len({r["seed"] for r in _table(remote / "montecarlo.json")["runs"]}) == 5
    # resumed on the cluster from a study begun locally: the runs it holds are not sent again
    import sqlite3

    with sqlite3.connect(remote / "runs.sqlite") as db:
        db.execute("DELETE FROM runs WHERE idx IN (1, 3)")
    capsys.readouterr()
    argv = [*MC, "--backend", "dask", "--scheduler", scheduler, "--out", str(remote), "--resume"]
    assert main(argv) == 0
    ticks = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("montecarlo:")]
    assert ticks[-1] == "montecarlo: 5/5 runs"
    assert _table(remote / "montecarlo.json") == _table(local / "montecarlo.json")


def test_sweep_on_a_cluster_gives_the_local_rows(scheduler):
    kw = {"noise_powers": [0.0, 1e-5], "taus": [0.005], "seeds": [0, 1]}
    a = noise_tau_grid("ex1-constant-s2", **kw)
    b = noise_tau_grid("ex1-constant-s2", backend=Backend("dask", scheduler), jobs=2, **kw)
    for rows in (a, b):
        for row in rows:
            row.pop("wall_time_s")
            row.pop("compile_time_s", None)
    assert a == b


def test_bench_on_a_cluster_gives_the_local_leaderboard(tmp_path, scheduler):
    import csv

    def rows(folder):
        with (folder / "leaderboard.csv").open(encoding="utf-8") as f:
            out = list(csv.DictReader(f))
        for row in out:
            for key in [k for k in row if "time" in k]:
                row.pop(key)
        return out

    argv = ["bench", "--case", "ex1-constant", "--estimator", "s2", "pi", "--t-final", "5"]
    from dask.distributed import Client

    def transitions():  # task state changes the scheduler has seen: the tasks did go there
        with Client(scheduler) as client:
            return client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter)

    assert main([*argv, "--jobs", "2", "--out", str(tmp_path / "local")]) == 0
    before = transitions()
    assert main([*argv, "--backend", "dask", "--scheduler", scheduler,
                 "--out", str(tmp_path / "dask")]) == 0  # fmt: skip
    assert transitions() > before
    local = rows(tmp_path / "local")
    assert len(local) == 4  # two estimators, noise-free and with the case's noise
    assert rows(tmp_path / "dask") == local


def test_backend_errors(monkeypatch, capsys):
    with pytest.raises(UsageError, match="needs --scheduler"):
        Backend("dask")
    with pytest.raises(UsageError, match="--scheduler is for --backend dask"):
        Backend("local", "tcp://x:1")
    with pytest.raises(UsageError, match="expected one of"):
        Backend("ray")
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # the extra is missing
    from tsfault.app.dask_backend import require

    with pytest.raises(MissingDependencyError, match=r"pip install 'tsfault\[dask\]'"):
        require()
    capsys.readouterr()
    assert main([*MC, "--backend", "dask-local"]) == 1  # before any run
    err = capsys.readouterr().err
    assert "pip install 'tsfault[dask]'" in err and "montecarlo:" not in err


def test_a_worker_with_another_tsfault_is_refused():
    from tsfault.app.dask_backend import check_versions, versions

    here = versions()
    check_versions({"tcp://a:1": here, "tcp://b:2": dict(here)})  # the same: accepted
    with pytest.raises(UsageError, match=r"tcp://b:2 has tsfault 0\.0\.1 \(here "):
        check_versions({"tcp://a:1": here, "tcp://b:2": {**here, "tsfault": "0.0.1"}})
    with pytest.raises(UsageError, match="no worker"):
        check_versions({})
