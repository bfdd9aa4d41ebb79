"""``tsfault detect``: thresholds calibrated on fault-free runs, then the faulty scenario."""

from __future__ import annotations

import argparse
import sys

from tsfault.cli.argtypes import (
    float_list,
    nonnegative_float,
    positive_float,
    positive_int,
    seed,
)
from tsfault.cli.options import add_jobs
from tsfault.cli.output import diverged_status, emit, out_dir

EXAMPLES = {
    "detect": (
        "tsfault detect ex1-constant-s2-noise --false-alarm-rate 20 --runs 200 --out out/det",
    ),
}


def register(sub) -> None:
    dd = sub.add_parser(
        "detect",
        help="fault detection: thresholds from fault-free runs, then the faulty scenario",
    )
    dd.add_argument(
        "case",
        metavar="CASE|CONFIG",
        help="built-in case or .toml file (with --estimator also a bench alias)",
    )
    dd.add_argument(
        "--false-alarm-rate", type=positive_float, required=True, metavar="R",
        help="requested false alarms per hour of fault-free operation (docs/detection.md)",
    )  # fmt: skip
    dd.add_argument("--runs", type=positive_int, default=200, help="calibration runs (200)")
    dd.add_argument(
        "--validation-runs", type=positive_int, help="fresh fault-free runs that measure the "
        "false-alarm rate (default: --runs)",
    )  # fmt: skip
    dd.add_argument(
        "--estimator", metavar="KIND", help="this estimator kind's default tuning in the "
        "bench's loop (controller on x) instead of the case's own estimator",
    )  # fmt: skip
    dd.add_argument("--seed", type=seed, default=0, help="seed of the fault-free draws (0)")
    dd.add_argument("--noise-power", type=nonnegative_float, help="replace the case's noise")
    dd.add_argument(
        "--x0-spread", type=nonnegative_float, default=0.05,
        help="fault-free runs draw x0 within +- this of the case's (0.05)",
    )  # fmt: skip
    dd.add_argument("--hold", type=nonnegative_float, default=0.05, help="hold time [s] (0.05)")
    dd.add_argument(
        "--monitor-from", type=nonnegative_float, metavar="T",
        help="start of the monitoring window [s] (default: half the earliest fault onset)",
    )  # fmt: skip
    dd.add_argument(
        "--threshold", type=float_list, metavar="V[,V..]",
        help="fixed |residual| thresholds per channel instead of calibrated ones",
    )  # fmt: skip
    dd.add_argument("--residual", choices=("fault", "output"), default="fault",
                    help="watch the fault estimate (default) or y - h(x-hat)")  # fmt: skip
    dd.add_argument("--t-final", type=positive_float, help="horizon in seconds")
    add_jobs(dd)
    dd.add_argument("--out", help="folder for detection.json and metrics.json")
    dd.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.bench.detect import detect, table, write_detection
    from tsfault.detection.study import DetectionSettings

    settings = DetectionSettings(
        rate_per_h=args.false_alarm_rate, runs=args.runs, validation_runs=args.validation_runs,
        seed=args.seed, x0_spread=args.x0_spread, hold_s=args.hold,
        monitor_from=args.monitor_from, residual=args.residual,
        fixed=tuple(args.threshold) if args.threshold else None,
    )  # fmt: skip
    out = out_dir(args.out)
    record, metrics = detect(
        args.case, settings, estimator=args.estimator, noise_power=args.noise_power,
        t_final=args.t_final, jobs=args.jobs,
    )  # fmt: skip
    print(table(record))
    for text in record.get("warnings", ()):
        print(f"tsfault: warning: {text}", file=sys.stderr)
    paths = []
    if out is not None:
        paths = write_detection(record, metrics, out)
        print("wrote " + " and ".join(str(p) for p in paths))
    emit(args, {"detection": record, "metrics": metrics, "files": list(paths)})
    return diverged_status([metrics], "runs")
