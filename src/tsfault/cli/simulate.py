"""``tsfault simulate``, ``run`` and ``plot``: one run of a built-in case or a TOML file, and
the figures of a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsfault.cli.options import TARGET_HELP, add_format, add_json, add_run_options, ftc_request
from tsfault.cli.output import diverged_status, out_dir, report, wrote
from tsfault.errors import UsageError

EXAMPLES = {
    "simulate": (
        "tsfault simulate ex2-s2 --out out/ex2",
        "tsfault simulate ex1-constant-s1 --dt 1e-4 --t-final 10 --method rk4 --json",
        "tsfault simulate ex2-s2 --noise-power 1e-5 --tau 0.02 --every 1 --out out/full",
    ),
    "run": (  # the same command under its second name
        "tsfault run examples/mass_spring_damper_s2.toml --out out/msd --json",
        "tsfault run examples/paper_example2_s2.toml --out out/r --plot",
    ),
    "plot": ("tsfault plot out/ex2", "tsfault plot out/ex2 --format svg --out out/figs"),
}


def register(sub) -> None:
    # ``run`` is the same command under a second name (a TOML plant or a case, as simulate)
    s = sub.add_parser(
        "simulate",
        aliases=["run"],
        help="run one built-in case or TOML configuration (also: tsfault run)",
    )
    s.add_argument("case", help=TARGET_HELP)
    add_run_options(s, what="default: the case's or the file's [simulation]")
    s.set_defaults(fn=simulate_target)

    f = sub.add_parser(
        "plot",
        help="draw the figures of a run folder (fault estimate, state errors, states), or of a "
        "montecarlo or sweep folder",
    )
    f.add_argument("run", help="a folder written by simulate, run, estimate, montecarlo or sweep")
    f.add_argument("--out", metavar="DIR", help="folder for the figures (default: the run folder)")
    f.add_argument(
        "--force", action="store_true",
        help="draw a folder whose manifest says it is unfinished or changed (with a warning)",
    )  # fmt: skip
    add_format(f)
    add_json(f)
    f.set_defaults(fn=plot)


def simulate_target(args: argparse.Namespace) -> int:
    """``simulate`` (and its other name, ``run``): one run of a built-in case or a TOML file
    (:func:`tsfault.app.run.run`), its metrics printed and its files written."""
    from tsfault.app.run import plain, run

    out = out_dir(args.out)
    if args.plot and out is None:
        raise UsageError("--plot writes its figures into the run folder: give --out DIR")
    overrides = {
        "dt": args.dt, "t_final": args.t_final, "seed": args.seed, "method": args.method,
        "noise_power": args.noise_power, "tau": args.tau,
        "allow_partial_step": args.allow_partial_step or None,
    }  # fmt: skip
    done = run(args.case, warn=False, ftc=ftc_request(args), **overrides)
    if out is not None:
        done.save(out, every=args.every, figures=args.plot, fmt=args.format)
    metrics = plain(done.metrics)
    report(metrics, out, args.every, as_json=args.json)
    if out is not None and args.plot:
        from tsfault.io.run_folder import read_manifest

        files = [out / f for f in read_manifest(out)["files"] if f.endswith(f".{args.format}")]
        wrote([f for f in files if f.name != "ftc.png"], as_json=args.json)
    for text in done.warnings:
        print(f"tsfault: warning: {text}", file=sys.stderr)
    return diverged_status([metrics], "runs")


def plot(args: argparse.Namespace) -> int:
    from tsfault.errors import RunFolderError
    from tsfault.io.run_folder import read_manifest
    from tsfault.plots.run import load_run, write_figures

    try:  # an unfinished or changed folder may hold files of two runs
        read_manifest(Path(args.run))
    except RunFolderError as exc:
        if not args.force:
            raise RunFolderError(f"{exc} (tsfault plot --force draws it anyway)") from None
        print(f"tsfault: warning: {exc}; drawing it anyway (--force)", file=sys.stderr)
    result, metrics = load_run(Path(args.run))
    out = Path(args.out) if args.out else Path(args.run)
    title = str(metrics.get("case") or Path(args.run).name)
    paths = write_figures(result, out, title=title, fmt=args.format, units=metrics.get("units"))
    wrote(paths, as_json=False)
    return 0
