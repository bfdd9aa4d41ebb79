"""A newcomer's path outside the repository: the shipped examples, `tsfault new`, and then
check, run, plot and bench (with and without --case) from an empty folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

from tsfault.cli import main
from tsfault.config.examples import ALIASES, examples, find, starter

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


def test_the_repository_examples_are_the_shipped_ones():
    shipped = {e.path.name: e.path.read_bytes() for e in examples()}
    root = {p.name: p.read_bytes() for p in (ROOT / "examples").glob("*.toml")}
    assert sorted(root) == sorted(shipped), "examples/ and src/tsfault/data/examples differ"
    for name, text in shipped.items():
        assert root[name] == text, (
            f"examples/{name} differs from src/tsfault/data/examples/{name} (the shipped one); "
            "copy the one you edited over the other"
        )


def test_every_alias_names_an_example_and_a_name_finds_its_file():
    names = {e.name for e in examples()}
    assert set(ALIASES.values()) <= names
    assert find("pendulum") == find("pendulum_affine_s2ts") == find("pendulum_affine_s2ts.toml")
    assert find("../pyproject") is None and find("nope") is None


def test_a_new_file_is_the_example_renamed_with_a_header():
    text = starter("mycart", "pendulum")
    data = tomllib.loads(text)
    assert data["name"] == "mycart"
    assert text.startswith("# mycart.toml: your own plant, started from the example")
    assert "tsfault check mycart.toml" in text and "examples/" not in text


def test_examples_and_new_refuse_clearly(tmp_path, capsys):
    assert main(["examples"]) == 0
    assert "pendulum_affine_s2ts" in capsys.readouterr().out
    assert main(["examples", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} == {e.name for e in examples()}
    assert main(["new", "a", "--from", "pendulm", "--out", str(tmp_path)]) == 2
    assert "did you mean 'pendulum'" in capsys.readouterr().err
    assert main(["new", "a", "--out", str(tmp_path)]) == 0
    assert main(["new", "a", "--out", str(tmp_path)]) == 2  # no silent overwrite
    assert "exists" in capsys.readouterr().err
    assert main(["new", "b", "--from", "tanks", "--out", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["wrote"] == str(tmp_path / "b.toml")


def _tsfault(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run(
        [sys.executable, "-m", "tsfault", *args], cwd=cwd, env=env, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip


def test_from_an_empty_folder_new_check_run_plot_bench(tmp_path):
    """Outside the repository (a temporary folder), with short horizons."""
    assert not tmp_path.resolve().is_relative_to(ROOT)

    def ok(*args: str) -> str:
        done = _tsfault(tmp_path, *args)
        assert done.returncode == 0, (args, done.stdout, done.stderr)
        return done.stdout

    ok("new", "mycart", "--from", "pendulum")
    ok("check", "mycart.toml")
    ok("run", "mycart.toml", "--t-final", "5", "--out", "run")
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"] == "ok"
    ok("plot", "run")
    assert (tmp_path / "run" / "fault.png").is_file()
    ok("bench", "--case", "mycart.toml", "--estimator", "s2-ts", "--noise-power", "0",
       "--t-final", "5", "--out", "bench")  # fmt: skip
    assert (tmp_path / "bench" / "leaderboard.json").is_file()
    out = ok("bench", "--estimator", "s2", "--noise-power", "0", "--t-final", "1", "--out",
             "default")  # fmt: skip
    assert "mass-spring-damper" in out  # the default set's TOML case, from the shipped file
    ok("run", "pendulum_affine_s2ts", "--t-final", "1", "--out", "by-name")  # an example by name


def test_every_example_makes_a_starting_file():
    for ex in examples():
        data = tomllib.loads(starter("mine", ex.name))
        assert data["name"] == "mine", ex.name
        assert "plant" in data and "simulation" in data, ex.name
