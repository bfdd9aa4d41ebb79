"""``tsfault simulate``, ``run`` and ``plot``: one run of a built-in case or a TOML file, and
the figures of a run folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsfault.cli.options import TARGET_HELP, add_format, add_run_options, ftc_request
from tsfault.cli.output import diverged_status, out_dir, report, wrote
from tsfault.errors import UsageError

EXAMPLES = {
    "simulate": (
        "tsfault simulate ex2-s2 --out out/ex2",
        "tsfault simulate ex1-constant-s1 --dt 1e-4 --t-final 10 --method rk4 --json",
        "tsfault simulate ex2-s2 --noise-power 1e-5 --tau 0.02 --every 1 --out out/full",
        "tsfault simulate examples/paper_example2_s2.toml --out out/r --plot",
    ),
    "run": (
        "tsfault run examples/mass_spring_damper_s2.toml --out out/msd --json",
        "tsfault run examples/mass_spring_damper_s2.toml --out out/msd --plot --every 1",
    ),
    "plot": ("tsfault plot out/ex2", "tsfault plot out/ex2 --format svg --out out/figs"),
}


def register(sub) -> None:
    s = sub.add_parser("simulate", help="run one built-in case or TOML configuration")
    s.add_argument("case", help=TARGET_HELP)
    add_run_options(s, what="default: the case's")
    s.set_defaults(fn=lambda args: simulate_target(args, args.case))

    g = sub.add_parser("run", help="run a TOML configuration (your own plant) or a case")
    g.add_argument(
        "config", help="path of the .toml file, a shipped example's name (tsfault examples) or a "
        "built-in case"
    )
    add_run_options(g, what="overrides [simulation]")
    g.set_defaults(fn=lambda args: simulate_target(args, args.config))

    f = sub.add_parser(
        "plot", help="draw the figures of a run folder (fault estimate, state errors, states)"
    )
    f.add_argument("run", help="a folder written by simulate, run or estimate --out")
    f.add_argument("--out", metavar="DIR", help="folder for the figures (default: the run folder)")
    f.add_argument(
        "--force", action="store_true",
        help="draw a folder whose manifest says it is unfinished or changed (with a warning)",
    )  # fmt: skip
    add_format(f)
    f.set_defaults(fn=plot)


def simulate_target(args: argparse.Namespace, target: str) -> int:
    """``simulate`` and ``run``: the same options on a built-in case or a TOML file."""
    metrics = run_target(
        target,
        out_dir(args.out),
        dt=args.dt,
        t_final=args.t_final,
        seed=args.seed,
        method=args.method,
        every=args.every,
        noise_power=args.noise_power,
        tau=args.tau,
        ftc=ftc_request(args),
        plot=args.format if args.plot else None,
        allow_partial_step=args.allow_partial_step or None,
        as_json=args.json,
    )
    return diverged_status([metrics], "runs")


def run_target(
    spec: str,
    out: Path | None,
    *,
    every: int | None = None,
    ftc=None,
    plot: str | None = None,
    as_json: bool = False,
    **overrides,
) -> dict:
    """Simulate a built-in case or a TOML configuration (:mod:`tsfault.app.resolve`), print and
    write its metrics and trajectory."""
    from tsfault.app.resolve import resolve
    from tsfault.app.runner import run_setup, write_run

    if plot is not None and out is None:
        raise UsageError("--plot writes its figures into the run folder: give --out DIR")
    target = resolve(spec)
    setup, name = target.setup(**overrides), target.name
    for text in target.warnings():
        print(f"tsfault: warning: {text}", file=sys.stderr)
    result, metrics = run_setup(setup, case=name, ftc=ftc)
    warning = quality_warning(metrics, setup, spec, ftc=ftc)
    paths: list[Path] = []

    def figures(folder: Path) -> list[Path]:  # --plot: into the folder, before its manifest
        from tsfault.plots.run import write_figures

        units = metrics.get("units")
        paths.extend(write_figures(result, folder, title=name, fmt=plot, units=units))
        return paths

    if out is not None:
        write_run(result, metrics, out, every=every, also=figures if plot is not None else None)
    report(metrics, out, every, as_json=as_json)
    if paths:
        wrote(paths, as_json=as_json)
    if warning is not None:
        print(f"tsfault: warning: {warning}", file=sys.stderr)
    return metrics


def quality_warning(metrics: dict, setup, spec: str, *, ftc=None) -> str | None:
    """On a ``poor`` or ``useless`` run: add ``noise_gain`` (the estimator's noise gain along
    this run, :func:`tsfault.analysis.noise_gain.noise_gain`) to ``metrics`` and return the
    warning, which names it and the tune command; else None."""
    from tsfault.analysis.quality import warning_text

    if metrics.get("quality") not in ("poor", "useless"):
        return None
    noise = None
    if ftc is None and getattr(setup, "ftc", None) is None:
        from tsfault.analysis.noise_gain import noise_gain

        noise = noise_gain(setup).as_dict()
        metrics["noise_gain"] = noise
    return warning_text(metrics, spec, noise)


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
