"""Monte Carlo throughput against the hand-written loop: the target of the issue is

    wall(tsfault montecarlo ex2-s2 --runs 100 --jobs 2)  <=  8 × (100 × one hand run ÷ 2 cores)

The baseline is one run of ex2-s2 through the hand-specialised numba loop of
``benchmarks/handloop_ex2.py`` with the study's integration method: classical RK4 (the
montecarlo default, the case's method), dt = 1e-4, 10^5 steps. The ratio is also printed
against 4 × the Euler hand loop (an estimate of RK4 from its 4 stages per step). ex2-s2 itself
is noise-free, so the study must draw something: by default the initial state
(``--x0-spread 0.05``; the kernel and its cost are those of ex2-s2), or ``--mc-args`` (e.g.
``"--noise-power 1e-3"``).

Measured, in one run of this script:

* the hand loop, best of ``--repeats`` (compiled first);
* the command, as a user runs it (a new interpreter: imports, the case and its gain design,
  the study, writing montecarlo.json), best of ``--repeats``, after one warm-up command so the
  kernel cache is warm;
* the study through the API (``monte_carlo(...)`` in this process, imports done), best of
  ``--repeats``.

Printed: each as seconds and as the ratio to ``runs × hand run ÷ jobs`` (the target is a
ratio <= 8). Other load on the machine inflates the tsfault times (not the single-threaded
baseline as much): the load average is printed alongside.

``--lanes``: the Monte Carlo lanes rows instead (issue 23 item 5, explicit Euler, the target
``<= 1.0 ×`` the hand loop's ``runs × one Euler run ÷ jobs``), all measured in this run:

* the loop and its result, per run: one run at a time (``run_prepared``) and 8 runs in one
  lane call (``tsfault.sim.lanes.run_lanes``), against one Euler hand run;
* ``monte_carlo(..., method="euler")`` of ``--runs`` runs on ``--jobs`` processes, one run at a
  time and with ``lanes=True``, against ``runs × one Euler hand run ÷ jobs``.

    python benchmarks/bench_montecarlo.py [--runs 100] [--jobs 2] [--repeats 3] [--lanes]
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CASE = "ex2-s2"
TARGET = 8.0


def hand_baselines(repeats: int) -> dict[str, float]:
    """Seconds of one ex2-s2 run (10^5 steps) through the hand loop, best of ``repeats``:
    ``{"rk4": RK4 loop, "euler": Euler loop}``."""
    sys.path.insert(0, str(HERE))
    from handloop_ex2 import run_handwritten
    from tsfault.app.cases import build_case

    setup = build_case(CASE)
    if setup.scenario.method != "rk4":
        raise SystemExit(f"{CASE} integrates with {setup.scenario.method}; expected rk4")
    out = {}
    for method in ("rk4", "euler"):
        run_handwritten(setup, 1, method=method)  # compile
        out[method] = min(run_handwritten(setup, method=method).wall_time_s for _ in range(repeats))
    return out


def command_time(args, mc_args: list[str], out: Path) -> float:
    cmd = [sys.executable, "-m", "tsfault", "montecarlo", CASE, "--runs", str(args.runs),
           "--jobs", str(args.jobs), "--out", str(out), *mc_args]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def api_time(args, mc_args: list[str]) -> float:
    from tsfault.app.studies import monte_carlo
    from tsfault.cli import build_parser

    ns = build_parser().parse_args(["montecarlo", CASE, *mc_args])
    kw = {
        "noise_power": ns.noise_power,
        "x0_spread": ns.x0_spread,
        "param_spread": dict(ns.param_spread or []),
        "seed": ns.seed,
    }
    monte_carlo(CASE, runs=3, jobs=1, **kw)  # the case built and its kernel loaded once
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        monte_carlo(CASE, runs=args.runs, jobs=args.jobs, **kw)
        times.append(time.perf_counter() - t0)
    return min(times)


def loop_per_run(repeats: int) -> dict[str, float]:
    """Seconds per run of the ex2-s2 Euler loop (10^5 steps, every step recorded) and its
    result (a SimulationResult), best of ``repeats``: one run at a time (``run_prepared``) and
    LANES runs in one lane call (``run_lanes``)."""
    import timeit
    from dataclasses import replace

    import numpy as np

    from tsfault.app.cases import build_case
    from tsfault.app.studies import study_batch
    from tsfault.sim.lanes import LANES, run_lanes
    from tsfault.sim.outcome import run_prepared

    setup = build_case(CASE)
    sc = replace(setup.scenario, method="euler")
    batch = study_batch(replace(setup, scenario=sc))
    rng = np.random.default_rng(0)
    preps = [batch.prepared(replace(sc, x0=tuple(np.add(sc.x0, rng.uniform(-0.05, 0.05, 4)))))
             for _ in range(LANES)]  # fmt: skip
    run_lanes(preps[:1])  # compile (or load) both kernels
    preps[0].run(n_steps=1)
    one = min(timeit.repeat(lambda: run_prepared(preps[0]), number=1, repeat=repeats))
    lanes = min(timeit.repeat(lambda: run_lanes(preps), number=1, repeat=repeats)) / LANES
    return {"one at a time": one, f"lanes ({LANES} per call)": lanes}


def lanes_rows(args, mc_args: list[str]) -> None:
    from tsfault.app.studies import monte_carlo
    from tsfault.cli import build_parser

    hand = hand_baselines(max(args.repeats, 5))["euler"]
    loop = loop_per_run(args.repeats)
    ns = build_parser().parse_args(["montecarlo", CASE, *mc_args])
    kw = {"x0_spread": ns.x0_spread, "noise_power": ns.noise_power, "method": "euler",
          "param_spread": dict(ns.param_spread or []), "seed": ns.seed}  # fmt: skip
    mc = {}
    for lanes in (False, True):
        monte_carlo(CASE, runs=3, jobs=1, lanes=lanes, **kw)  # the case and kernels loaded
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            monte_carlo(CASE, runs=args.runs, jobs=args.jobs, lanes=lanes, **kw)
            times.append(time.perf_counter() - t0)
        mc["lanes" if lanes else "one at a time"] = min(times)
    ideal = args.runs * hand / args.jobs
    print(f"{CASE}, explicit Euler, 10^5 steps per run, montecarlo {' '.join(mc_args)}")
    print(f"  load average: {' '.join(f'{v:.2f}' for v in os.getloadavg())} "
          f"on {os.cpu_count()} CPUs")  # fmt: skip
    print(f"  hand loop, one Euler run: {hand * 1e3:.1f} ms")
    for name, t in loop.items():
        print(f"  loop and result, {name:<20} {t * 1e3:7.1f} ms per run   ratio {t / hand:5.2f}")
    print(
        f"  ideal = {args.runs} x one Euler hand run / {args.jobs} jobs = {ideal:.2f} s; "
        "target: lanes ratio <= 1.0 (stretch 0.5)"
    )
    for name, t in mc.items():
        print(f"  monte_carlo(), {name:<14} best of {args.repeats}: {t:6.2f} s   "
              f"ratio {t / ideal:5.2f}")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--mc-args", default="--x0-spread 0.05", help="what the study draws")
    p.add_argument("--lanes", action="store_true", help="the Monte Carlo lanes rows (Euler)")
    args = p.parse_args()
    mc_args = shlex.split(args.mc_args)
    if args.lanes:
        lanes_rows(args, mc_args)
        return

    hand = hand_baselines(max(args.repeats, 5))
    with tempfile.TemporaryDirectory() as tmp:
        command_time(args, mc_args, Path(tmp))  # warm-up: kernel cache, file system
        load = os.getloadavg()[0]
        cmd = min(command_time(args, mc_args, Path(tmp)) for _ in range(args.repeats))
    api = api_time(args, mc_args)

    ideal = args.runs * hand["rk4"] / args.jobs
    ideal4 = args.runs * 4 * hand["euler"] / args.jobs
    print(f"{CASE}, {args.runs} runs, {args.jobs} jobs, montecarlo {' '.join(mc_args)}")
    print(f"  hand loop, one run of 10^5 steps: RK4 {hand['rk4'] * 1e3:.1f} ms, "
          f"Euler {hand['euler'] * 1e3:.1f} ms (x 4 = {4e3 * hand['euler']:.1f} ms)")  # fmt: skip
    print(f"  ideal = runs x one RK4 hand run / jobs = {ideal:.2f} s "
          f"(with 4 x Euler: {ideal4:.2f} s); target: ratio <= {TARGET:g}")  # fmt: skip
    print(f"  load average before the timed commands: {load:.2f} on {os.cpu_count()} CPUs")
    for name, t in (
        (f"command, best of {args.repeats}", cmd),
        (f"monte_carlo(), best of {args.repeats}", api),
    ):
        ratio = t / ideal
        verdict = "meets" if ratio <= TARGET else "MISSES"
        print(f"  {name:<26} {t:6.2f} s   ratio {ratio:5.2f} ({verdict} the target), "
              f"vs 4 x Euler {t / ideal4:5.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
