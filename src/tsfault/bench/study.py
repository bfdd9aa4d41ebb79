"""``tsfault bench``: every registered estimator kind, side by side, on the same cases.

The study is cases × noise powers × estimator kinds × seeds. Each estimator is the kind's
documented default tuning, ``registry.get(kind).default(plant, model, scenario)``, designed once
per (case, noise power); a kind whose default raises
:class:`~tsfault.errors.NotApplicableError` or :class:`~tsfault.errors.DesignError` gives rows
with ``applicable = false`` and the reason. Every kind in :func:`registry.kinds` takes part, so
a newly registered estimator is on the leaderboard without a change here.

**The same trajectory for every estimator.** In the paper's cases the controller runs on the
estimate x̂, so each estimator would steer its own closed loop and the estimators would be
scored on different trajectories (and a poor estimate would also change the fault's effect).
The bench instead closes the loop on the *true* state (the controller's ``feedback =
"state"``) and evaluates the rule weights h_i on the measured premise variables (``premise_source
= "state"``, the paper's assumption in both examples; an estimator whose default says otherwise
is switched, with a note on stderr). The plant, its input, the fault and the noise realisation
(one seed) are then the same for every estimator of a cell: each one only watches the same
closed loop, and the leaderboard compares estimates of the same μ(t).

A noise-free cell is deterministic and runs once (seed 0); a noisy cell runs ``seeds`` noise
realisations (seeds 0 .. seeds − 1). Metrics are those of :mod:`tsfault.metrics` on the case's
evaluation window, plus :func:`settling_time`. Runs go through one compiled kernel per
(estimator, case) structure (:class:`~tsfault.sim.batch.Batch`) and
:func:`~tsfault.app.parallel.parallel_map`; rows do not depend on ``jobs``.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tsfault.bench.cases import DEFAULT_CASES, BenchCase, expand_sets, resolve_case
from tsfault.bench.detection import DETECTION_COLUMNS
from tsfault.errors import DesignError, InvalidValueError, NotApplicableError
from tsfault.estimators import registry
from tsfault.estimators.applicability import applicability
from tsfault.files import atomic_write
from tsfault.io.trajectory import write_json
from tsfault.metrics import fault_errors, quality_of, state_errors
from tsfault.sim.simulate import Scenario
from tsfault.sim.status import Status

#: Columns of ``leaderboard.csv`` (and keys of each row of ``leaderboard.json``), in order.
COLUMNS: tuple[str, ...] = (
    "case",
    "noise_power",
    "seed",
    "estimator",
    "tuning",
    "derivative",
    "applicable",
    "reason",
    "fault_rmse_max",
    "fault_rmse",
    "fault_bias",
    "fault_max_abs_error",
    "fault_unit",  # the faulted inputs' declared unit(s), e.g. N·m (the case's units)
    "settling_time_s",
    "state_rmse_max",
    "design_time_s",
    "run_time_s",
    "status",
    "quality",  # tsfault.analysis.quality: good / poor / useless, empty without a fault
    *DETECTION_COLUMNS,  # empty unless the bench is run with detection settings
)
#: Columns that measure the machine, not the estimator (they differ between two runs).
TIMING_COLUMNS = ("design_time_s", "run_time_s")

#: Settling band: a fraction of the fault amplitude (see :func:`settling_time`).
SETTLING_FRACTION = 0.1

#: What the bench holds fixed, said in the files it writes.
LOOP_NOTE = (
    "controller on the true state x (feedback = 'state') and rule weights on the measured "
    "premises, so every estimator of a (case, noise, seed) watches the same closed-loop "
    "trajectory; each kind's documented default tuning, no per-cell tuning (tuning = "
    "'default'); a TOML case's own [estimator] (tuning = 'yours') runs the file as tsfault "
    "simulate does, with its own controller feedback, in the cell of its declared noise; "
    "--tuned rows (tuning = 'tuned') run in the bench's loop"
)

#: Points kept per line of the overlay figure (min/max envelope, as in tsfault.plots.core).
TRACE_POINTS = 4000


# ------------------------------------------------------------------------------ metrics


def settling_time(t, mu, muhat, *, fraction: float = SETTLING_FRACTION) -> float | None:
    """The first time after which ``|μ̂ − μ|`` stays below ``fraction`` of the fault amplitude,
    on every channel until the end of the run.

    The amplitude of channel j is ``max_t |μ_j(t)|`` (a channel without a fault uses the
    largest amplitude of the others). The time is that of the sample after the last one
    outside the band (``t[0]`` if none is); NaN counts as outside. ``None`` when there is no
    fault, or the last sample is outside the band (never settles).
    """
    t = np.asarray(t, float)
    mu = np.asarray(mu, float).reshape(t.size, -1)
    muhat = np.asarray(muhat, float).reshape(t.size, -1)
    if t.size == 0 or mu.shape[1] == 0 or not np.all(np.isfinite(mu)):
        return None
    amp = np.max(np.abs(mu), axis=0)
    top = float(amp.max())
    if not top > 0:
        return None
    amp = np.where(amp > 0, amp, top)
    inside = np.abs(muhat - mu) < fraction * amp  # NaN compares False: outside
    outside = ~np.all(inside, axis=1)
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    return None if last == t.size - 1 else float(t[last + 1])


def _max_or_none(values) -> float | None:
    if not values or any(v is None for v in values):
        return None
    return float(max(values))


def result_metrics(result, window) -> dict[str, Any]:
    """The leaderboard's error columns of one run (all ``None`` for a run that diverged)."""
    keys = ("fault_rmse", "fault_bias", "fault_max_abs_error")
    if result.diverged:
        return {k: None for k in (*keys, "fault_rmse_max", "settling_time_s", "state_rmse_max",
                                  "quality")}  # fmt: skip
    fe = fault_errors(result, window)
    se = state_errors(result, window)
    has = result.has_fault_estimate
    return {
        "quality": quality_of(result, fe["fault_rmse"])["quality"],
        "fault_rmse_max": _max_or_none(fe["fault_rmse"]),
        **{k: fe[k] for k in keys},
        "settling_time_s": settling_time(result.t, result.mu, result.muhat) if has else None,
        "state_rmse_max": _max_or_none(se["state_rmse"]),
    }


