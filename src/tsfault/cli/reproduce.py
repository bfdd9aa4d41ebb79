"""``tsfault reproduce``: the paper's cases, the claims table and the report."""

from __future__ import annotations

import argparse
import sys

from tsfault.cli.argtypes import positive_int
from tsfault.cli.options import add_jobs
from tsfault.cli.output import diverged_status, emit, fmt, out_dir, progress
from tsfault.errors import TsfaultError

EXAMPLES = {
    "reproduce": (
        "tsfault reproduce --out out/reproduce",
        "tsfault reproduce --case ex2-s2 --case ex2-s2-noise --out out/two",
        "tsfault reproduce --bench",
    ),
}


def register(sub) -> None:
    r = sub.add_parser("reproduce", help="run the paper's cases and write the results")
    r.add_argument("--out", default="out/reproduce", help="output folder (default out/reproduce)")
    r.add_argument("--case", action="append", help="run only this case (repeatable)")
    r.add_argument(
        "--every",
        type=positive_int,
        default=10,
        help="write every N-th sample to each trajectory.csv (default 10: 1 ms at dt = 1e-4)",
    )
    r.add_argument(
        "--bench",
        action="store_true",
        help="also run tsfault bench on the paper's examples (OUT/bench/) and add its section "
        "to the report (about 30 s more with an empty kernel cache)",
    )
    r.add_argument(
        "--resume",
        action="store_true",
        help="keep the cases OUT holds finished (same --every) and run the others",
    )
    r.add_argument(
        "--tuned", metavar="TUNE_JSON", default="stored",
        help="the tune.json of `tsfault tune ex2-s2-noise` for the claim's 'tuned' column "
        "(default: the tuning stored with tsfault; 'none': no column entry)",
    )  # fmt: skip
    add_jobs(r)
    r.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.report.reproduction import reproduce

    rep = reproduce(
        out_dir(args.out),
        cases=args.case,
        every=args.every,
        progress=progress("reproduce", "cases"),
        jobs=args.jobs,
        bench=args.bench,
        resume=args.resume,
        tuned=None if args.tuned == "none" else args.tuned,
    )
    for m in rep.summary:
        status = m["status"] if not m["diverged"] else f"diverged at {m['diverged_at']:.4g} s"
        print(
            f"{m['case']:<32} fault rmse {fmt(m['fault_rmse']):<22} "
            f"state rmse {fmt(m['state_rmse']):<40} {status}"
        )
    print()
    for c in rep.claims:
        print(f"[{c.verdict}] {c.source}: {c.claim}")
    k = rep.kernels
    if k:
        print(f"\nkernels: {k['compiled']} compiled ({k['compile_s']:.1f} s of numba compilation, "
              f"all workers), {k['loaded']} loaded from the cache")  # fmt: skip
    print(f"\nwrote {rep.out / 'summary.json'} ({len(rep.summary)} cases) and {rep.report}")
    if rep.bench is not None:
        print(
            f"bench: {rep.out / 'bench' / 'leaderboard.html'} ({len(rep.bench.rows)} rows, "
            f"{rep.bench.wall_time_s:.1f} s wall)"
        )
    emit(args, {"summary": rep.summary, "report": rep.report,
                "claims": [{"verdict": c.verdict, "source": c.source, "claim": c.claim}
                           for c in rep.claims]})  # fmt: skip
    return status_of(rep.summary)


def status_of(summary: list[dict]) -> int:
    """0 when every case that diverged is one whose divergence is the reproduction's finding
    (``Case.diverges``: the published strategy-1 setting, …), else :data:`DIVERGED`."""
    from tsfault.app.case_registry import get_case

    def expected(name: str) -> bool:
        try:
            return get_case(name).diverges
        except TsfaultError:
            return False

    found = [m["case"] for m in summary if m.get("diverged") and expected(m["case"])]
    if found:
        print(f"tsfault: {len(found)} case(s) diverged as the reproduction finds they do "
              f"(see the claims): {', '.join(found)}", file=sys.stderr)  # fmt: skip
    return diverged_status([m for m in summary if m["case"] not in found], "cases")
