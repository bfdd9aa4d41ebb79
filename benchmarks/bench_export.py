"""The exported C step against ``OnlineEstimator.step`` and the hand-written closed loop.

The setup is ex2-s2 (Example 2, the robot, strategy 2 in the form of Remark 4; RK4 at the
case's 0.1 ms sample time). ``tsfault export`` writes its C module; a small C harness (built
here with ``cc -O2``) runs ``ex2_s2_step`` over the case's own closed-loop log of ``t, u, y``;
the same log is fed to ``OnlineEstimator.step`` in Python. Both are checked equal before
anything is timed. The baseline is the hand-specialised closed loop of
:mod:`handloop_ex2` (plant, controller and estimator in one compiled loop, numba), per step,
with explicit Euler (one right-hand side per step) and with RK4 (four), measured in the same
run. The C is built twice: with the Makefile's -O2 and with -O3 -fno-math-errno (the same
numbers; the compiler may share identical sin/cos calls). Every chunk of ``--chunk`` steps is
timed; reported: ns per step of the best chunk (the least disturbed on a shared machine) and of
the median chunk, and the ratios of the best.

    python benchmarks/bench_export.py [--samples 20000] [--chunk 1000] [--rounds 3]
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
from tsfault.export.package import FAST_FLAGS

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ex2_s2_estimator.h"

/* usage: bench LOG.csv N CHUNK ROUNDS -> ns per step of every chunk of CHUNK steps */
int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "r");
    long n = atol(argv[2]), chunk = atol(argv[3]), rounds = atol(argv[4]), k, r;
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
        ex2_s2_state st;
        ex2_s2_init(&st);
        for (k = 0; k < n; k += chunk) {
            struct timespec a, b;
            long j, stop = k + chunk < n ? k + chunk : n;
            clock_gettime(CLOCK_MONOTONIC, &a);
            for (j = k; j < stop; j++) {
                if (ex2_s2_step(&st, u + j * M, y + j * P, xh, mh) != EX2_S2_OK) return 3;
                sink += mh[0];
            }
            clock_gettime(CLOCK_MONOTONIC, &b);
            printf("%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (stop - k));
        }
    }
    fprintf(stderr, "checksum %.17g\n", sink);
    return 0;
}
"""


def _python_ns(plan, log, rounds: int, chunk: int) -> list[float]:
    """ns per step of ``OnlineEstimator.step`` over every chunk of the log."""
    xs = plan.premise_x(log.y)
    online = plan.online()
    out = []
    n = log.t.shape[0]
    for _ in range(rounds):
        online.reset()
        for k0 in range(0, n, chunk):
            stop = min(k0 + chunk, n)
            t0 = time.perf_counter()
            for k in range(k0, stop):
                online.step(log.u[k], log.y[k], x=xs[k])
            out.append((time.perf_counter() - t0) / (stop - k0) * 1e9)
    return out


def _c_ns(cc: str, flags: tuple[str, ...], folder: Path, log_path: Path, n: int, chunk: int,
          rounds: int) -> list[float]:  # fmt: skip
    exe = folder / ("bench" + "".join(f.strip("-") for f in flags))
    cmd = [cc, *flags, "-std=c99", "-I", str(folder), "-o", str(exe), str(folder / "bench.c"),
           str(folder / "ex2_s2_estimator.c"), "-lm"]  # fmt: skip
    subprocess.run(cmd, check=True)
    done = subprocess.run([str(exe), str(log_path), str(n), str(chunk), str(rounds)],
                          capture_output=True, text=True, check=True)  # fmt: skip
    return [float(v) for v in done.stdout.split()]


def _hand_ns(setup, steps: int, chunks: int, method: str) -> list[float]:
    """ns per step of the hand-written closed loop, ``steps`` steps at a time."""
    return [run_handwritten(setup, steps, method=method).wall_time_s / steps * 1e9
            for _ in range(chunks)]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--chunk", type=int, default=1000, help="steps per timed chunk")
    ap.add_argument("--rounds", type=int, default=3)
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
        c_ns = _c_ns(cc, ("-O2",), folder, log_path, n, args.chunk, args.rounds)
        fast_ns = _c_ns(cc, FAST_FLAGS, folder, log_path, n, args.chunk, args.rounds)
    py_ns = _python_ns(plan, log, args.rounds, args.chunk)
    run_handwritten(setup, 10, method="euler")  # compile both hand loops first
    run_handwritten(setup, 10, method="rk4")
    chunks = args.rounds * max(1, n // args.chunk)
    hand = {m: _hand_ns(setup, args.chunk, chunks, m) for m in ("euler", "rk4")}
    print(f"ex2-s2, {n} samples of {plan.dt:g} s, RK4 per sample; {check.text()}")
    print(f"flops per step (worst case): {export.flops.arith} + {export.flops.calls} calls; "
          f"ns per step over chunks of {args.chunk} steps (best chunk, median chunk)")  # fmt: skip
    rows = [(f"exported C step ({Path(cc).name} -O2, the Makefile)", c_ns),
            (f"exported C step ({Path(cc).name} {' '.join(FAST_FLAGS)})", fast_ns),
            ("OnlineEstimator.step (Python)", py_ns),
            ("hand-written closed loop, Euler, per step", hand["euler"]),
            ("hand-written closed loop, RK4, per step", hand["rk4"])]  # fmt: skip
    for label, v in rows:
        print(f"  {label:<46} best {min(v):9.1f} ns   median {statistics.median(v):9.1f} ns")
    c, fast = min(c_ns), min(fast_ns)
    py, he, hr = min(py_ns), min(hand["euler"]), min(hand["rk4"])
    print(f"  ratio OnlineEstimator.step / C export: {py / c:.1f} (-O2), {py / fast:.1f} (fast)")
    print(f"  ratio C export / hand closed loop, Euler: {c / he:.2f} (-O2), {fast / he:.2f} (fast)")
    print(f"  ratio C export / hand closed loop, RK4: {c / hr:.2f} (-O2), {fast / hr:.2f} (fast)")
    target = 500.0
    for label, v in (("-O2", c), ("fast", fast)):
        print(f"  target: exported step <= {target:.0f} ns ({label}): "
              f"{'met' if v <= target else 'NOT met'} ({v:.0f} ns)")  # fmt: skip


if __name__ == "__main__":
    main()