# ------------------------------------------------------------------------------ the runs


@dataclass(frozen=True)
class Trace:
    """An estimator's μ̂ per channel (decimated) on one cell, seed 0, for the figure."""

    case: str
    noise_power: float
    estimator: str
    t: tuple[np.ndarray, ...]
    values: tuple[np.ndarray, ...]


@dataclass
class BenchResult:
    """The rows (in the order of :func:`row_key`), the figure traces (the applied fault under
    estimator ``""``), the cases and the settings, and the wall time of the study."""

    rows: list[dict[str, Any]]
    traces: list[Trace]
    cases: list[BenchCase]
    kinds: list[str]
    seeds: int
    wall_time_s: float = 0.0
    settings: dict[str, Any] = field(default_factory=dict)


def _envelope(t: np.ndarray, values: np.ndarray) -> tuple[tuple, tuple]:
    from tsfault.plots.core import decimate_indices

    ts, vs = [], []
    for j in range(values.shape[1]):
        idx = decimate_indices(values[:, j], TRACE_POINTS)
        ts.append(np.array(t[idx]))
        vs.append(np.array(values[idx, j]))
    return tuple(ts), tuple(vs)


def derivative_name(est) -> str:
    """The estimator's derivative estimator (its ``derivative`` key), or ``"none"``."""
    der = est.derivative
    return "none" if der is None else der.kind


def design(kind: str, case: BenchCase, scenario: Scenario):
    """``(estimator, status, reason, seconds)``: the kind's default for the case, or ``None``
    with status ``not applicable`` / ``design failed`` / ``error`` and the reason."""
    cls = registry.get(kind)
    t0 = time.perf_counter()
    try:
        reason = applicability(kind, case.plant, case.model)
        if reason is not None:
            raise NotApplicableError(reason)
        est = cls.default(case.plant, case.model, scenario)
        est.check_applies(case.plant)
    except NotApplicableError as exc:
        return None, Status.NOT_APPLICABLE, str(exc), time.perf_counter() - t0
    except DesignError as exc:
        return None, Status.DESIGN_FAILED, f"design failed: {exc}", time.perf_counter() - t0
    except Exception as exc:  # a bench reports a broken estimator instead of stopping
        return None, Status.ERROR, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0
    seconds = time.perf_counter() - t0
    if est.premise_source != "state":
        print(
            f"tsfault bench: {kind} on {case.name}: rule weights on the measured premises "
            f"(its default says premise_source = {est.premise_source!r})",
            file=sys.stderr,
        )
        est = replace(est, premise_source="state")
    return est, Status.OK, "", seconds


