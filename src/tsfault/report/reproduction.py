"""``tsfault reproduce``: every paper case, its files and figures, the claims and the report."""

from __future__ import annotations

import datetime as _dt
import functools
import json
import platform
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from tsfault import __version__
from tsfault.app import run_cache
from tsfault.app.case_registry import get_case, paper_cases
from tsfault.app.parallel import parallel_map
from tsfault.app.runner import WHAT_RAN, write_run
from tsfault.cache import numba_load
from tsfault.errors import InvalidValueError, RunFolderError
from tsfault.io.run_folder import read_manifest, recording
from tsfault.io.trajectory import write_json
from tsfault.plots.core import plot_fault_estimate, plot_state_errors, plot_states
from tsfault.report.bench_section import PAPER_BENCH_CASES, section, summary_record
from tsfault.report.claims import evaluate_claims
from tsfault.report.page import Claim, reference_section, write_report
from tsfault.report.reference import PAPER

#: Labels and units of the examples' states and faults. The paper gives Example 1 no units:
#: "–" marks a dimensionless quantity (axes "[–]"), in the figures and in metrics.json.
UNITS = {
    1: {"labels": ["x1", "x2"], "units": ["–", "–"], "fault": "–"},
    2: {
        "labels": ["q1", "q2", "q1'", "q2'"],
        "units": ["rad", "rad", "rad/s", "rad/s"],
        "fault": "N·m",
    },
}


@dataclass(frozen=True)
class Reproduction:
    """What ``reproduce`` wrote: the metrics per case, the claims and the report's path."""

    summary: list[dict[str, Any]]
    claims: list[Claim]
    report: Path
    out: Path
    bench: Any = None  # the BenchResult of ``bench=True``, else None
    #: the kernels the cases compiled (``compiled``, numba's ``compile_s``) and the compiled
    #: functions they loaded from the cache (``loaded``), over every worker
    kernels: dict[str, float] = field(default_factory=dict)


def paper_notes() -> str:
    """The text of docs/paper-notes.md as shipped with the package."""
    return resources.files("tsfault").joinpath("data/paper-notes.md").read_text()


def run_one(name: str, out: Path, *, every: int = 10, figures: bool = True) -> tuple[dict, list]:
    """Run case ``name``; write metrics.json, trajectory.csv and its figures into ``out``, and
    its manifest last (:func:`tsfault.io.run_folder.recording`)."""
    case = get_case(name)
    u = UNITS[case.example]
    extra = {"description": case.description, "fault_unit": u["fault"], "state_units": u["units"]}
    ran = run_cache.run(name, {})  # a stored run, or prepared now (and stored)
    result, metrics = ran.result, ran.metrics
    metrics.update(extra)  # where run_setup(..., extra=extra) puts them: last
    what = {**{k: metrics[k] for k in WHAT_RAN if k in metrics}, "every": every}
    with recording(out, what) as written:
        written += write_run(result, metrics, out, every=every, manifest=False)
        figs = case_figures(case, result, out) if figures else []
        written += [path for path, _caption in figs]
    return metrics, figs


#: The figures of a paper case per example: file name, caption.
FIGURES = {
    1: (
        ("fault.png", "fault and its estimate (cf. Figs. 3, 4, top)"),
        ("state_errors.png", "state estimation errors (cf. Figs. 3, 4, bottom)"),
    ),
    2: (
        ("states.png", "actual (solid) and estimated (dotted) states (cf. Fig. 6)"),
        ("fault.png", "faults and their estimates (cf. Fig. 7)"),
    ),
}


def case_figures(case, result, out: Path) -> list[tuple[Path, str]]:
    """The figures of a paper case (``case``: its :class:`~tsfault.app.case_registry.Case`) in
    ``out``,
    with their captions (:data:`FIGURES`)."""
    u = UNITS[case.example]
    title = case.name + "\n" + case.description  # wrapped by plotting.wrap_title
    states = {"title": title, "state_labels": u["labels"], "units": u["units"]}
    plots = {
        "fault.png": lambda path: plot_fault_estimate(
            result, path, title=title, fault_unit=u["fault"]
        ),
        "state_errors.png": lambda path: plot_state_errors(result, path, **states),
        "states.png": lambda path: plot_states(result, path, **states),
    }
    return [(plots[name](out / name), caption) for name, caption in FIGURES[case.example]]


