"""One row per finished run of a study, stored as it finishes: a killed study resumes.

A study (``montecarlo``, ``sweep``) with an output folder keeps ``OUT/runs.sqlite``: a table
of the finished runs (their index in the study, seed, parameters and metrics, each row with
the hash of the study's setup) that grows by one transaction per finished task (a few runs).
SQLite's journal keeps the file consistent whatever moment the process is killed at.
``--resume`` opens the store, checks that it holds the same study (same setup hash) and skips
the runs it holds; the final table is read from the stored rows in the study's order, as it
is written (the parent holds no rows: its memory stays flat as the runs grow), so a resumed
study writes the same table as an uninterrupted one. ``bench`` keeps one row per finished
task the same way (:mod:`tsfault.bench_resume`).

Rows are JSON text: Python's ``float`` ``repr`` round-trips exactly, so a row read back is the
row that was computed, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from tsfault.errors import OutputError, UsageError

STORE = "runs.sqlite"


def setup_hash(setup: Mapping[str, Any]) -> str:
    """A short hash of a study's setup (its command, case, options and tsfault's version)."""
    text = json.dumps(setup, sort_keys=True, allow_nan=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (for ``json.dumps``)."""
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


class StudyStore:
    """The finished runs of one study in ``folder/runs.sqlite``.

    ``resume = False`` starts afresh (an older store in the folder is replaced);
    ``resume = True`` keeps the stored runs if the store holds the same study and refuses
    (UsageError) one of another setup.
    """

    def __init__(self, folder: str | Path, setup: Mapping[str, Any], *, resume: bool) -> None:
        self.path = Path(folder) / STORE
        self.hash = setup_hash(setup)
        self.db: sqlite3.Connection | None = None
        if not resume:
            for suffix in ("", "-journal"):
                Path(f"{self.path}{suffix}").unlink(missing_ok=True)
        elif self.path.exists():
            found = {h for (h,) in self._open().execute("SELECT DISTINCT setup_hash FROM runs")}
            if found - {self.hash}:
                self.close()
                raise UsageError(
                    f"{self.path} holds another study (setup {', '.join(sorted(found))}; this "
                    f"one is {self.hash}): --resume continues only the same command with the "
                    "same options; give another --out, or leave out --resume to start afresh"
                )

    def _open(self) -> sqlite3.Connection:
        """The database, created with its folder on first use (a study that fails before
        its first run leaves nothing behind)."""
        if self.db is None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.db = sqlite3.connect(self.path)
                self.db.execute(
                    "CREATE TABLE IF NOT EXISTS runs (idx INTEGER PRIMARY KEY, seed INTEGER, "
                    "params TEXT, metrics TEXT NOT NULL, setup_hash TEXT NOT NULL)"
                )
                self.db.commit()
            except (sqlite3.Error, OSError) as exc:
                raise OutputError(f"{self.path}: cannot use the study's store ({exc})") from None
        return self.db

    def done(self) -> set[int]:
        """The indices (in the study) of the stored runs."""
        if self.db is None:
            return set()
        return {int(i) for (i,) in self.db.execute("SELECT idx FROM runs")}

    def put(self, indices: Sequence[int], rows: Sequence[Mapping[str, Any]]) -> None:
        """Store the finished runs ``indices`` (their seeds and parameters are read from
        ``rows``), in one transaction."""
        db = self._open()
        with db:  # one transaction: committed whole, or rolled back
            db.executemany(
                "INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?)",
                [self._record(i, row) for i, row in zip(indices, rows, strict=True)],
            )

    def _record(self, index: int, row: Mapping[str, Any]) -> tuple:
        params = {k: row[k] for k in ("x0_offset", "params", "noise_power", "tau") if k in row}
        return (
            int(index),
            row.get("seed"),
            json.dumps(params, sort_keys=True),
            json.dumps(row, allow_nan=True, default=_plain),
            self.hash,
        )

    def __len__(self) -> int:
        if self.db is None:
            return 0
        return self.db.execute("SELECT count(*) FROM runs").fetchone()[0]

    def __iter__(self) -> Iterator[dict[str, Any]]:
        """The stored rows in the study's order, read as they are consumed (the table of a
        study of any size streams through a constant memory)."""
        if self.db is None:
            return
        for (m,) in self.db.execute("SELECT metrics FROM runs ORDER BY idx"):
            yield json.loads(m)

    def __getitem__(self, index: int) -> dict[str, Any]:
        """The stored row of the run ``index`` in the study (IndexError if not stored)."""
        found = None
        if self.db is not None:
            found = self.db.execute("SELECT metrics FROM runs WHERE idx = ?", (int(index),))
            found = found.fetchone()
        if found is None:
            raise IndexError(f"run {index} is not in {self.path}")
        return json.loads(found[0])

    def close(self) -> None:
        if self.db is not None:
            self.db.close()
            self.db = None

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
