"""What the commands print and where they write: the ``--out`` folder, a study's manifest and
store, the metrics on stdout, the progress of a study, and the exit status of runs that
diverged."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

from tsfault import __version__
from tsfault.cli.boundary import DIVERGED
from tsfault.errors import UsageError


def out_dir(text: str | None) -> Path | None:
    """The ``--out`` folder, refused before any work if it cannot be written."""
    from tsfault.files import check_output_dir

    if text is None:
        return None
    if not text.strip():
        raise UsageError("--out is empty; give a folder name, or leave --out out")
    return check_output_dir(Path(text), option="--out")


def recording(out: Path | None, setup: dict):
    """The manifest of a study's folder (:func:`tsfault.io.run_folder.recording`), if any."""
    from tsfault.io.run_folder import recording as folder_recording

    return contextlib.nullcontext([]) if out is None else folder_recording(out, setup)


def keyed(setup: dict, store) -> dict:
    """What a study's manifest says ran: ``setup`` and the hash its store keys the rows by."""
    return {**setup, "setup_hash": store.hash}


def store(args: argparse.Namespace, out: Path | None, setup: dict):
    """The store of a study's finished runs, ``OUT/runs.sqlite`` (``--resume``: kept); without
    ``--out`` a store in a temporary folder, removed at the end (the rows of a study of any
    size stream through it instead of being held in memory)."""
    from tsfault.app.study_store import StudyStore

    if out is None:
        if args.resume:
            raise UsageError("--resume needs --out: the folder of the study to continue")
        return _scratch_store({**setup, "tsfault": __version__})
    return StudyStore(
        out, {**setup, "tsfault": __version__}, resume=args.resume,
        required=ROW_KEYS.get(setup.get("command"), ()),
    )  # fmt: skip


#: The keys every stored row of a study has (a row without them is damaged).
ROW_KEYS = {"montecarlo": ("diverged", "fault_rmse"), "sweep": ("diverged", "fault_rmse"),
            "bench": ("rows", "traces")}  # fmt: skip


@contextlib.contextmanager
def _scratch_store(setup: dict):
    import tempfile

    from tsfault.app.study_store import StudyStore

    with tempfile.TemporaryDirectory(prefix="tsfault-study-") as tmp:
        with StudyStore(tmp, setup, resume=False) as runs:
            yield runs


def diverged_status(rows, what: str) -> int:
    """:data:`DIVERGED` (and a line on stderr) if any of ``rows`` diverged, else 0. ``rows``
    (a list, or a study's store) is read once."""
    total = bad = 0
    for r in rows:
        total += 1
        bad += bool(r.get("diverged"))
    return diverged_count_status(bad, total, what)


def diverged_count_status(bad: int, total: int, what: str) -> int:
    """:func:`diverged_status` of ``bad`` diverged out of ``total``."""
    if not bad:
        return 0
    head = "the run diverged" if total == 1 else f"{bad} of {total} {what} diverged"
    print(f"tsfault: {head} (exit status {DIVERGED})", file=sys.stderr)
    return DIVERGED


