"""``tsfault simulate``, ``run`` and ``plot``: one run of a built-in case or a TOML file, and
the figures of a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsfault.cli.options import (
    TARGET_HELP,
    add_format,
    add_json_record,
    add_run_options,
    ftc_request,
)
from tsfault.cli.output import diverged_status, emit, out_dir, report, wrote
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
    add_json_record(f)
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


#: The result file of a study's folder and the figure ``tsfault plot`` draws from it.
STUDY_FILES = {"montecarlo.json": "montecarlo", "sweep.json": "sweep"}


def plot(args: argparse.Namespace) -> int:
    """``tsfault plot DIR``: the figures of a run folder, or of a montecarlo or sweep folder
    (the distribution of the fault RMSE, the map over noise power and τ)."""
    from tsfault.errors import RunFolderError
    from tsfault.io.run_folder import read_manifest

    folder = Path(args.run)
    try:  # an unfinished or changed folder may hold files of two runs
        read_manifest(folder)
    except RunFolderError as exc:
        if not args.force:
            raise RunFolderError(f"{exc} (tsfault plot --force draws it anyway)") from None
        print(f"tsfault: warning: {exc}; drawing it anyway (--force)", file=sys.stderr)
    out = Path(args.out) if args.out else folder
    study = next((f for f in STUDY_FILES if (folder / f).is_file()), None)
    if study is not None:
        paths = [_plot_study(folder / study, out, args.format)]
    else:
        from tsfault.plots.run import load_run, write_figures

        result, metrics = load_run(folder)
        title = str(metrics.get("case") or folder.name)
        units = metrics.get("units")
        paths = write_figures(result, out, title=title, fmt=args.format, units=units)
    wrote(paths, as_json=False)
    emit(args, {"wrote": paths})
    return 0


def _plot_study(path: Path, out: Path, fmt: str) -> Path:
    """The figure of a study's result file (``montecarlo.json``: its ``runs``; ``sweep.json``:
    a list of runs) into ``out``."""
    import json

    from tsfault.errors import DataFileError
    from tsfault.plots.studies import plot_montecarlo, plot_sweep

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise DataFileError(f"{path}: not a study file of tsfault ({exc})") from None
    kind = STUDY_FILES[path.name]
    rows = data.get("runs") if isinstance(data, dict) else data
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise DataFileError(f"{path}: no runs to draw")
    draw = plot_montecarlo if kind == "montecarlo" else plot_sweep
    return draw(rows, out / f"{kind}.{fmt}")
