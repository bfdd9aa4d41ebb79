"""``tsfault check`` and ``tsfault design``: what a configuration says, and the gains with
their certificate."""

from __future__ import annotations

import argparse
from pathlib import Path

from tsfault.cli.options import TARGET_HELP

EXAMPLES = {
    "check": ("tsfault check examples/mass_spring_damper_s2.toml",),
    "design": ("tsfault design ex2-s2-paper-gains", "tsfault design my_plant.toml"),
}


def register(sub) -> None:
    k = sub.add_parser("check", help="validate a TOML configuration and print what it says")
    k.add_argument("config", help="path of the .toml file")
    k.set_defaults(fn=check)

    d = sub.add_parser(
        "design", help="print the observer gains and their certificate (case or TOML file)"
    )
    d.add_argument("case", help=TARGET_HELP)
    d.set_defaults(fn=design)


def check(args: argparse.Namespace) -> int:
    from tsfault.config import check_report

    print(check_report(Path(args.config)))
    return 0


def design(args: argparse.Namespace) -> int:
    from tsfault.resolve import resolve

    print(resolve(args.case).design_text())
    return 0