def finished_case(name: str, folder: Path, *, every: int) -> tuple[dict, list] | None:
    """``(metrics, figures)`` of case ``name`` from ``folder`` if a finished run of the same
    case, ``every`` and tsfault version is there (see :func:`run_one`), else None."""
    try:
        manifest = read_manifest(folder)
    except RunFolderError:
        return None
    what = manifest["what"]
    if (what.get("case"), what.get("every"), manifest["tsfault"]) != (name, every, __version__):
        return None
    case = get_case(name)
    if set(manifest["files"]) != {"metrics.json", "trajectory.csv"} | {
        f for f, _c in FIGURES[case.example]
    }:
        return None
    metrics = json.loads((folder / "metrics.json").read_text(encoding="utf-8"))
    return metrics, [(folder / f, caption) for f, caption in FIGURES[case.example]]


#: The summary's headline numbers: (label, case, what to show). A case that was not run
#: (``--case``) leaves its row out.
HEADLINE: tuple[tuple[str, str, str], ...] = (
    (
        "Example 1, constant fault, strategy 1 as published (β = 10), RK4",
        "ex1-constant-s1-paper",
        "status",
    ),
    ("… the same with the stiff Radau integrator", "ex1-constant-s1-paper-radau", "fault"),
    ("Example 1, constant fault, working variant `s1` (β = 0.5)", "ex1-constant-s1", "fault"),
    ("Example 1, time-varying fault, working variant `s1`", "ex1-timevarying-s1", "fault"),
    ("Example 1, constant fault, strategy 2 (designed gains)", "ex1-constant-s2", "fault"),
    ("Example 2 (robot), strategy 2, the paper's gains", "ex2-s2-paper-gains", "fault"),
    ("… with the paper's noise (power 0.001)", "ex2-s2-paper-gains-noise", "fault"),
)


def _headline_value(m: dict[str, Any], what: str) -> str:
    if m.get("status") == "diverged" or what == "status":
        at = m.get("diverged_at")
        return f"diverged at t = {at:.4g} s" if at is not None else str(m.get("status"))
    rmse = m.get("fault_rmse")
    if not rmse or any(v is None for v in rmse):
        return "no fault estimate"
    unit = m.get("fault_unit", "")
    unit = " (dimensionless)" if unit in ("", "–") else f" {unit}"
    return "fault RMSE " + " / ".join(f"{v:.3g}" for v in rmse) + unit


def headline(
    summary: Sequence[dict[str, Any]], *, elapsed_s: float | None = None, jobs: int = 1
) -> list[tuple[str, str]]:
    """``(label, value)`` rows of the report's headline numbers, with their units.

    The times: ``elapsed_s``, the reproduction's own wall time (start to report); the run
    time of the cases' loops and their compile-or-load time, each summed over the cases. With
    ``jobs`` worker processes the sums can exceed the wall time, which the label says."""
    by_case = {m["case"]: m for m in summary}
    rows = [
        (label, _headline_value(by_case[case], what))
        for label, case, what in HEADLINE
        if case in by_case
    ]
    window = next((m.get("eval_window") for m in summary if m.get("eval_window")), None)
    if window:
        rows.append(("Errors taken on the evaluation window", f"[{window[0]:g}, {window[1]:g}] s"))
    n_div = sum(1 for m in summary if m.get("status") == "diverged")
    run = sum(float(m.get("wall_time_s") or 0.0) for m in summary)
    load = sum(float(m.get("compile_time_s") or 0.0) for m in summary)
    rows.append(("Cases run (of them diverged)", f"{len(summary)} ({n_div})"))
    if elapsed_s is not None:
        rows.append(("Wall time of this reproduction", f"{elapsed_s:.1f} s ({jobs} process(es))"))
    summed = " (summed over the processes)" if jobs > 1 else ""
    rows.append((f"Simulation loops' run time, all cases{summed}", f"{run:.1f} s"))
    rows.append((f"Compiling or loading the loops, all cases{summed}", f"{load:.1f} s"))
    return rows


def _tuned(tuned) -> tuple[dict, str] | None:
    """``(tune.json record, where it was read)`` for :func:`reproduce`'s ``tuned``."""
    if tuned is None:
        return None
    from tsfault.bench.tuned import read_record
    from tsfault.tune.report import STORED_EX2, stored_tuning

    if tuned == "stored":
        return stored_tuning(), f"the stored tuning (tsfault/{STORED_EX2})"
    return read_record(tuned), str(tuned)


def _run_named(name: str, *, out: Path, every: int) -> tuple[dict, list, dict]:
    """:func:`run_one`, and what this process compiled and loaded for it
    (:func:`tsfault.cache.numba_load.stats`)."""
    before = numba_load.stats()
    metrics, figs = run_one(name, out / name, every=every)
    after = numba_load.stats()
    return metrics, figs, {k: after[k] - before[k] for k in after}


