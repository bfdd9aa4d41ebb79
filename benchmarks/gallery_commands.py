"""Every command on every file of ``examples/``: issue 11's "every command works on every file".

For each ``examples/*.toml`` it runs, each in a new process: ``check``, ``design``,
``simulate`` and ``run`` (with ``--out``), ``plot`` of that run folder, ``estimate`` on the
run's own ``trajectory.csv``, a one-point ``sweep``, a two-run ``montecarlo`` (x0 drawn within
0.01) and ``bench`` with the file's own estimator kind. It prints the exit status and wall
time of each. Exit status 0 is "works"; anything else is printed with the last line of
stderr. Not a speed claim.

    python benchmarks/gallery_commands.py [examples/x.toml ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commands(cfg: Path, out: Path) -> list[tuple[str, list[str]]]:
    """The commands run on ``cfg``, each writing under ``out``."""
    kind = tomllib.loads(cfg.read_text(encoding="utf-8")).get("estimator", {}).get("kind", "s2")
    run = out / "run"
    return [
        ("check", ["check", str(cfg)]),
        ("design", ["design", str(cfg)]),
        ("simulate", ["simulate", str(cfg), "--out", str(out / "sim")]),
        ("run", ["run", str(cfg), "--out", str(run), "--every", "1"]),
        ("plot", ["plot", str(run)]),
        (
            "estimate",
            ["estimate", str(cfg), str(run / "trajectory.csv"), "--out", str(out / "est")],
        ),
        ("sweep", ["sweep", str(cfg), "--noise-power", "0", "--tau", "0.005", "--jobs", "1"]),
        (
            "montecarlo",
            ["montecarlo", str(cfg), "--runs", "2", "--x0-spread", "0.01", "--jobs", "1"],
        ),
        (
            "bench",
            [
                "bench",
                "--case",
                str(cfg),
                "--estimator",
                kind,
                "--noise-power",
                "0",
                "--jobs",
                "1",
                "--out",
                str(out / "bench"),
            ],
        ),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", type=Path)
    ap.add_argument("--out", type=Path, help="folder for the runs (default: a temporary one)")
    args = ap.parse_args()
    configs = args.configs or sorted((ROOT / "examples").glob("*.toml"))
    base = args.out or Path(tempfile.mkdtemp(prefix="tsfault-gallery-"))
    failed = 0
    for cfg in configs:
        for name, argv in commands(cfg, base / cfg.stem):
            t0 = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-m", "tsfault", *argv], capture_output=True, text=True
            )
            wall = time.perf_counter() - t0
            tail = "" if proc.returncode == 0 else (proc.stderr.strip().splitlines() or [""])[-1]
            failed += proc.returncode != 0
            print(f"{cfg.stem:<28} {name:<11} exit {proc.returncode}  {wall:6.1f} s  {tail}")
            sys.stdout.flush()
    print(f"{failed} command(s) failed; runs in {base}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
