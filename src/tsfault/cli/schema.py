"""``tsfault schema``, ``tsfault examples`` and ``tsfault new``: what a TOML file may say, the
shipped example files, and a file of one's own started from one of them."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import NoReturn

from tsfault.errors import UsageError

EXAMPLES = {
    "schema": (
        "tsfault schema",
        "tsfault schema plant",
        "tsfault schema estimator",
        "tsfault schema --format json",
    ),
    "examples": ("tsfault examples", "tsfault examples --json"),
    "new": ("tsfault new mycart --from pendulum", "tsfault new tank --from tanks --out plants"),
}


def register(sub) -> None:
    s = sub.add_parser("schema", help="the tables and keys of a TOML configuration")
    s.add_argument("table", nargs="?", help="one table (plant, ts, fault, estimator, ...)")
    s.add_argument(
        "--format", choices=("text", "markdown", "json"), default="text",
        help="text (default), the docs' Markdown reference, or the JSON Schema for editors",
    )  # fmt: skip
    s.add_argument(
        "--json", action="store_true",
        help="machine-readable: the table's keys as JSON (without TABLE: the JSON Schema)",
    )  # fmt: skip
    s.set_defaults(fn=schema)

    e = sub.add_parser("examples", help="list the example configurations shipped with tsfault")
    e.add_argument("--json", action="store_true", help="print the list as JSON")
    e.set_defaults(fn=list_examples)

    n = sub.add_parser("new", help="write NAME.toml, a commented starting file from an example")
    n.add_argument("name", help="the new file's name (NAME.toml; a path is accepted)")
    n.add_argument(
        "--from", dest="source", default="pendulum", metavar="EXAMPLE",
        help="the example to start from: a name of `tsfault examples` or an alias (pendulum, "
        "motor, tanks, pmsm, ...; default pendulum)",
    )  # fmt: skip
    n.add_argument("--out", metavar="DIR", default=".", help="folder to write to (default .)")
    n.add_argument("--force", action="store_true", help="replace an existing file")
    n.add_argument("--json", action="store_true", help='print {"wrote": PATH} as JSON')
    n.set_defaults(fn=new)


def schema(args: argparse.Namespace) -> int:
    from tsfault.config import schema_docs

    if args.json and args.table:
        try:
            data = schema_docs.table_data(args.table)
        except KeyError:
            _unknown_table(args.table)
        print(json.dumps(data, indent=1, ensure_ascii=False))
        return 0
    if args.format == "json" or args.json:
        if args.table:
            raise UsageError("--format json prints the whole schema; leave out the table")
        sys.stdout.write(schema_docs.json_schema_text())
        return 0
    if args.format == "markdown":
        sys.stdout.write(schema_docs.reference_markdown())
        return 0
    if not args.table:
        print(schema_docs.overview_text())
        return 0
    try:
        print(schema_docs.table_text(args.table))
    except KeyError:
        _unknown_table(args.table)
    return 0


def _unknown_table(name: str) -> NoReturn:
    import difflib

    from tsfault.config.schema import tables

    known = list(tables())
    close = difflib.get_close_matches(name.strip("[]"), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise UsageError(f"no table {name!r}{hint}; the tables: {', '.join(known)}") from None


def list_examples(args: argparse.Namespace) -> int:
    from tsfault.config.examples import examples

    items = examples()
    if args.json:
        rows = [
            {"name": e.name, "aliases": list(e.aliases), "description": e.description,
             "path": str(e.path)}
            for e in items
        ]  # fmt: skip
        print(json.dumps(rows, indent=1, ensure_ascii=False))
        return 0
    width = max(len(e.name) for e in items)
    for e in items:
        alias = f" (alias {', '.join(e.aliases)})" if e.aliases else ""
        print(f"{e.name:<{width}}  {e.description}{alias}")
    print(
        "\nRun one by name (tsfault run pendulum_affine_s2ts), or start your own file from one "
        "(tsfault new mycart --from pendulum)."
    )
    return 0


def new(args: argparse.Namespace) -> int:
    from tsfault.config.examples import starter
    from tsfault.files import atomic_write

    name = Path(args.name)
    stem = name.stem if name.suffix == ".toml" else name.name
    if not stem or not stem.replace("-", "_").isidentifier():
        raise UsageError(
            f"NAME {args.name!r}: expected a plain name such as mycart (letters, digits, _ and "
            "-), written to NAME.toml"
        )
    target = Path(args.out) / name.parent / f"{stem}.toml"
    if target.exists() and not args.force:
        raise UsageError(f"{target} exists; choose another NAME, or replace it with --force")
    text = starter(stem, args.source)
    atomic_write(target, [text])
    if args.json:
        print(json.dumps({"wrote": str(target), "from": args.source}))
        return 0
    print(f"wrote {target}")
    print(f"next: tsfault check {target}")
    return 0