def reproduce(
    out: Path,
    *,
    cases: Sequence[str] | None = None,
    every: int = 10,
    progress: Callable[[Iterable], Iterable] | None = None,
    jobs: int = 1,
    bench: bool = False,
    bench_cases: Sequence[str] = PAPER_BENCH_CASES,
    bench_t_final: float | None = None,
    resume: bool = False,
    tuned: Path | str | None = "stored",
) -> Reproduction:
    """Run ``cases`` (default: all), then write summary.json and report.html into ``out``.

    ``jobs > 1`` runs the cases in that many worker processes, forked at once: each compiles
    the kernels of its cases, in parallel, and a kernel two workers need at the same time is
    compiled once (:func:`tsfault.sim.kernel_cache.compile_once`); results are identical and
    in the same order.

    ``bench = True`` also runs :func:`tsfault.bench.study.run_bench` on ``bench_cases`` (the paper's
    examples; noise-free and with the paper's noise, one seed, ``jobs`` processes; horizon
    ``bench_t_final`` if given), writes its leaderboard into ``out/bench/`` and adds the
    section "Other estimators on the paper's examples" to the report, and the bench's
    rankings to ``out/bench/summary.json`` (``out/summary.json`` keeps its one shape: the list
    of case records).

    ``tuned``: the ``tune.json`` of ``tsfault tune ex2-s2-noise`` whose winner fills the
    "tuned" cell of the claim on Example 2 with noise; ``"stored"`` (the default) is the one
    shipped with tsfault (:data:`tsfault.tune.report.STORED_EX2`; a tuning takes minutes, more
    than a reproduction), ``None`` leaves the cell empty.

    ``resume = True`` keeps the cases that ``out`` holds finished (:func:`finished_case`) and
    runs the others: the summary is that of an uninterrupted reproduction (the bench, if
    asked for, runs again).
    """
    out = Path(out)
    started = time.perf_counter()
    names = list(cases) if cases else [c.name for c in paper_cases()]
    for name in names:
        if not get_case(name).is_paper:  # fail fast on an unknown name, before any work
            raise InvalidValueError(
                f"case {name!r} is not one of the paper's examples; `tsfault reproduce` "
                "reproduces the paper (run it with `tsfault simulate` or `tsfault bench`)"
            )
    what = {"command": "reproduce", "cases": names, "every": every, "bench": bool(bench)}
    with recording(out, what) as written:
        done = {}
        for i, name in enumerate(names if resume else []):
            found = finished_case(name, out / name, every=every)
            if found is not None:
                done[i] = found
        run = functools.partial(_run_named, out=out, every=every)
        # the cases need different kernels: the workers fork at once, each compiles its own
        results = parallel_map(
            run, names, jobs=jobs, progress=progress, done=done, first_here=False
        )
        assert results is not None  # parallel_map returns them without on_result
        summary = [r[0] for r in results]
        figures = {n: r[1] for n, r in zip(names, results, strict=True)}
        kernels = {"compiled": 0, "compile_s": 0.0, "loaded": 0}
        for r in results:  # a case kept by --resume ran nothing
            for k, v in (r[2] if len(r) > 2 else {}).items():
                kernels[k] += v
        board = None
        if bench:
            from tsfault.bench.study import run_bench, write_leaderboard

            board = run_bench(
                bench_cases, seeds=1, jobs=jobs, t_final=bench_t_final, progress=progress
            )
            paths = write_leaderboard(board, out / "bench")
            files = {k: p.relative_to(out).as_posix() for k, p in paths.items()}
            write_json(summary_record(board, files), out / "bench" / "summary.json")
            written += [*paths.values(), out / "bench" / "summary.json"]
        written.append(write_json(summary, out / "summary.json"))
        claims = evaluate_claims({m["case"]: m for m in summary}, bench=board,
                                 tuned=_tuned(tuned))  # fmt: skip
        report = write_report(
            out / "report.html",
            title="tsfault: the paper reproduced and checked",
            summary=summary,
            figures=figures,
            claims=claims,
            notes_markdown=paper_notes(),
            meta={
                "tsfault": __version__,
                "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
                "python": platform.python_version(),
                "cases": len(summary),
                "integration": "fixed-step RK4, dt = 1e-4 s, unless a case says otherwise",
                "evaluation window": "[4, 10] s",
                "trajectory.csv": f"every {every}-th sample",
                "bench": "run (bench/)" if board is not None else "not run (--bench)",
            },
            sections=[section(board)],
            headline=headline(summary, elapsed_s=time.perf_counter() - started, jobs=jobs),
            appendix=[reference_section(PAPER)],
        )
        written.append(report)
    return Reproduction(summary, claims, report, out, board, kernels)
