"""``tsfault cache info|clear``: what tsfault keeps on disk to start fast, and removing it."""

from __future__ import annotations

import argparse

EXAMPLES = {
    "cache": (
        "tsfault cache info",
        "tsfault cache clear",
        "tsfault cache clear --kind runs",
    ),
}


def register(sub) -> None:
    c = sub.add_parser(
        "cache",
        help="show or clear the cache of compiled kernels, designs and prepared runs",
        description="tsfault keeps what it derived from a setup (the compiled time loop, "
        "certified gains, the prepared run of a case or TOML file) on disk, keyed by "
        "everything it depends on, so that the next command starts fast. An entry is never "
        "used for other inputs or other code; clearing it only costs time.",
    )
    what = c.add_subparsers(dest="action", required=True)
    what.add_parser("info", help="folders, files and sizes").set_defaults(fn=info)
    cl = what.add_parser("clear", help="remove the cached entries")
    cl.add_argument(
        "--kind", action="append", choices=("kernels", "designs", "runs"),
        help="remove only entries of this kind (repeatable; default all)",
    )  # fmt: skip
    cl.set_defaults(fn=clear)


def info(args: argparse.Namespace) -> int:
    from tsfault.cache import store

    for rec in store.info():
        state = "" if rec["enabled"] else "  (off)"
        print(
            f"{rec['kind']:<8} {rec['files']:>6} files {rec['bytes'] / 1e6:>9.1f} MB  "
            f"{rec['folder']}{state}"
        )
    return 0


def clear(args: argparse.Namespace) -> int:
    from tsfault.cache import store

    kinds = tuple(args.kind) if args.kind else store.KINDS
    removed = store.clear(kinds)
    print(f"removed {removed} files ({', '.join(kinds)})")
    return 0
