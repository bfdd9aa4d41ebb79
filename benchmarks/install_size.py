"""Disk use of each installed distribution of the running Python's environment.

Run it with the venv's own interpreter after ``python3 -m venv V && V/bin/pip install .``::

    V/bin/python benchmarks/install_size.py

For every distribution, the files its ``RECORD`` lists (pip adds the bytecode it compiles),
counted in allocated blocks as ``du`` counts them, and how much of that is bytecode (``.pyc``).
Prints a Markdown table, largest first, and the total.
"""

from __future__ import annotations

import importlib.metadata as metadata
import os

MIB = 2**20


def usage() -> list[tuple[int, int, str]]:
    """``(bytes, bytecode bytes, "name version")`` per installed distribution."""
    rows = []
    for dist in metadata.distributions():
        total = pyc = 0
        for f in dist.files or ():
            try:
                size = os.lstat(f.locate()).st_blocks * 512
            except OSError:
                continue
            total += size
            pyc += size if str(f).endswith(".pyc") else 0
        rows.append((total, pyc, f"{dist.metadata['Name']} {dist.version}"))
    return sorted(rows, reverse=True)


def main() -> None:
    rows = usage()
    print("| distribution | MiB | bytecode MiB |\n|---|---|---|")
    for total, pyc, name in rows:
        if total >= MIB:
            print(f"| {name} | {total / MIB:.0f} | {pyc / MIB:.0f} |")
    total, pyc = sum(r[0] for r in rows), sum(r[1] for r in rows)
    print(f"| all {len(rows)} distributions | {total / MIB:.0f} | {pyc / MIB:.0f} |")


if __name__ == "__main__":
    main()