def report(metrics: dict, out: Path | None, every: int | None, *, as_json: bool) -> None:
    """The metrics on stdout (as JSON with ``--json``), then what was written (on stderr with
    ``--json``, so that stdout is the JSON alone)."""
    from tsfault.io.trajectory import MAX_ROWS, default_every, json_text

    if as_json:
        write_utf8(json_text(metrics))
    else:
        print_metrics(metrics)
    if out is None:
        return
    samples = int(metrics.get("steps", 0)) + 1
    stride = every if every is not None else default_every(samples)
    rows = -(-samples // stride)
    if stride == 1:
        how = f"all {samples} samples"
    else:
        how = f"{rows} rows, one sample in {stride} of {samples}"
        if every is None:
            how += f"; at most {MAX_ROWS} rows by default, --every 1 writes all"
    print(
        f"wrote {out / 'metrics.json'} and {out / 'trajectory.csv'} ({how})",
        file=sys.stderr if as_json else sys.stdout,
    )


def emit(args: argparse.Namespace, record: dict) -> None:
    """Keep ``record`` as the command's ``--json`` result: :func:`tsfault.cli.app.main`
    prints it on stdout when the command ends (its text lines went to stderr)."""
    args.json_result = record


class _Tee:
    """A text stream that writes to several streams (the text lines of a ``--json`` command:
    on stderr, and kept for the JSON of a command that gives no result of its own)."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()

    def isatty(self) -> bool:
        return False


def run_json(args: argparse.Namespace, fn) -> int:
    """Run ``fn(args)`` for ``--json``: what it prints goes to stderr, then its result
    (:func:`emit`; else its text lines) and its exit status are one JSON object on stdout."""
    import io

    from tsfault.io.trajectory import json_text

    kept = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stderr, kept)):
        status = int(fn(args) or 0)
    record = getattr(args, "json_result", None)
    if record is None:
        record = {"command": args.command, "lines": kept.getvalue().splitlines()}
    write_utf8(json_text(_paths_as_text({**record, "exit_status": status})))
    return status


def _paths_as_text(value):
    """``value`` with every :class:`~pathlib.Path` in it as its text (JSON has no paths)."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {k: _paths_as_text(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_paths_as_text(v) for v in value]
    return value


def write_utf8(text: str) -> None:
    """``text`` on stdout as UTF-8 bytes, whatever the locale's encoding (JSON is UTF-8)."""
    out = sys.stdout
    buffer = getattr(out, "buffer", None)
    if buffer is None:  # a text-only stream (e.g. io.StringIO): it takes the text as is
        out.write(text)
        return
    out.flush()
    buffer.write(text.encode("utf-8"))
    buffer.flush()


def wrote(paths, *, as_json: bool) -> None:
    """Say which figures were written (on stderr with ``--json``)."""
    print("wrote " + ", ".join(str(p) for p in paths), file=sys.stderr if as_json else sys.stdout)


def fmt(values) -> str:
    """A per-channel list in four significant digits, ``—`` for what is missing."""
    if values is None:
        return "—"
    return "[" + ", ".join("—" if v is None else f"{v:.4g}" for v in values) + "]"


def with_units(values, units) -> str:
    """:func:`fmt` of ``values`` with their units: ``[0.018, 0.0083] N·m`` when every channel
    has the same unit, ``[0.0003 rad, 0.003 rad/s]`` when they differ, no unit when none is
    declared (``units``: one per value, ``""`` for none)."""
    units = list(units or ())
    if values is None or len(units) != len(values) or not any(units):
        return fmt(values)
    if len(set(units)) == 1:
        return f"{fmt(values)} {units[0]}"
    parts = [
        "—" if v is None else f"{v:.4g}" + (f" {u}" if u else "")
        for v, u in zip(values, units, strict=True)
    ]
    return "[" + ", ".join(parts) + "]"


def channel_units(m: dict, key: str) -> list[str]:
    """The declared unit of each of the run's ``key`` channels (``states``, ``inputs``)."""
    units = m.get("units") or {}
    return [str(units.get(name, "")) for name in (m.get("channels") or {}).get(key, ())]


def print_metrics(m: dict) -> None:
    """The metrics of one run, as a few aligned lines, with the declared units."""
    print(
        f"case {m['case']}: estimator {m['estimator']}, {m['steps']} steps of {m['dt']:g} s "
        f"({m['method']}), {m['wall_time_s']:.3f} s wall"
    )
    print(f"  status      {m['status']}{(': ' + m['message']) if m['message'] else ''}")
    if m.get("quality") is not None:
        ratios = m.get("quality_ratio") or []
        pct = ", ".join("—" if r is None else f"{100 * r:.3g} %" for r in ratios)
        print(f"  quality     {m['quality']} (fault RMSE / fault amplitude: {pct})")
    w = m["eval_window"]
    print(f"  window      [{w[0]:g}, {w[1]:g}] s")
    fu, su = channel_units(m, "inputs"), channel_units(m, "states")
    print(
        f"  fault rmse  {with_units(m['fault_rmse'], fu)}   bias {with_units(m['fault_bias'], fu)}"
        f"   max |err| {with_units(m['fault_max_abs_error'], fu)}"
    )
    print(f"  state rmse  {with_units(m['state_rmse'], su)}")
    if m.get("ftc") is not None:
        _print_ftc(m["ftc"])


def _print_ftc(f: dict) -> None:
    print(
        f"  ftc ({f['mode']}, tau {f['tau_s']:g} s), tracking rmse of {f['error']} on "
        f"{', '.join(f['outputs'])}: fault-free {fmt(f['tracking_rmse_fault_free'])}, "
        f"uncompensated {fmt(f['tracking_rmse_uncompensated'])}, compensated "
        f"{fmt(f['tracking_rmse_compensated'])} ({f['status_compensated']})"
    )
    a = f.get("alarm")
    if a is not None:
        on = ["never" if v is None else f"{v:.4g} s" for v in f["switch_on_s"]]
        print(
            f"  ftc alarm   |μ̂| > {fmt(a['threshold'])} for {a['hold_s']:g} s from "
            f"{a['arm_s']:g} s ({a['method']}); compensation on at {', '.join(on)}"
        )


#: Without a terminal, a progress line comes at most every PROGRESS_S seconds and every
#: PROGRESS_FRACTION of the items, whichever is rarer; the last item always has its line.
#: ``TSFAULT_PROGRESS=every`` prints a line per item (for a program that follows the log).
PROGRESS_S = 10.0
PROGRESS_FRACTION = 0.1


def on_terminal() -> bool:
    """True when stderr is a terminal and no CI service says otherwise (``CI=true``)."""
    ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    return sys.stderr.isatty() and not ci


def progress(desc: str, unit: str, *, clock=time.monotonic):
    """The progress of a study of ``unit`` (runs, cases, cells): a bar on a terminal; else
    a line on stderr (``montecarlo: 100/200 runs``) at most every :data:`PROGRESS_S`
    seconds and every :data:`PROGRESS_FRACTION` of the items, whichever is rarer, and one
    for the last item (a log of a 10,000-run campaign gets about ten lines, not 10,000). The
    study advances it once per finished item (see :func:`tsfault.app.parallel.parallel_map`),
    so it ends at N/N."""

    def wrap(items):
        total = len(items)
        bar = None
        if on_terminal():
            from tqdm import tqdm

            bar = tqdm(total=total, desc=desc, unit=unit.rstrip("s"), file=sys.stderr)
        every = os.environ.get("TSFAULT_PROGRESS", "").strip().lower() == "every"
        last_t = clock()
        last_n = 0
        try:
            for done, item in enumerate(items, start=1):
                if bar is not None:
                    bar.update(1)
                else:
                    now = clock()
                    due = now - last_t >= PROGRESS_S and done - last_n >= PROGRESS_FRACTION * total
                    if every or due or done == total:
                        print(f"{desc}: {done}/{total} {unit}", file=sys.stderr, flush=True)
                        last_t, last_n = now, done
                yield item
        finally:
            if bar is not None:
                bar.close()

    return wrap