def _row(case, power, seed, kind, **values) -> dict[str, Any]:
    row = dict.fromkeys(COLUMNS)
    row.update(case=case.name, noise_power=float(power), seed=int(seed), estimator=kind,
               tuning="default", fault_unit=case.fault_unit)  # fmt: skip
    row.update(values)
    return row


def _refused(case, power, kind, seeds, *, status, reason, applicable, **values) -> list[dict]:
    """One row per seed of an estimator that did not run (``status`` and ``reason`` say why)."""
    fields = {"derivative": "", **values}
    return [
        _row(case, power, s, kind, applicable=applicable, reason=reason, status=status, **fields)
        for s in seeds
    ]


def _cell(case: BenchCase, power: float, kind: str, seeds: Sequence[int], detection=None,
          make=None, tuning: str = "default"):  # fmt: skip
    """Rows and the seed-0 traces of one (case, noise power, kind); with ``detection``
    (:class:`~tsfault.detection.study.DetectionSettings`) also the detection columns.
    ``make(scenario)``: the estimator as :func:`design` returns it (default the kind's
    default; a tuned row's from :mod:`tsfault.bench.tuned`), its rows named ``kind`` and
    marked ``tuning``."""
    from tsfault.sim.batch import Batch

    scenario = case.scenario_at(power)
    make = make or functools.partial(design, kind, case)
    est, status, reason, t_design = make(scenario)
    if est is None:
        return _refused(case, power, kind, seeds, status=status, reason=reason, tuning=tuning,
                        applicable=status == Status.ERROR, design_time_s=t_design), []  # fmt: skip
    der = derivative_name(est)
    common = {"derivative": der, "design_time_s": t_design, "tuning": tuning}
    try:
        batch = Batch(
            case.plant, scenario, estimator=est, controller=case.controller, xhat0=case.xhat0
        )
        batch.warm()  # compile (or load) here: run_time_s is the loop's run alone
    except NotApplicableError as exc:
        return _refused(case, power, kind, seeds, status=Status.NOT_APPLICABLE,
                        reason=str(exc),
                        applicable=False, **common), []  # fmt: skip
    except Exception as exc:  # a bench reports a broken estimator instead of stopping
        return _refused(case, power, kind, seeds, status=Status.ERROR, applicable=True,
                        reason=f"{type(exc).__name__}: {exc}", **common), []  # fmt: skip
    rows, traces = [], []
    detector = None
    if detection is not None:
        from tsfault.bench.detection import CellDetector

        detector = CellDetector(batch, scenario, detection)
    for s in seeds:
        res = batch.simulate(replace(scenario, seed=s))
        metrics = result_metrics(res, case.eval_window)
        if detector is not None:
            metrics.update(detector.columns(replace(scenario, seed=s), res))
        reason = res.message if res.diverged else ""
        rows.append(_row(case, power, s, kind, applicable=True, reason=reason, **metrics,
                         run_time_s=res.wall_time_s, status=res.status, **common))  # fmt: skip
        if s == seeds[0]:
            traces.append(Trace(case.name, float(power), kind, *_envelope(res.t, res.muhat)))
            traces.append(Trace(case.name, float(power), "", *_envelope(res.t, res.mu)))
    return rows, traces


