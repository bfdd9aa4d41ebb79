"""``tsfault tune``: each applicable estimator kind tuned on training runs, reported on test
runs the search never sees."""

from __future__ import annotations

import argparse
import textwrap

from tsfault.cli.argtypes import positive_float, positive_int
from tsfault.cli.options import TARGET_HELP, add_backend, add_jobs, backend_of
from tsfault.cli.output import emit, out_dir, progress, recording

EXAMPLES = {
    "tune": (
        "tsfault tune ex2-s2-noise --out out/tune",
        "tsfault tune my_plant.toml --estimator pi ekf --budget 40 --out out/tune-mine",
        "tsfault tune ex2-s2-noise --out out/tune --resume",
    ),
}


def register(sub) -> None:
    from tsfault.tune.defaults import DEFAULT_BUDGET, DEFAULT_TEST, DEFAULT_TRAIN

    t = sub.add_parser(
        "tune",
        help="tune each applicable estimator kind on training runs; report on test runs",
    )
    t.add_argument("target", metavar="CASE|CONFIG", help=TARGET_HELP + " (or a bench alias)")
    t.add_argument(
        "--estimator", action="extend", nargs="+", metavar="KIND",
        help="estimator kind (repeatable; default: every registered kind)",
    )  # fmt: skip
    t.add_argument(
        "--budget", type=positive_int, default=DEFAULT_BUDGET,
        help=f"trials per kind ({DEFAULT_BUDGET})",
    )  # fmt: skip
    t.add_argument(
        "--train-runs", type=positive_int, default=DEFAULT_TRAIN,
        help=f"training runs per trial, each with its own fault profile and seed "
        f"({DEFAULT_TRAIN})",
    )  # fmt: skip
    t.add_argument(
        "--test-seeds", type=positive_int, default=DEFAULT_TEST,
        help=f"noise seeds 0 .. N-1 of the report on the declared fault ({DEFAULT_TEST})",
    )  # fmt: skip
    t.add_argument(
        "--t-final", type=positive_float, metavar="S", help="horizon [s] (default: the case's)"
    )
    t.add_argument("--seed", type=int, default=0, help="seed of the TPE sampler (0)")
    add_jobs(t)
    add_backend(t)
    t.add_argument(
        "--out", required=True,
        help="folder for tune.csv, tune.json, tune.html and the studies (tune-KIND.sqlite3)",
    )  # fmt: skip
    t.add_argument(
        "--resume", action="store_true",
        help="continue the studies in --out up to --budget trials each (same options needed)",
    )  # fmt: skip
    t.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.io.html import number as _num
    from tsfault.tune import TuneSettings, run_tune, write_tune
    from tsfault.tune.report import summary_lines
    from tsfault.tune.study import require_optuna

    require_optuna()
    backend = backend_of(args)
    out = out_dir(args.out)
    settings = TuneSettings(budget=args.budget, n_train=args.train_runs, n_test=args.test_seeds,
                            t_final=args.t_final, seed=args.seed)  # fmt: skip
    setup = {"command": "tune", "target": args.target, "estimators": args.estimator,
             "budget": args.budget, "train_runs": args.train_runs,
             "test_seeds": args.test_seeds, "t_final": args.t_final, "seed": args.seed}  # fmt: skip
    with recording(out, setup) as written:
        result = run_tune(
            args.target, kinds=args.estimator, settings=settings, out=out, resume=args.resume,
            jobs=args.jobs, backend=backend, progress=progress("tune", "kinds"),
        )  # fmt: skip
        paths = write_tune(result, out)
        written += paths.values()
    print(f"{result.case}: fault RMSE max (worst channel, worst run); training / test / default")
    for r in result.rows:
        what = r["reason"] if r["status"] != "ok" else f"{r['trials']} trials, {r['params']}"
        line = (
            f"  {r['kind']:<12} {_num(r['train_fault_rmse_max']):<10} "
            f"{_num(r['test_fault_rmse_max']):<10} {_num(r['default_test_fault_rmse_max']):<10} "
            f"{r['status']:<16} "
        )
        print(line + textwrap.shorten(str(what), width=max(20, 118 - len(line))))
    for line in summary_lines(result):
        print(line)
    print(f"wrote {paths['csv']}, {paths['json']} and {paths['html']} "
          f"({result.wall_time_s:.1f} s wall)")  # fmt: skip
    emit(args, {"case": result.case, "rows": result.rows, "files": list(paths.values())})
    return 0
