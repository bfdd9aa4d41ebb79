"""Parameter studies over built-in cases: noise power × filter time constant, and seeds.

Every point is a full, independent simulation; the study returns the metrics of each run so a
user sees the trade-off (a short filter time constant τ follows the output derivatives more
closely but amplifies noise, see (45)).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from tsfault.analysis.studies import grid_cells, mc_statistics  # noqa: F401 (re-exported)
from tsfault.app.cases import CaseSetup
from tsfault.app.parallel import Backend, parallel_map
from tsfault.app.resolve import resolve
from tsfault.app.runner import run_setup, setup_metrics
from tsfault.app.study_store import StudyStore
from tsfault.errors import InvalidValueError
from tsfault.sim.batch import Batch
from tsfault.sim.lanes import LANES, simulate_many
from tsfault.sim.lanes import warm as warm_lanes

#: Most Monte Carlo runs in one task of a worker.
MAX_CHUNK = 25


def noise_tau_grid(
    case: str,
    *,
    noise_powers: Sequence[float],
    taus: Sequence[float],
    seeds: Sequence[int] = (0,),
    jobs: int = 1,
    progress=None,
    store: StudyStore | None = None,
    backend: Backend | None = None,
) -> list[dict[str, Any]] | StudyStore:
    """Run ``case`` (a built-in case or a TOML file) for every (noise power, τ, seed), in
    ``jobs`` processes; one metrics dict per run, in that order (the same for any ``jobs``).
    ``store``: where each finished run is kept as it finishes, and the runs it holds already
    are not run again (``--resume``); the rows are then not kept in memory, and the store is
    returned (it reads them back in order as they are consumed). ``backend``: where the runs
    execute (:class:`~tsfault.app.parallel.Backend`)."""
    target = resolve(case)
    items = [(p, t, s) for p in noise_powers for t in taus for s in seeds]
    run = functools.partial(_grid_run, target=target)
    return _map_runs(run, items, jobs=jobs, progress=progress, store=store, backend=backend)


def _map_runs(
    run, items, *, jobs, progress, chunk=1, store: StudyStore | None, backend, first_here=True
):
    """:func:`parallel_map` of ``run`` over ``items``: the rows in order, or with a ``store``
    the store they went into (the rows it holds already are not run again)."""
    kw = {"jobs": jobs, "progress": progress, "chunk": chunk, "backend": backend,
          "first_here": first_here}  # fmt: skip
    if store is None:
        return parallel_map(run, items, **kw)
    parallel_map(run, items, done=store.done(), on_result=store.put, keep=False, **kw)
    return store


def _grid_run(item, *, target) -> dict[str, Any]:
    power, tau, seed = item
    return run_setup(target.setup(noise_power=power, tau=tau, seed=seed), case=target.name)[1]


def grid_table(rows: Iterable[dict[str, Any]]) -> str:
    """Text table: rows = noise power, columns = τ, cells = fault RMSE per channel (seed mean;
    :func:`tsfault.analysis.studies.grid_cells`). ``rows`` is read once (a study's store
    streams through)."""
    cells = {(c["noise_power"], c["tau"]): c for c in grid_cells(rows)}
    powers = sorted({p for p, _t in cells})
    taus = sorted({t for _p, t in cells})
    width = 24
    head = "noise power \\ tau".ljust(18) + "".join(f"{t:<{width}g}" for t in taus)
    lines = [head]
    for p in powers:
        text = []
        for t in taus:
            cell = cells.get((p, t))
            if cell is None or cell["diverged"]:
                text.append("diverged".ljust(width))
                continue
            mean = cell["fault_rmse_mean"]
            if mean is None:
                text.append("—".ljust(width))
                continue
            text.append(("[" + ", ".join(f"{v:.3g}" for v in mean) + "]").ljust(width))
        lines.append(f"{p:<18g}" + "".join(text))
    return "\n".join(lines)


def monte_carlo(
    case: str,
    *,
    runs: int,
    noise_power: float | None = None,
    x0_spread: float | Sequence[float] | Mapping[str, float] | None = None,
    param_spread: dict[str, float] | None = None,
    seed: int = 0,
    t_final: float | None = None,
    jobs: int = 1,
    progress=None,
    store: StudyStore | None = None,
    backend: Backend | None = None,
    lanes: bool = False,
    method: str | None = None,
) -> list[dict[str, Any]] | StudyStore:
    """``runs`` independent runs of ``case``: a fresh noise realisation each (noise power
    ``noise_power``, or the case's own noise) and, with ``x0_spread > 0``, an initial state
    drawn uniformly within ``± x0_spread`` of the case's ``x0`` (a number, one per state, or
    ``{state: spread}``; ``None``: a configuration's ``[simulation] x0_spread``, else 0);
    with ``param_spread``
    (``{name: relative spread}``) the *plant's* parameters drawn uniformly within
    ``± spread · nominal`` while the estimator keeps its nominal model (a model-mismatch
    study). One metrics dict per run, in order; every run's seed, offset and parameters are
    recorded, so any run can be repeated alone. ``store``: where each finished run is kept as
    it finishes; the runs it holds already are not run again (``--resume``), and the rows are
    the same as those of an uninterrupted study; they are then not kept in memory, and the
    store is returned (it reads them back in order). ``backend``
    (:class:`~tsfault.app.parallel.Backend`): where the runs execute (default: ``jobs`` forked
    processes); the rows are the same on every backend. ``lanes = True``: a task's runs go
    :data:`~tsfault.sim.lanes.LANES` at a time through one compiled call
    (:mod:`tsfault.sim.lanes`; the same rows, to the bit; a setup without a lane form runs one
    at a time). ``method``: the integration method (``None``: the case's).
    """
    if not (isinstance(runs, int) and runs >= 1):
        raise InvalidValueError(f"runs = {runs!r}; expected an integer >= 1")
    target = resolve(case)
    probe = target.setup(noise_power=noise_power, t_final=t_final, method=method)
    if x0_spread is None:  # the configuration's [simulation] x0_spread, else none
        x0_spread = probe.notes.get("x0_spread", 0.0) if probe.notes else 0.0
    x0_spread = x0_spread_of(x0_spread, probe.plant.state_names)
    spread = dict(param_spread or {})
    nominal = probe.plant.params
    for name, rel in spread.items():
        if name not in nominal:
            raise InvalidValueError(
                f"param_spread names {name!r}, not a parameter of {probe.plant.name!r} "
                f"(parameters: {', '.join(sorted(nominal)) or 'none'})"
            )
        if not (np.isfinite(rel) and 0 <= rel < 1):
            raise InvalidValueError(f"param_spread[{name!r}] = {rel!r}; expected 0 <= spread < 1")
    noisy = any(
        spec is not None and spec.power > 0
        for spec in (probe.scenario.process_noise, probe.scenario.measurement_noise)
    )
    if not noisy and not any(x0_spread) and not any(spread.values()):
        raise InvalidValueError(
            f"case {case!r} is noise-free and nothing is drawn: every run would be identical; "
            "give a noise power, an initial-state spread or a parameter spread"
        )
    items = mc_items(probe, runs=runs, seed=seed, x0_spread=x0_spread, spread=spread)
    # one kernel for the study: specialised and loaded here, inherited by the forked workers
    # (a Dask worker builds its own once); a run only builds its arrays (x0, noise, parameters)
    batch = study_batch(probe)
    # a few tasks per worker, each at most MAX_CHUNK runs: a stored study loses at most one
    # task per worker when killed, and progress advances often
    chunk = max(1, min(math.ceil((runs - 1) / (4 * jobs)), MAX_CHUNK))
    if lanes and probe.scenario.method != "radau" and warm_lanes(batch.template):
        run: McRun = McLanes(probe, target.name, batch)
        chunk = LANES * math.ceil(chunk / LANES)  # whole lane calls; the kernels are loaded
        return _map_runs(run, items, jobs=jobs, progress=progress, chunk=chunk, store=store,
                         backend=backend, first_here=False)  # fmt: skip
    run = McRun(probe, target.name, batch)
    return _map_runs(
        run, items, jobs=jobs, progress=progress, chunk=chunk, store=store, backend=backend
    )


def x0_spread_of(spread, names: Sequence[str]) -> tuple[float, ...]:
    """The initial-state spread per state from a number (every state), a sequence (one per
    state) or a mapping ``{state: spread}`` (0 for the others); InvalidValueError naming what
    is wrong."""
    n = len(names)
    if isinstance(spread, Mapping):
        unknown = [k for k in spread if k not in names]
        if unknown:
            raise InvalidValueError(
                f"x0_spread names {unknown}, not states (states: {', '.join(names)})"
            )
        values = tuple(float(spread.get(k, 0.0)) for k in names)
    elif isinstance(spread, int | float | np.integer | np.floating):
        values = (float(spread),) * n
    else:
        values = tuple(float(v) for v in spread)
        if len(values) != n:
            raise InvalidValueError(
                f"x0_spread has {len(values)} values; expected one per state ({', '.join(names)})"
            )
    if not all(np.isfinite(v) and v >= 0 for v in values):
        raise InvalidValueError(f"x0_spread = {values}; expected finite values >= 0")
    return values


def mc_items(probe: CaseSetup, *, runs: int, seed: int, x0_spread, spread: dict):
    """Each run's ``(noise seed, x0 offset, plant parameters)``, drawn from ``seed``;
    ``x0_spread`` a number or one spread per state (:func:`x0_spread_of`)."""
    rng = np.random.default_rng(seed)
    n = probe.plant.n_states
    nominal = probe.plant.params
    seeds = rng.integers(0, 2**31 - 1, size=runs)
    width = np.asarray(x0_spread_of(x0_spread, probe.plant.state_names))
    offsets = rng.uniform(-width, width, size=(runs, n)) if width.any() else np.zeros((runs, n))
    draws = [
        {k: float(nominal[k] * (1 + rng.uniform(-r, r))) for k, r in sorted(spread.items())}
        for _ in range(runs)
    ]
    return [
        (int(s), tuple(float(v) for v in o), d)
        for s, o, d in zip(seeds, offsets, draws, strict=True)
    ]


def study_batch(probe: CaseSetup) -> Batch:
    """The :class:`~tsfault.sim.batch.Batch` of a study's ``probe``, its kernel loaded."""
    batch = Batch(
        probe.plant, probe.scenario, estimator=probe.estimator, controller=probe.controller,
        xhat0=probe.xhat0,
    )  # fmt: skip
    if probe.scenario.method != "radau":
        batch.warm()
    return batch


class McRun:
    """One Monte Carlo run (an item of :func:`monte_carlo`) of ``probe`` through ``batch``.

    Pickled (sent to a Dask worker), it leaves its batch behind: a copy builds its own on its
    first call and keeps it for the worker's later runs (the kernel is loaded once per worker
    process, from the worker's kernel cache).
    """

    def __init__(self, probe: CaseSetup, case: str, batch: Batch | None = None) -> None:
        self.probe, self.case, self.batch = probe, case, batch

    def __getstate__(self) -> dict[str, Any]:
        return {"probe": self.probe, "case": self.case, "batch": None}

    def __call__(self, item) -> dict[str, Any]:
        if self.batch is None:
            self.batch = study_batch(self.probe)
        return _mc_run(item, probe=self.probe, case=self.case, batch=self.batch)


class McLanes(McRun):
    """Monte Carlo runs of ``probe`` whose tasks go :data:`~tsfault.sim.lanes.LANES` runs at a
    time through the lane module of ``batch``'s kernel (:func:`~tsfault.sim.lanes
    .simulate_many`): each row is the one :class:`McRun` gives."""

    def __call__(self, item) -> dict[str, Any]:
        return self.map_span([item])[0]

    def map_span(self, items: list) -> list[dict[str, Any]]:
        if self.batch is None:
            self.batch = study_batch(self.probe)
            warm_lanes(self.batch.template)
        setups = [mc_setup(self.probe, *item) for item in items]
        preps = [self.batch.prepared(s.scenario, plant=s.plant, xhat0=s.xhat0) for s in setups]
        return [
            setup_metrics(s, r, case=self.case, extra={"x0_offset": list(o), "params": d})
            for s, r, (_seed, o, d) in zip(setups, simulate_many(preps), items, strict=True)
        ]


def mc_setup(probe: CaseSetup, seed: int, offset: Sequence[float], params: dict[str, float]):
    """The setup of one Monte Carlo run: ``probe`` (the case built for the study) with the run's
    noise seed, initial-state offset and plant parameters (the estimator keeps its nominal
    model). ``build_case(case, seed=seed, ...)`` with the same changes gives the same setup."""
    scenario = replace(probe.scenario, seed=seed)
    if any(offset):
        x0 = tuple(a + b for a, b in zip(scenario.x0, offset, strict=True))
        scenario = replace(scenario, x0=x0)
    setup = replace(probe, scenario=scenario)
    if params:  # the plant changes; the estimator keeps its nominal model
        plant = replace(setup.plant, params={**setup.plant.params, **params})
        setup = replace(setup, plant=plant)
    return setup


def _mc_run(item, *, probe: CaseSetup, case: str, batch: Batch) -> dict[str, Any]:
    seed, offset, params = item
    setup = mc_setup(probe, seed, offset, params)
    extra = {"x0_offset": list(offset), "params": params}
    return run_setup(setup, case=case, extra=extra, batch=batch)[1]