def _task(item, *, cases, kinds, powers, seeds, detection=None, t_final=None, tuned=None):
    """One parallel task: every noise power of the cases ``item[0]`` (one plant) for kind
    ``item[1]`` (an index of ``kinds``; or ``"yours"``: the files' own estimators; or
    ``("tuned", case, row)``: a tuned kind of ``tuned``), so that one process compiles (or
    loads) their shared kernel."""
    import tsfault.bench.tuned as extra

    group, k = item
    rows, traces = [], []
    for ci in group:
        case = cases[ci]
        for power in powers[ci]:
            ss = list(range(seeds)) if power > 0 else [0]  # noise-free: deterministic
            if k == extra.YOURS:
                rows += extra.yours_rows(case, power, ss, t_final=t_final, row=_row)
                continue
            if isinstance(k, tuple):
                _t, name, j = k
                if case.name != name:
                    continue
                row = tuned[name][j]
                r, tr = _cell(case, power, f"{row['kind']} (tuned)", ss, detection,
                              make=extra.tuned_maker(case, row), tuning=extra.TUNED)  # fmt: skip
            else:
                r, tr = _cell(case, power, kinds[k], ss, detection)
            rows += r
            traces += tr
    return rows, traces


def _plant_groups(cases: Sequence[BenchCase]) -> list[tuple[int, ...]]:
    """Cases that share a plant and a model (e.g. Example 1's two faults), grouped."""
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cases):
        key = (c.plant.name, c.plant.n_states, getattr(c.model, "name", ""), c.model.n_rules)
        groups.setdefault(key, []).append(i)
    return [tuple(g) for g in groups.values()]


def run_bench(
    cases: Sequence[str] | None = None,
    *,
    kinds: Sequence[str] | None = None,
    noise_powers: Sequence[float] | None = None,
    seeds: int = 1,
    jobs: int = 1,
    t_final: float | None = None,
    progress: Callable[[Iterable], Iterable] | None = None,
    detection=None,
    store=None,
    backend=None,
    tuned=None,
) -> BenchResult:
    """Run the bench (see the module docstring): ``cases`` (default :data:`DEFAULT_CASES`)
    × ``noise_powers`` (default: each case noise-free and with its own noise) × ``kinds``
    (default every registered kind) × ``seeds`` noise realisations, in ``jobs`` processes.
    ``detection`` (:class:`~tsfault.detection.study.DetectionSettings`) fills the detection
    columns: per cell, ``abs`` thresholds calibrated on fault-free runs for its rate, the rate
    they give on fresh runs, and per row the delay, missed detections and isolation.
    ``store`` (:class:`~tsfault.app.study_store.StudyStore`): where each finished task is kept;
    the tasks it holds are not run again (``--resume``: :mod:`tsfault.bench.resume`).
    A TOML case also gets the file's own estimator (rows marked ``tuning = "yours"``);
    ``tuned`` (a ``tune.json`` path) adds the kinds it tuned (``"tuned"``), see
    :mod:`tsfault.bench.tuned`.
    ``backend`` (:class:`~tsfault.app.parallel.Backend`): where the tasks run (default the forked
    workers of this machine); the rows are the same on every backend."""
    t0 = time.perf_counter()
    if not (isinstance(seeds, int) and seeds >= 1):
        raise InvalidValueError(f"seeds = {seeds!r}; expected an integer >= 1")
    kinds = list(dict.fromkeys(kinds)) if kinds else list(registry.kinds())
    for k in kinds:
        registry.get(k)  # an unknown kind fails before any work
    specs = expand_sets(cases) if cases else list(DEFAULT_CASES)
    built = _unique_names([resolve_case(s, t_final=t_final) for s in specs])
    if noise_powers:
        for p in noise_powers:
            if not (math.isfinite(p) and p >= 0):
                raise InvalidValueError(f"noise power {p!r}; expected a finite value >= 0")
        powers = [list(dict.fromkeys(float(p) for p in noise_powers))] * len(built)
    else:
        powers = [c.noise_powers() for c in built]
    _preload_solver()
    groups = _plant_groups(built)
    items: list[tuple] = [(g, k) for g in groups for k in range(len(kinds))]
    import tsfault.bench.tuned as extra

    items += [(g, extra.YOURS) for g in groups if any(extra.config_path(built[i]) for i in g)]
    tuned_rows = extra.read_tuned(tuned) if tuned is not None else {}
    for name, trs in tuned_rows.items():
        if not any(c.name == name for c in built):
            raise InvalidValueError(
                f"--tuned {tuned}: tuned on case {name!r}, which is not on this bench "
                f"({', '.join(c.name for c in built)})"
            )
        g = next(g for g in groups if any(built[i].name == name for i in g))
        items += [(g, (extra.TUNED, name, j)) for j in range(len(trs))]
    task = functools.partial(_task, cases=built, kinds=kinds, powers=powers, seeds=seeds,
                             detection=detection, t_final=t_final, tuned=tuned_rows)  # fmt: skip
    from tsfault.app.parallel import parallel_map

    resume = {}
    if store is not None:
        from tsfault.bench.resume import stored, storing

        resume = {"done": stored(store), "on_result": storing(store)}
    out = parallel_map(task, items, jobs=jobs, progress=progress, backend=backend, **resume)
    rows = [r for rs, _t in out for r in rs]
    order = {(c.name, p): (i, j) for i, c in enumerate(built) for j, p in enumerate(powers[i])}
    rank = {k: i for i, k in enumerate(kinds)}
    last = len(kinds)  # yours and tuned rows after the defaults, by name
    rows.sort(key=lambda r: (*order[r["case"], r["noise_power"]], rank.get(r["estimator"], last),
                             r["estimator"], r["seed"]))  # fmt: skip
    traces, seen = [], set()
    for _r, ts in out:
        for tr in ts:  # the applied fault (estimator "") once per cell: the same for all
            key = (tr.case, tr.noise_power, tr.estimator)
            if tr.estimator or key not in seen:
                traces.append(tr)
                seen.add(key)
    return BenchResult(
        rows=rows,
        traces=traces,
        cases=built,
        kinds=kinds,
        seeds=seeds,
        wall_time_s=time.perf_counter() - t0,
        settings={
            "loop": LOOP_NOTE,
            "cases": {c.name: c.source for c in built},
            "noise_powers": {c.name: p for c, p in zip(built, powers, strict=True)},
            "noise": {
                c.name: {f"{q:g}": c.noise_used(q) for q in p}
                for c, p in zip(built, powers, strict=True)
            },
            "estimators": kinds,
            "seeds": seeds,
            "jobs": jobs,
            "eval_windows": {c.name: list(c.eval_window) for c in built},
            "settling": f"first time after which |muhat - mu| < {SETTLING_FRACTION:g} x the "
            "fault amplitude (max |mu| per channel) until the end of the run",
            "run_time_s": "the compiled loop's run, compilation excluded",
            "detection": None if detection is None else detection.record(),
        },
    )


