"""``tsfault export``: a case's or configuration's estimator as a dependency-free C99 module."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsfault.cli.options import TARGET_HELP, add_json_record
from tsfault.errors import UsageError

EXAMPLES = {
    "export": (
        "tsfault export ex2-s2 --lang c --out out/ex2-c --check",
        "tsfault export examples/dc_motor_s2.toml --lang c --out dc_c --precision float",
    ),
}


def register(sub) -> None:
    e = sub.add_parser(
        "export", help="write the estimator as a C99 module with a CSV driver (and check it)"
    )
    e.add_argument("case", help=f"{TARGET_HELP}: whose estimator is exported")
    e.add_argument("--lang", choices=("c",), default="c", help="target language (C99)")
    e.add_argument("--out", metavar="DIR", required=True, help="folder for the generated files")
    e.add_argument(
        "--precision", choices=("double", "float"), default="double", help="floating type"
    )
    e.add_argument(
        "--name", help="C name of the module (prefix of every symbol; default from the case)"
    )
    e.add_argument(
        "--method", choices=("euler", "rk4"), help="integration (default: the case's)"
    )
    e.add_argument(
        "--check",
        action="store_true",
        help="compile with cc, run the driver on the case's own closed-loop log and compare "
        "x̂ and μ̂ with OnlineEstimator sample by sample",
    )
    e.add_argument(
        "--check-samples", type=int, default=None, metavar="N",
        help="compare on the first N samples of the log (default: all)",
    )  # fmt: skip
    add_json_record(e)
    e.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.app.resolve import resolve
    from tsfault.cli.output import emit, out_dir
    from tsfault.export import c_identifier, check_export, export_setup, write_export
    from tsfault.files import atomic_write

    out = out_dir(args.out)
    assert out is not None
    target = resolve(args.case)
    name = args.name or c_identifier(Path(target.name).stem)
    if c_identifier(name) != name:
        raise UsageError(f"--name {name!r} is not a C identifier (letters, digits, _)")
    if args.check_samples is not None and args.check_samples < 1:
        raise UsageError(f"--check-samples {args.check_samples}: expected at least 1")
    setup = target.setup()
    export, plan = export_setup(
        setup, name=name, source=target.name, precision=args.precision, method=args.method
    )
    for note in export.notes:
        print(f"tsfault: note: {note}", file=sys.stderr)
    paths = write_export(export, out)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    print(
        f"{name}: {export.flops.arith} flops per step (worst case: + - * /), "
        f"{export.flops.calls} elementary function calls; precision {export.precision}, "
        f"sample time {plan.dt:g} s, {plan.method}"
    )
    record = {
        "name": name, "files": [str(p) for p in paths], "precision": export.precision,
        "sample_time_s": plan.dt, "method": plan.method, "flops_per_step": export.flops.arith,
        "calls_per_step": export.flops.calls, "notes": list(export.notes),
    }  # fmt: skip
    status = 0
    if args.check:
        result = check_export(export, plan, out, n_max=args.check_samples)
        print(f"check: {result.text()}")
        record["check"] = {
            "samples": result.n, "xhat_max_rel_error": result.xhat_rel,
            "muhat_max_rel_error": result.muhat_rel, "same_bits": result.same_bits,
            "compiler": result.compiler, "diverged": result.diverged,
        }  # fmt: skip
        readme = out / "README.md"
        atomic_write(readme, [readme.read_text(encoding="utf-8"), _check_section(result, args)])
        if args.precision == "double" and result.worst > 1e-12:
            print("check: FAILED: the C differs from Python by more than 1e-12", file=sys.stderr)
            status = 1
    emit(args, record)
    return status


def _check_section(result, args: argparse.Namespace) -> str:
    """The README's record of ``--check``: the comparison with Python's double precision."""
    return (
        f"\n## Check\n\n`tsfault export --check` ({args.precision}): the driver on the case's "
        f"own closed-loop log against OnlineEstimator (double precision), sample by sample: "
        f"{result.text()}.\n"
    )
