"""What users wait for around the loop: a command in a new process, warm and cold.

Every row runs its command in new processes, alternating with its baseline, and keeps the best
of ``repeat`` wall times of each (and the child CPU time, user + system, of that best run),
so that a busy machine slows both alike; the load average is printed with every row.

1. ``tsfault simulate ex2-s2``, warm (kernel and prepared run cached), against
   ``python -c "import numpy, numba"``: target <= 0.5 s on a quiet 2-core machine.
2. The same with numba's own loading of cached code (``TSFAULT_NUMBA_LIGHT_LOAD=0``), against
   row 1: what :mod:`tsfault.cache.numba_load` saves.
3. The same without the run cache (``TSFAULT_RUN_CACHE=0``: the setup is built, its premises,
   inverse and gains derived, in every process), against row 1.
4. ``tsfault run examples/pendulum_affine_s2ts.toml``, warm, against the baseline: <= 0.6 s.
5. Its first run, every cache empty (derivation, LMI design and numba compilation), against
   the baseline: <= 5 s.
6. ``tsfault reproduce --jobs 2`` warm, against the baseline: <= 10 s (``--reproduce``);
   and cold, every cache empty: <= 30 s wall, <= 40 s of CPU.

    python benchmarks/bench_startup.py [--repeat 5] [--reproduce]

``bench_core.py`` prints these rows with its own.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TSFAULT = [sys.executable, "-m", "tsfault"]
BASELINE = [sys.executable, "-c", "import numpy, numba"]
PENDULUM = "examples/pendulum_affine_s2ts.toml"


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load {one:.1f} {five:.1f} {fifteen:.1f}"


def timed(cmd: list[str], env: dict | None = None) -> tuple[float, float]:
    """``(wall, cpu)`` of one run of ``cmd`` in a new process (cpu: user + system of it)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def best_pair(cmd, env, base_cmd, base_env, repeat: int):
    """Best ``(wall, cpu)`` of ``cmd`` and of ``base_cmd``, runs alternating."""
    ours, base = (float("inf"), 0.0), (float("inf"), 0.0)
    for _ in range(repeat):
        ours = min(ours, timed(cmd, env))
        base = min(base, timed(base_cmd, base_env))
    return ours, base


def env_with(cache: Path, **extra: str) -> dict:
    return dict(os.environ, TSFAULT_CACHE_DIR=str(cache), **extra)


def startup_rows(tmp: Path, *, repeat: int = 5, reproduce: bool = False) -> list[tuple]:
    """The rows of the module docstring: ``(what, (wall, cpu), baseline name, (wall, cpu),
    target text, target seconds or None, load)``."""
    warm = env_with(tmp / "cache")
    sim = [*TSFAULT, "simulate", "ex2-s2", "--out", str(tmp / "sim")]
    run = [*TSFAULT, "run", PENDULUM, "--out", str(tmp / "pend")]
    floor = "python -c 'import numpy, numba'"
    rows = []
    timed(sim, warm)  # prepare and compile once
    ours, base = best_pair(sim, warm, BASELINE, None, repeat)
    rows.append(("simulate ex2-s2, warm, new process", ours, floor, base, "<= 0.5 s", 0.5, load()))
    heavy = env_with(tmp / "cache", TSFAULT_NUMBA_LIGHT_LOAD="0")
    full, light = best_pair(sim, heavy, sim, warm, repeat)
    rows.append(("  same, numba's own loading", full, "row above (light loading)", light,
                 "ratio", None, load()))  # fmt: skip
    live = env_with(tmp / "cache", TSFAULT_RUN_CACHE="0")
    built, cached = best_pair(sim, live, sim, warm, repeat)
    rows.append(("  same, no run cache (setup derived)", built, "row above (run cache)", cached,
                 "ratio", None, load()))  # fmt: skip
    first = timed(run, env_with(tmp / "fresh"))
    base = min(timed(BASELINE) for _ in range(repeat))
    rows.append(("run pendulum_affine_s2ts, first (empty caches)", first, floor, base,
                 "<= 5 s", 5.0, load()))  # fmt: skip
    ours, base = best_pair(run, warm, BASELINE, None, repeat)
    rows.append(("run pendulum_affine_s2ts, warm", ours, floor, base, "<= 0.6 s", 0.6, load()))
    if reproduce:
        rep = [*TSFAULT, "reproduce", "--jobs", "2", "--out", str(tmp / "rep")]
        cold = timed(rep, env_with(tmp / "rep-cache"))
        rows.append(("reproduce --jobs 2, cold (empty caches)", cold, floor, base,
                     "<= 30 s wall, <= 40 s CPU", 30.0, load()))  # fmt: skip
        again = min(timed(rep, env_with(tmp / "rep-cache")) for _ in range(2))
        rows.append(("reproduce --jobs 2, warm", again, floor, base, "<= 10 s", 10.0, load()))
    return rows


def print_rows(rows: list[tuple]) -> None:
    print(f"{'what':48s} {'wall':>8s} {'cpu':>8s}  {'baseline (same run)':30s} {'wall':>8s}"
          f" {'cpu':>8s} {'ratio':>6s}  target (value/target)  load")  # fmt: skip
    for what, (w, c), base_name, (bw, bc), target, seconds, avg in rows:
        score = f"{target} ({w / seconds:.2f})" if seconds else target
        print(f"{what:48s} {w:7.3f}s {c:7.3f}s  {base_name:30s} {bw:7.3f}s {bc:7.3f}s"
              f" {w / bw:6.2f}  {score:22s} {avg}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each command (best kept)")
    ap.add_argument("--reproduce", action="store_true", help="also row 6 (minutes)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        print_rows(startup_rows(Path(d), repeat=args.repeat, reproduce=args.reproduce))


if __name__ == "__main__":
    main()
