"""``tsfault sweep`` and ``tsfault montecarlo``: studies over many runs of one case."""

from __future__ import annotations

import argparse
from pathlib import Path

from tsfault.app.parallel import reuse_freed_memory
from tsfault.cli.argtypes import float_list, name_value, nonnegative_float, positive_int, seed
from tsfault.cli.argtypes import spread as spread_arg
from tsfault.cli.options import (
    TARGET_HELP,
    add_backend,
    add_jobs,
    add_json_record,
    add_resume,
    backend_of,
)
from tsfault.cli.output import (
    channel_units,
    diverged_count_status,
    diverged_status,
    emit,
    keyed,
    out_dir,
    progress,
    recording,
    store,
    with_units,
)

EXAMPLES = {
    "sweep": ("tsfault sweep ex2-s2 --noise-power 0,1e-5,1e-3 --tau 0.001,0.005,0.02 --seeds 3",),
    "montecarlo": (
        "tsfault montecarlo ex1-constant-s2-noise --runs 200 --x0-spread 0.05 --out out/mc",
        "tsfault montecarlo ex2-s2 --runs 100 --param-spread m2=0.1",
        "tsfault montecarlo ex1-constant-s2-noise --runs 10000 --backend dask "
        "--scheduler tcp://head:8786 --out out/mc10k",
    ),
}


def register(sub) -> None:
    w = sub.add_parser("sweep", help="fault RMSE over a grid of noise power and filter tau")
    w.add_argument("case", help=TARGET_HELP)
    w.add_argument(
        "--noise-power",
        type=float_list,
        default=[0.0, 1e-5, 1e-3],
        help="comma-separated noise powers (default 0,1e-5,1e-3)",
    )
    w.add_argument(
        "--tau",
        type=float_list,
        default=[0.001, 0.005, 0.02],
        help="comma-separated filter time constants [s] (default 0.001,0.005,0.02)",
    )
    w.add_argument("--seeds", type=positive_int, default=1, help="seeds per point (default 1)")
    add_jobs(w)
    add_backend(w)
    w.add_argument("--out", help="folder for sweep.json (and runs.sqlite, the finished runs)")
    add_resume(w)
    add_json_record(w)
    w.set_defaults(fn=sweep)

    mc = sub.add_parser("montecarlo", help="fault RMSE statistics over noise and x0 draws")
    mc.add_argument("case", help=TARGET_HELP)
    mc.add_argument("--runs", type=positive_int, default=100, help="number of runs (100)")
    mc.add_argument("--noise-power", type=nonnegative_float, help="replace the case's noise")
    mc.add_argument(
        "--x0-spread",
        type=spread_arg,
        default=None,
        help="draw x0 uniformly within +- this of the case's x0, in the units of each state: "
        "one number for every state, one per state (0.1,0.5) or by name (x1=0.1,x2=0.5); "
        "default: the file's [simulation] x0_spread, else 0",
    )
    mc.add_argument(
        "--param-spread",
        type=name_value,
        action="append",
        metavar="NAME=REL",
        help="draw the plant parameter NAME within +- REL of nominal (repeatable); the "
        "estimator keeps the nominal model",
    )
    mc.add_argument("--seed", type=seed, default=0, help="seed of the draws (default 0)")
    add_jobs(mc)
    add_backend(mc)
    mc.add_argument("--out", help="folder for montecarlo.json (and runs.sqlite, the finished runs)")
    add_resume(mc)
    add_json_record(mc)
    mc.set_defaults(fn=montecarlo)


def sweep(args: argparse.Namespace) -> int:
    from tsfault.analysis.studies import grid_cells
    from tsfault.app.studies import grid_table, noise_tau_grid
    from tsfault.io.trajectory import write_json_rows

    reuse_freed_memory()  # the first run, or all with --jobs 1, run in this process
    backend = backend_of(args)
    out = out_dir(args.out)
    setup = {"command": "sweep", "case": args.case, "noise_power": args.noise_power}
    setup |= {"tau": args.tau, "seeds": args.seeds}
    with store(args, out, setup) as runs, recording(out, keyed(setup, runs)) as written:
        rows = noise_tau_grid(
            args.case,
            noise_powers=args.noise_power,
            taus=args.tau,
            seeds=range(args.seeds),
            jobs=args.jobs,
            progress=progress("sweep", "runs"),
            store=runs,
            backend=backend,
        )
        figure = None
        if out is not None:
            from tsfault.plots.studies import plot_sweep

            written.append(write_json_rows(rows, out / "sweep.json"))
            figure = plot_sweep(rows, out / "sweep.png")
            written.append(figure)
        lo, hi = rows[0]["eval_window"]
        table, status = grid_table(rows), diverged_status(rows, "runs")
        cells = grid_cells(rows) if args.json else None
    print(f"case {args.case}: fault RMSE on [{lo:g}, {hi:g}] s (mean over {args.seeds} seed(s))")
    print(table)
    if out is not None:
        print(f"wrote {out / 'sweep.json'} and {figure}")
    files = [] if out is None else [out / "sweep.json", figure]
    emit(args, {"case": args.case, "eval_window": [lo, hi], "seeds": args.seeds,
                "cells": cells, "files": files})  # fmt: skip
    return status


def montecarlo(args: argparse.Namespace) -> int:
    from tsfault.app.studies import mc_statistics, monte_carlo
    from tsfault.io.trajectory import write_json_rows

    reuse_freed_memory()  # the first run, or all with --jobs 1, run in this process
    backend = backend_of(args)
    out = out_dir(args.out)
    spread = dict(args.param_spread or [])
    setup = {"command": "montecarlo", "case": args.case, "runs": args.runs, "seed": args.seed}
    setup |= {"noise_power": args.noise_power, "x0_spread": args.x0_spread, "spread": spread}
    with store(args, out, setup) as runs, recording(out, keyed(setup, runs)) as written:
        rows = monte_carlo(
            args.case,
            runs=args.runs,
            noise_power=args.noise_power,
            x0_spread=args.x0_spread,
            param_spread=spread,
            seed=args.seed,
            jobs=args.jobs,
            progress=progress("montecarlo", "runs"),
            store=runs,
            backend=backend,
        )
        st = mc_statistics(rows)  # the rows stream from the store: memory stays flat
        unit = _fault_unit(rows)
        files: list[Path] = []
        if out is not None:
            from tsfault.plots.studies import plot_montecarlo

            path = out / "montecarlo.json"
            written.append(write_json_rows(rows, path, head={"statistics": st}))
            written.append(plot_montecarlo(rows, out / "montecarlo.png"))
            files = [path, out / "montecarlo.png"]
    print(f"case {args.case}: {st['runs']} runs, {st['diverged']} diverged")
    if st["evaluated"]:
        for key in ("mean", "std", "p5", "p50", "p95"):
            print(f"  fault rmse {key:<4} {with_units(st.get('fault_rmse_' + key), unit)}")
    if out is not None:
        print(f"wrote {files[0]} and {files[1]} (the runs: {out / 'runs.sqlite'})")
    emit(args, {"case": args.case, "statistics": st, "files": files})
    return diverged_count_status(st["diverged"], st["runs"], "runs")


def _fault_unit(rows) -> list[str]:
    """The units of the fault channels, from the first row (its ``units`` and ``channels``)."""
    for r in rows:
        return channel_units(r, "inputs")
    return []