def _unique_names(cases: list[BenchCase]) -> list[BenchCase]:
    """Cases with distinct names (two configurations may share a ``name``: ``-2``, ``-3``)."""
    seen: dict[str, int] = {}
    out = []
    for c in cases:
        k = seen[c.name] = seen.get(c.name, 0) + 1
        out.append(c if k == 1 else replace(c, name=f"{c.name}-{k}"))
    return out


def _preload_solver() -> None:
    """Import cvxpy once here, before the workers fork, so that no design's time includes it."""
    try:
        import cvxpy  # noqa: F401
    except ImportError:  # pragma: no cover - a dependency
        pass


# ------------------------------------------------------------------------------ files


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.10g}" if math.isfinite(value) else ""
    if isinstance(value, list | tuple):
        return ";".join(_cell_text(v) for v in value)
    return str(value)


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """``leaderboard.csv``: the :data:`COLUMNS`, per-channel values joined by ``;``, ``None``
    as an empty cell, booleans as ``true``/``false``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell_text(r.get(c)) for c in COLUMNS])
    return buf.getvalue()


def write_leaderboard(bench: BenchResult, out: Path) -> dict[str, Path]:
    """Write ``leaderboard.csv``, ``leaderboard.json``, ``leaderboard.html`` and the figures
    (``figures/*.png``) into ``out``; every file appears whole (temporary name, rename)."""
    from tsfault.bench.leaderboard import write_html

    out = Path(out)
    paths = {"csv": atomic_write(out / "leaderboard.csv", [csv_text(bench.rows)], encoding="utf-8")}
    record = {
        "settings": {**bench.settings, "wall_time_s": bench.wall_time_s},
        "columns": list(COLUMNS),
        "rows": bench.rows,
    }
    paths["json"] = write_json(record, out / "leaderboard.json")
    paths["html"] = write_html(bench, out / "leaderboard.html")
    return paths
