"""The specialised loop against its targets, every figure with a baseline measured in this run.

Rows (the "Done when" table of the estimator-interface issue):

1. ex2-s2, 10^5 explicit Euler steps: tsfault's compiled loop (``wall_time_s``, best of 5)
   against the hand-specialised numba loop of the same equations (``handloop_ex2.py``).
2. First run of a new plant: ``tsfault run examples/mass_spring_damper_s2.toml`` in a new
   process with an empty cache folder (generation, numba compilation and LMI design included),
   against the same command once the cache is warm.
3. Commands in a new process, warm and cold (``bench_startup.py``, printed as a second
   table): ``simulate ex2-s2`` and ``run examples/pendulum_affine_s2ts.toml`` warm against
   ``python -c "import numpy, numba"``, with numba's own loading and without the run cache,
   the pendulum's first run, and with ``--reproduce`` a cold and a warm ``tsfault reproduce``.
4. ``tsfault montecarlo ex2-s2 --runs 100 --jobs 2 --x0-spread 0.05`` (ex2-s2 is noise-free,
   so the study draws x0) against 100 × one hand-loop run (RK4, the study's method) ÷ 2 cores.
5. ``OnlineEstimator.step`` on ex2-s2 (9 rules, dt = 1 ms, RK4) per sample, against the plain
   numpy update of the same estimator in ``bench_online.py``.

    python benchmarks/bench_core.py [--skip-montecarlo] [--reproduce]

Ratios depend on the machine and its load; they are printed, never asserted.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_online import one_pass, plain_online
from bench_startup import print_rows, startup_rows
from handloop_ex2 import run_handwritten
from tsfault.app.cases import build_case
from tsfault.sim.online import OnlineEstimator
from tsfault.sim.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
TSFAULT = [sys.executable, "-m", "tsfault"]


def _wall(cmd: list[str], env: dict | None = None, repeat: int = 1) -> float:
    """Best wall time of ``cmd`` (a new process each time); raises if it fails."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=ROOT)
        best = min(best, time.perf_counter() - t0)
    return best


def row_loop() -> tuple[float, float]:
    setup = build_case("ex2-s2", method="euler")
    run_handwritten(setup, 10)  # compile
    hand = min(run_handwritten(setup).wall_time_s for _ in range(5))
    args = (setup.plant, setup.scenario)
    kw = {"estimator": setup.estimator, "controller": setup.controller, "xhat0": setup.xhat0}
    simulate(*args, **kw)  # compile or load
    ours = min(simulate(*args, **kw).wall_time_s for _ in range(5))
    return ours, hand


def row_first_run(tmp: Path) -> tuple[float, float]:
    env = dict(os.environ, TSFAULT_CACHE_DIR=str(tmp / "fresh-cache"))
    cmd = [*TSFAULT, "run", "examples/mass_spring_damper_s2.toml", "--out", str(tmp / "msd")]
    cold = _wall(cmd, env)
    warm = _wall(cmd, env, repeat=2)
    return cold, warm


def row_montecarlo(tmp: Path) -> tuple[float, float]:
    setup = build_case("ex2-s2")
    run_handwritten(setup, 10, method=setup.scenario.method)
    one = min(run_handwritten(setup, method=setup.scenario.method).wall_time_s for _ in range(3))

    # ex2-s2 has no noise: the study draws x0 (the same kernel, every run different)
    def cmd(runs: int) -> list[str]:
        return [*TSFAULT, "montecarlo", "ex2-s2", "--runs", str(runs), "--jobs", "2",
                "--x0-spread", "0.05", "--out", str(tmp / "mc")]  # fmt: skip

    _wall(cmd(4))  # warm the caches with a small study
    return _wall(cmd(100)), 100 * one / 2


def row_online() -> tuple[float, float]:
    dt = 1e-3
    setup = build_case("ex2-s2", dt=dt, t_final=10.0)
    r = simulate(setup.plant, setup.scenario, estimator=setup.estimator,
                 controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
    samples = list(zip(r.u, r.y, r.x, strict=True))
    online = OnlineEstimator(setup.plant, setup.estimator, dt=dt, xhat0=setup.xhat0)
    plain_step, plain_reset = plain_online(setup)

    def ours(u, y, x):
        return online.step(u, y, x=x)

    best = {"ours": np.inf, "plain": np.inf}
    for _ in range(3):
        online.reset()
        t_ours, xh, _ = one_pass(ours, samples)
        plain_reset()
        t_plain, xh_plain, _ = one_pass(plain_step, samples)
        best["ours"], best["plain"] = min(best["ours"], t_ours), min(best["plain"], t_plain)
    if not np.allclose(xh, xh_plain, rtol=0, atol=1e-9):
        raise SystemExit("online estimate and plain numpy update disagree")
    return best["ours"], best["plain"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-montecarlo", action="store_true", help="skip row 4 (slowest)")
    ap.add_argument("--reproduce", action="store_true", help="also time tsfault reproduce")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ours, hand = row_loop()
        rows.append(("ex2-s2, 1e5 Euler steps", ours, "hand-specialised numba loop", hand,
                     ours / hand, "<= 2 (ratio)"))  # fmt: skip
        cold, warm = row_first_run(tmp)
        rows.append(("first run of a new plant (TOML), whole command", cold,
                     "same command, warm cache", warm, cold / 10.0,
                     "<= 10 s (÷ 10 s)"))  # fmt: skip
        startup = startup_rows(tmp, reproduce=args.reproduce)
        if not args.skip_montecarlo:
            mc, base = row_montecarlo(tmp)
            rows.append(("montecarlo ex2-s2 --runs 100 --jobs 2", mc,
                         "100 x hand loop run / 2 cores", base, mc / base,
                         "<= 8 (ratio)"))  # fmt: skip
        step, plain = row_online()
        rows.append(("OnlineEstimator.step, ex2-s2, per sample", step, "plain numpy update",
                     plain, step / 5e-6, "<= 5 us (÷ 5 us)"))  # fmt: skip
    print(f"{'what':48s} {'measured':>11s}  {'baseline (same run)':34s} {'value':>11s}"
          f" {'score':>7s}  target")  # fmt: skip
    for what, val, base_name, base, score, target in rows:
        unit = (lambda v: f"{v * 1e6:9.2f} us") if val < 1e-3 else (lambda v: f"{v:9.3f} s ")
        print(f"{what:48s} {unit(val):>11s}  {base_name:34s} {unit(base):>11s}"
              f" {score:7.2f}  {target}")  # fmt: skip
    print()
    print_rows(startup)


if __name__ == "__main__":
    main()
