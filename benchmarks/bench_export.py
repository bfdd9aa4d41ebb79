"""The exported C step against ``OnlineEstimator.step`` and the hand-written closed loop.

The setup is ex2-s2 (Example 2, the robot, strategy 2 in the form of Remark 4; RK4 at the
case's 0.1 ms sample time). ``tsfault export`` writes its C module; a small C harness (built
here with ``cc -O2``) runs ``ex2_s2_step`` over the case's own closed-loop log of ``t, u, y``;
the same log is fed to ``OnlineEstimator.step`` in Python. Both are checked equal before
anything is timed. The baseline is the hand-specialised closed loop of
:mod:`handloop_ex2` (plant, controller and estimator in one compiled loop, numba), per step,
with explicit Euler (one right-hand side per step) and with RK4 (four), measured in the same
run. Reported: ns per step (best of the rounds, and the median), and the ratios.

    python benchmarks/bench_export.py [--samples 20000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from handloop_ex2 import run_handwritten
from tsfault.app.cases import build_case
from tsfault.export import compilers, export_setup, write_export
from tsfault.export.check import build, case_log, compare, reference, run_driver, write_log

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ex2_s2_estimator.h"

/* usage: bench LOG.csv N ROUNDS -> one line per round: ns per step */
int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "r");
    long n = atol(argv[2]), rounds = atol(argv[3]), k, r;
    const int M = EX2_S2_N_INPUTS, P = EX2_S2_N_OUTPUTS;
    double *u = malloc(sizeof(double) * n * M), *y = malloc(sizeof(double) * n * P), t;
    double xh[EX2_S2_N_STATES], mh[EX2_S2_N_INPUTS], sink = 0.0;
    char line[4096];
    int q;
    if (f == NULL || fgets(line, sizeof line, f) == NULL) return 2;
    for (k = 0; k < n; k++) {
        if (fscanf(f, "%lf", &t) != 1) return 2;
        for (q = 0; q < M; q++) if (fscanf(f, ",%lf", &u[k * M + q]) != 1) return 2;
        for (q = 0; q < P; q++) if (fscanf(f, ",%lf", &y[k * P + q]) != 1) return 2;
    }
    for (r = 0; r < rounds; r++) {
        struct timespec a, b;
        ex2_s2_state st;
        ex2_s2_init(&st);
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (k = 0; k < n; k++) {
            if (ex2_s2_step(&st, u + k * M, y + k * P, xh, mh) != EX2_S2_OK) return 3;
            sink += mh[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        printf("%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n);
    }
    fprintf(stderr, "checksum %.17g\n", sink);
    return 0;
}
"""


def _python_ns(plan, log, rounds: int) -> list[float]:
    xs = plan.premise_x(log.y)
    online = plan.online()
    out = []
    for _ in range(rounds):
        online.reset()
        t0 = time.perf_counter()
        for k in range(log.t.shape[0]):
            online.step(log.u[k], log.y[k], x=xs[k])
        out.append((time.perf_counter() - t0) / log.t.shape[0] * 1e9)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    cc = next(iter(compilers()), None)
    if cc is None:
        raise SystemExit("no C compiler on PATH")
    setup = build_case("ex2-s2")
    export, plan = export_setup(setup, name="ex2_s2", source="ex2-s2")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_export(export, folder)
        log = case_log(plan, args.samples)
        n = log.t.shape[0]
        log_path = write_log(log, folder / "log.csv", plan.layout.m, plan.layout.p)
        drv = build(cc, [folder / "ex2_s2_main.c", folder / "ex2_s2_estimator.c"], folder / "d")
        out, diverged = run_driver([str(drv)], log_path, folder / "o.csv")
        check = compare(out, plan, reference(plan, log), cc, diverged)
        if check.worst > 1e-12:
            raise SystemExit(f"the export differs from Python: {check.text()}")
        (folder / "bench.c").write_text(HARNESS)
        cmd = [cc, "-O2", "-std=c99", "-I", str(folder), "-o", str(folder / "bench"),
               str(folder / "bench.c"), str(folder / "ex2_s2_estimator.c"), "-lm"]  # fmt: skip
        subprocess.run(cmd, check=True)
        done = subprocess.run([str(folder / "bench"), str(log_path), str(n), str(args.rounds)],
                              capture_output=True, text=True, check=True)  # fmt: skip
        c_ns = [float(v) for v in done.stdout.split()]
    py_ns = _python_ns(plan, log, args.rounds)
    steps = setup.scenario.n_steps
    run_handwritten(setup, 10, method="euler")  # compile both hand loops first
    run_handwritten(setup, 10, method="rk4")
    hand = {}
    for method in ("euler", "rk4"):
        times = [run_handwritten(setup, steps, method=method).wall_time_s / steps * 1e9
                 for _ in range(args.rounds)]  # fmt: skip
        hand[method] = times
    best = {"C export": min(c_ns), "OnlineEstimator.step": min(py_ns)}
    print(f"ex2-s2, {n} samples of {plan.dt:g} s, RK4 per sample; {check.text()}")
    print(f"flops per step (worst case): {export.flops.arith} + {export.flops.calls} calls")
    rows = [("exported C step (" + Path(cc).name + " -O2)", c_ns),
            ("OnlineEstimator.step (Python)", py_ns),
            ("hand-written closed loop, Euler, per step", hand["euler"]),
            ("hand-written closed loop, RK4, per step", hand["rk4"])]  # fmt: skip
    for label, v in rows:
        print(f"  {label:<46} best {min(v):9.1f} ns   median {statistics.median(v):9.1f} ns")
    c = best["C export"]
    print(f"  ratio OnlineEstimator.step / C export: {best['OnlineEstimator.step'] / c:.1f}")
    print(f"  ratio C export / hand closed loop (Euler): {c / min(hand['euler']):.2f}")
    print(f"  ratio C export / hand closed loop (RK4): {c / min(hand['rk4']):.2f}")
    target = 500.0
    print(f"  target: exported step <= {target:.0f} ns: {'met' if c <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
