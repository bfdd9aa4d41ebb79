"""The options several commands share: the run options of ``simulate`` and ``run``, ``--json``,
``--format``, the fault-tolerant-control options, ``--resume`` and ``--jobs``."""

from __future__ import annotations

import argparse
import os

from tsfault.cli.argtypes import float_list, nonnegative_float, positive_float, positive_int, seed
from tsfault.errors import UsageError

#: The help of a command's target argument.
TARGET_HELP = (
    "built-in case name (see `tsfault cases`), a .toml configuration, or the name of a shipped "
    "example (see `tsfault examples`)"
)


def add_run_options(parser: argparse.ArgumentParser, *, what: str) -> None:
    """The options that ``simulate`` and ``run`` share; ``what`` says what they override."""
    parser.add_argument("--out", metavar="DIR", help="folder for metrics.json and trajectory.csv")
    parser.add_argument("--dt", type=positive_float, metavar="S", help=f"fixed step [s] ({what})")
    parser.add_argument("--t-final", type=positive_float, metavar="S", help=f"horizon [s] ({what})")
    parser.add_argument("--seed", type=seed, help=f"seed of the noise generator ({what})")
    parser.add_argument(
        "--method", choices=("euler", "rk4", "radau"), help=f"integration method ({what})"
    )
    parser.add_argument(
        "--every",
        type=positive_int,
        metavar="N",
        help="write every N-th sample to trajectory.csv (default: the smallest N that gives "
        "at most 10000 rows; 1 writes every sample)",
    )
    parser.add_argument(
        "--allow-partial-step",
        action="store_true",
        help="accept a dt that does not divide t_final (the run ends at the last whole step)",
    )
    parser.add_argument(
        "--noise-power",
        type=nonnegative_float,
        metavar="P",
        help="band-limited white noise power on every state, replacing the case's noise "
        "(Simulink convention: variance = P / sample time; sample time 1 ms)",
    )
    parser.add_argument(
        "--tau", type=positive_float, metavar="S", help="derivative-filter time constant [s] (45)"
    )
    parser.add_argument(
        "--plot",
        action="store_true",
        help="also draw the fault estimate, the state errors and the states into --out",
    )
    add_format(parser)
    add_json(parser)
    add_ftc_options(parser)


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the metrics as JSON on stdout (the file messages go to stderr)",
    )


def add_json_record(parser: argparse.ArgumentParser) -> None:
    """``--json``: the command's result as one JSON object on stdout, its text on stderr
    (:func:`tsfault.cli.output.emit`; :func:`tsfault.cli.app.main` prints it)."""
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the result as one JSON object on stdout (the text goes to stderr)",
    )
    parser.set_defaults(json_capture=True)


def add_format(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--format", choices=("png", "svg", "pdf"), default="png", help="figure format (png)"
    )


def add_ftc_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ftc",
        choices=("on", "at-detection"),
        help="fault-tolerant control: compensate u = u_nom - μ̂, always or from each channel's "
        "alarm; metrics.json gains the tracking error without the fault, uncompensated and "
        "compensated (docs/ftc.md)",
    )
    parser.add_argument(
        "--ftc-threshold",
        type=float_list,
        help="alarm level of |μ̂| per input, comma-separated (fault units), for --ftc "
        "at-detection (default: calibrated from fault-free runs)",
    )
    parser.add_argument(
        "--ftc-hold", type=nonnegative_float, default=0.0,
        help="seconds |μ̂| must stay above the threshold before compensation starts (default 0)",
    )  # fmt: skip
    parser.add_argument(
        "--ftc-false-alarm-rate", type=positive_float, default=10.0,
        help="at-detection without --ftc-threshold: thresholds from fault-free runs for this "
        "false-alarm rate, alarms per hour (default 10)",
    )  # fmt: skip
    parser.add_argument(
        "--ftc-runs", type=positive_int, default=100,
        help="fault-free runs for that calibration (default 100)",
    )  # fmt: skip
    parser.add_argument(
        "--ftc-tau", type=nonnegative_float,
        help="time constant (s) of the compensation's low-pass filter (default: 0, or twice the "
        "derivative estimator's lag for inverse-system estimators)",
    )  # fmt: skip


def ftc_request(args: argparse.Namespace):
    """The FTC request of the ``--ftc*`` options, or ``None``."""
    if args.ftc is None:
        if args.ftc_threshold is not None or args.ftc_tau is not None or args.ftc_hold:
            raise UsageError(
                "--ftc-threshold, --ftc-hold and --ftc-tau need --ftc on or --ftc at-detection"
            )
        return None
    from tsfault.control.ftc import FTC

    thr = None if args.ftc_threshold is None else tuple(args.ftc_threshold)
    calibrate = args.ftc == "at-detection" and thr is None
    return FTC(args.ftc, thr, args.ftc_hold, args.ftc_tau, calibrate=calibrate,
               rate_per_h=args.ftc_false_alarm_rate, runs=args.ftc_runs)  # fmt: skip


def add_resume(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the study in --out: skip the runs it finished (same options needed); "
        "the table is the same as an uninterrupted study's",
    )


def add_jobs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--jobs",
        type=positive_int,
        default=min(2, os.cpu_count() or 1),
        help="worker processes (default: min(2, CPUs))",
    )


def add_backend(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--scheduler``: where a study's runs execute."""
    parser.add_argument(
        "--backend",
        choices=("local", "dask", "dask-local"),
        default="local",
        help="where the runs execute: local, --jobs processes of this machine (default); "
        "dask-local, a Dask cluster of --jobs worker processes started here; dask, the Dask "
        "cluster of --scheduler (extra tsfault[dask]; the same table on every backend)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="the Dask scheduler of --backend dask, e.g. tcp://host:8786 (docs: Studies on a "
        "cluster)",
    )


def backend_of(args: argparse.Namespace):
    """The :class:`tsfault.app.parallel.Backend` of ``--backend`` and ``--scheduler``."""
    from tsfault.app.parallel import Backend

    backend = Backend(args.backend, args.scheduler)
    if backend.kind != "local":  # a missing extra is said before any work
        from tsfault.app.dask_backend import require

        require()
    return backend
