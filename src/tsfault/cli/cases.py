"""``tsfault cases``: the built-in cases, one per line."""

from __future__ import annotations

import argparse

EXAMPLES = {"cases": ("tsfault cases", "tsfault cases | grep ex2")}


def register(sub) -> None:
    c = sub.add_parser("cases", help="list the built-in cases")
    c.set_defaults(fn=run)


def run(args: argparse.Namespace) -> int:
    from tsfault.app.case_registry import all_cases

    cases = all_cases()
    width = max(len(c.name) for c in cases)
    for c in cases:
        print(f"{c.name:<{width}}  {c.description}")
    from tsfault.cli.output import emit

    keys = ("name", "description", "example", "diverges")
    emit(args, {"cases": [{k: getattr(c, k) for k in keys} for c in cases]})
    return 0
