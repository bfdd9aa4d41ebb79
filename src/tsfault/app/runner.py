"""Run a prepared case: simulate, summarise, write files — the one path every command uses."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tsfault.io.run_folder import recording
from tsfault.io.trajectory import default_every, write_json, write_trajectory
from tsfault.metrics import summarise
from tsfault.sim.result import SimulationResult

if TYPE_CHECKING:  # the simulator is imported when a run needs it (a cached run does not)
    from tsfault.app.cases import CaseSetup
    from tsfault.sim.batch import Batch
    from tsfault.sim.simulate import Prepared


def run_setup(
    setup: CaseSetup,
    *,
    case: str,
    extra: dict[str, Any] | None = None,
    batch: Batch | None = None,
    ftc=None,
    remember: Callable[[Prepared], Any] | None = None,
) -> tuple[SimulationResult, dict[str, Any]]:
    """Simulate ``setup`` and return ``(result, metrics)`` (the ``metrics.json`` record).

    ``batch``: a :class:`~tsfault.sim.batch.Batch` built for ``setup``'s estimator and
    controller, whose compiled kernel runs ``setup`` (same numbers, no specialising again).
    ``ftc`` (:class:`~tsfault.control.ftc.FTC`, else ``setup.ftc``): the run is the
    compensated loop, and the metrics gain the ``ftc`` object of
    :func:`tsfault.app.ftc_runs.compare` (the fault-free and uncompensated loops run beside it).
    ``remember(prep)`` is given the prepared run before it runs (the run cache,
    :func:`tsfault.app.run_cache.remember`).
    """
    ftc = ftc if ftc is not None else getattr(setup, "ftc", None)
    ftc_metrics = None
    if ftc is not None:
        from tsfault.app.ftc_figure import plot_ftc
        from tsfault.app.ftc_runs import compare

        if batch is not None:
            raise ValueError("run_setup: fault-tolerant control runs without a batch")
        ftc_metrics, results = compare(
            setup.plant, setup.scenario, estimator=setup.estimator, controller=setup.controller,
            xhat0=setup.xhat0, window=setup.eval_window, ftc=ftc,
        )  # fmt: skip
        result = results["compensated"]
        result.meta["ftc_figure"] = functools.partial(
            plot_ftc, results, setup.plant, setup.controller, ftc_metrics
        )
    elif batch is None:
        result = _simulate(setup, remember)
    else:
        if setup.estimator is not batch.estimator or setup.controller is not batch.controller:
            raise ValueError("run_setup: the batch was built for another estimator or controller")
        result = batch.simulate(setup.scenario, plant=setup.plant, xhat0=setup.xhat0)
    metrics = setup_metrics(setup, result, case=case, extra=extra)
    if ftc_metrics is not None:
        metrics["ftc"] = ftc_metrics
    return result, metrics


def setup_metrics(
    setup: CaseSetup, result: SimulationResult, *, case: str, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The ``metrics.json`` record of ``setup``'s ``result`` (see :func:`run_setup`)."""
    return summarise(
        result, case=case, window=setup.eval_window, extra=run_extra(setup, result.meta, extra)
    )


def _simulate(setup: CaseSetup, remember) -> SimulationResult:
    from tsfault.sim.simulate import METHODS, prepare, run_prepared, simulate

    if remember is None or setup.scenario.method not in METHODS:  # radau: no compiled loop
        return simulate(setup.plant, setup.scenario, estimator=setup.estimator,
                        controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
    prep = prepare(setup.plant, setup.scenario, estimator=setup.estimator,
                   controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
    remember(prep)
    return run_prepared(prep)


def run_extra(
    setup: CaseSetup, result_meta: dict[str, Any], extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """What ``metrics.json`` adds to :func:`~tsfault.metrics.summarise` for a run of
    ``setup``: seed, noise, τ, a parametric fault's reference (from ``result_meta``), the
    setup's notes and ``extra``."""
    return {
        "seed": setup.scenario.seed,
        "noise_power": getattr(setup.scenario.process_noise, "power", 0.0),
        "noise": noise_used(setup.plant, setup.scenario),
        "tau": None if setup.estimator is None else setup.estimator.tau,
        **{k: result_meta[k] for k in ("parametric_fault",) if k in result_meta},
        **setup.notes,
        **(extra or {}),
    }


def noise_used(plant, sc) -> dict[str, Any]:
    """The noise a run of ``plant`` under the scenario ``sc`` uses, per channel:
    ``{"process": {state: {"power", "sigma"}}, "measurement": {output: {...}},
    "sample_time": {...}}`` (empty tables without noise)."""
    out: dict[str, Any] = {"process": {}, "measurement": {}, "sample_time": {}}
    for key, spec, names in (
        ("process", sc.process_noise, plant.state_names),
        ("measurement", sc.measurement_noise, plant.output_names),
    ):
        if spec is not None and spec.power > 0:
            out[key] = spec.describe(names)
            out["sample_time"][key] = spec.sample_time
    return out


#: The metrics that say what ran, repeated in a run folder's manifest.
WHAT_RAN = ("case", "estimator", "method", "dt", "steps", "t_final", "seed", "status")


def write_run(
    result: SimulationResult,
    metrics: dict[str, Any],
    out: Path,
    *,
    every: int | None = 1,
    manifest: bool = True,
    also: Callable[[Path], Sequence[Path]] | None = None,
) -> tuple[Path, Path]:
    """Write ``out/metrics.json`` and ``out/trajectory.csv`` (every ``every``-th sample;
    ``None``: the stride :func:`tsfault.io.trajectory.default_every` gives for the run's planned
    samples,
    ``steps + 1``, i.e. at most :data:`tsfault.io.trajectory.MAX_ROWS` rows), each
    whole (a fault-tolerant-control run also ``out/ftc.png``, its three loops overlaid), then
    ``out/manifest.json`` (:func:`tsfault.io.run_folder.recording`; ``manifest = False`` for a
    caller that writes more files into the folder under its own manifest). ``also(out)``
    writes more files of the run (its figures) before the manifest and returns their paths.
    :func:`tsfault.read_run` loads the folder back."""
    out = Path(out)
    if every is None:
        every = default_every(result.steps + 1)
    what = {k: metrics[k] for k in WHAT_RAN if k in metrics}
    with recording(out, what) if manifest else contextlib.nullcontext([]) as written:
        written += [
            write_json(metrics, out / "metrics.json"),
            write_trajectory(result, out / "trajectory.csv", every=every),
        ]
        figure = result.meta.get("ftc_figure")
        if figure is not None:
            figure(out / "ftc.png")
            written.append(out / "ftc.png")
        if also is not None:  # more files of the run (figures), before the manifest
            written += also(out)
    return written[0], written[1]
