"""``tsfault bench``: every registered estimator side by side on the same cases."""

from __future__ import annotations

import argparse
import textwrap

from tsfault.cli.argtypes import float_list, positive_float, positive_int
from tsfault.cli.options import add_backend, add_jobs, add_resume, backend_of
from tsfault.cli.output import (
    diverged_status,
    emit,
    fmt,
    keyed,
    out_dir,
    progress,
    recording,
    store,
)

EXAMPLES = {
    "bench": (
        "tsfault bench --out out/bench",
        "tsfault bench --case ex2 --estimator s2 s1 --noise-power 0 1e-5 --seeds 5 --out out/b",
        "tsfault bench --case ex2-s2-noise --seeds 3 --tuned out/tune/tune.json --out out/b2",
    ),
}


def register(sub) -> None:
    b = sub.add_parser(
        "bench", help="every registered estimator side by side on the same cases (leaderboard)"
    )
    b.add_argument(
        "--case",
        action="extend",
        nargs="+",
        metavar="NAME|CONFIG",
        help="bench alias (ex1-constant, ex1-timevarying, ex2, mass-spring-damper), case set "
        "(wind-turbine: wt-drivetrain and wt-pitch), built-in case or .toml configuration "
        "(repeatable; default: the four aliases)",
    )
    b.add_argument(
        "--estimator",
        action="extend",
        nargs="+",
        metavar="KIND",
        help="estimator kind (repeatable; default: every registered kind)",
    )
    b.add_argument(
        "--noise-power",
        type=float_list,
        action="extend",
        nargs="+",
        metavar="P",
        help="process-noise powers, for every case (default: each case noise-free and with "
        "its own noise, the paper's for Examples 1 and 2)",
    )
    b.add_argument(
        "--seeds", type=positive_int, default=1, help="noise realisations per noisy cell (1)"
    )
    add_jobs(b)
    add_backend(b)
    b.add_argument(
        "--t-final", type=positive_float, metavar="S", help="horizon [s] (default: the cases')"
    )
    b.add_argument(
        "--false-alarm-rate", type=positive_float, metavar="R",
        help="also detect: |fault estimate| thresholds per cell for R false alarms per hour "
        "(the detection columns; docs/detection.md)",
    )  # fmt: skip
    b.add_argument(
        "--detection-runs", type=positive_int, default=200,
        help="fault-free calibration runs per cell, and as many fresh ones for the rate (200)",
    )  # fmt: skip
    b.add_argument(
        "--out", required=True,
        help="folder for leaderboard.csv, .json, .html and figures/ (and runs.sqlite, the "
        "finished tasks)",
    )  # fmt: skip
    b.add_argument(
        "--tuned", metavar="TUNE_JSON",
        help="also the kinds `tsfault tune` tuned (its tune.json), on the case it tuned",
    )  # fmt: skip
    add_resume(b)
    b.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.bench.study import run_bench, write_leaderboard

    powers = [p for group in args.noise_power for p in group] if args.noise_power else None
    backend = backend_of(args)
    detection = None
    if args.false_alarm_rate is not None:
        from tsfault.detection.study import DetectionSettings

        detection = DetectionSettings(rate_per_h=args.false_alarm_rate, runs=args.detection_runs)
    out = out_dir(args.out)
    setup = {"command": "bench", "cases": args.case, "estimators": args.estimator}
    setup |= {"noise_power": powers, "seeds": args.seeds, "t_final": args.t_final}
    setup |= {"false_alarm_rate": args.false_alarm_rate, "detection_runs": args.detection_runs}
    setup |= {"tuned": args.tuned}
    with store(args, out, setup) as tasks, recording(out, keyed(setup, tasks)) as written:
        bench = run_bench(
            args.case,
            kinds=args.estimator,
            noise_powers=powers,
            seeds=args.seeds,
            jobs=args.jobs,
            t_final=args.t_final,
            progress=progress("bench", "tasks"),
            detection=detection,
            store=tasks,
            backend=backend,
            tuned=args.tuned,
        )
        paths = write_leaderboard(bench, out)
        written += paths.values()
    _print_leaderboard(bench, detection is not None)
    print(
        f"wrote {paths['csv']}, {paths['json']} and {paths['html']} ({len(bench.rows)} rows, "
        f"{bench.wall_time_s:.1f} s wall)"
    )
    emit(args, {"rows": bench.rows, "files": list(paths.values()),
                "wall_time_s": bench.wall_time_s})  # fmt: skip
    rows = [{"diverged": r["status"] == "diverged"} for r in bench.rows]
    return diverged_status(rows, "bench runs")


def _print_leaderboard(bench, detection: bool) -> None:
    from tsfault.bench.leaderboard import cells, detection_cells, summarise_cell

    for case, power, rows in cells(bench.rows):
        noise = "noise-free" if power == 0 else f"noise power {power:g}"
        unit = next((r.get("fault_unit") for r in rows if r.get("fault_unit")), "")
        unit = f" [{unit}]" if unit else ""
        print(f"{case}, {noise}: fault RMSE max{unit} (worst channel), best first")
        for e in summarise_cell(rows):
            what = fmt(e["fault_rmse"]) if e["applicable"] else e["reason"]
            best = "—" if e["fault_rmse_max"] is None else format(e["fault_rmse_max"], ".4g")
            if detection:
                delay, far, iso = detection_cells(e)
                what = f"delay [s] {delay}, false alarms/h {far}, isolated {iso}; " + what
            q = e.get("quality") or "—"
            name = f"{e['estimator']} [{e['tuning']}]"
            line = (
                f"  {e['rank'] or '-':>2} {name:<22} {best:<10} {e['status']:<14} "
                f"{q:<8} "
            )
            print(line + textwrap.shorten(what, width=max(20, 118 - len(line))))
