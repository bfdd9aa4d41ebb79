"""``tsfault detect``: set detection thresholds from fault-free runs, evaluate on the fault.

The setup is a built-in case or a TOML configuration with its own estimator and controller,
or, with ``estimator``, a bench case (``tsfault bench``'s aliases, a built-in case or a
configuration) watched by that estimator kind's default tuning in the bench's closed loop (the
controller on the true state). The detection itself is :mod:`tsfault.detection.study`; this
module builds the setup, runs the study, writes ``detection.json`` and ``metrics.json`` (the
faulty run's metrics with a ``detection`` object) and formats the short table.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from tsfault.detection.study import DetectionSettings, run_study
from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.io.trajectory import write_json
from tsfault.metrics import summarise
from tsfault.sim.signals import NoiseSpec


def _is_config(name: str) -> bool:
    from tsfault.app.resolve import is_config

    return is_config(name)


def _own_setup(target: str, *, noise_power, seed, t_final):
    """``(plant, scenario, estimator, controller, xhat0, window)`` of a case or configuration."""
    if _is_config(target):
        from tsfault.app.resolve import example_path
        from tsfault.config import build_setup

        path = example_path(target) or Path(target)
        setup = build_setup(path, t_final=t_final, seed=seed)
        if noise_power is not None:
            n = setup.plant.n_states
            noise = NoiseSpec(noise_power, 1e-3, tuple(range(n))) if noise_power > 0 else None
            setup = replace(setup, scenario=replace(setup.scenario, process_noise=noise))
    else:
        from tsfault.app.cases import build_case

        setup = build_case(target, seed=seed, t_final=t_final, noise_power=noise_power)
    if setup.estimator is None:
        raise NotApplicableError(f"{target} has no estimator to watch")
    return setup


def _bench_setup(target: str, kind: str, *, noise_power, seed, t_final):
    """The bench's setup of ``target`` for estimator ``kind`` (default noise: the case's own)."""
    from tsfault.app.cases import CaseSetup, build_case
    from tsfault.bench.cases import DEFAULT_CASES, resolve_case
    from tsfault.bench.study import design

    case = resolve_case(target, t_final=t_final)
    if noise_power is None:
        spec = DEFAULT_CASES.get(target, target)
        if case.source.startswith("configuration"):
            noise_power = case.noise.power if case.noise is not None else 0.0
        else:
            own = build_case(spec).scenario.process_noise
            noise_power = own.power if own is not None else 0.0
    scenario = case.scenario_at(noise_power)
    if seed is not None:
        scenario = replace(scenario, seed=seed)
    est, status, reason, _t = design(kind, case, scenario)
    if est is None:
        raise NotApplicableError(f"estimator {kind!r} on {case.name}: {status}: {reason}")
    return CaseSetup(
        plant=case.plant, scenario=scenario, estimator=est, controller=case.controller,
        xhat0=case.xhat0, eval_window=case.eval_window, notes={"loop": "bench (x feedback)"},
    )  # fmt: skip


def detect(
    target: str,
    settings: DetectionSettings,
    *,
    estimator: str | None = None,
    noise_power: float | None = None,
    seed: int | None = None,
    t_final: float | None = None,
    jobs: int = 1,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(detection record, metrics of the faulty run with its detection object)``."""
    from tsfault.sim.batch import Batch

    if estimator is None:
        setup = _own_setup(target, noise_power=noise_power, seed=seed, t_final=t_final)
    else:
        setup = _bench_setup(target, estimator, noise_power=noise_power, seed=seed,
                             t_final=t_final)  # fmt: skip
    sc = setup.scenario
    if sc.method == "radau":
        raise InvalidValueError(f"{target}: detection runs the compiled loop; not method radau")
    batch = Batch(setup.plant, sc, estimator=setup.estimator, controller=setup.controller,
                  xhat0=setup.xhat0)  # fmt: skip
    batch.warm()
    faulty = batch.simulate(sc)
    study = run_study(batch, sc, settings, jobs=jobs, faulty=faulty)
    noise = getattr(sc.process_noise, "power", 0.0)
    record = {
        "case": target,
        "estimator": setup.estimator.name if setup.estimator is not None else estimator or "?",
        "estimator_kind": estimator,
        "noise_power": noise,
        "seed": sc.seed,
        **study,
    }
    record["warnings"] = threshold_warnings(record, faulty, setup.plant.input_names, sc)
    extra = {"seed": sc.seed, "noise_power": noise, "detection": study}
    metrics = summarise(faulty, case=target, window=setup.eval_window, extra=extra)
    return record, metrics


def threshold_warnings(record: dict[str, Any], faulty, inputs, sc) -> list[str]:
    """On a noise-free run of the fault residual: a warning for each channel whose |μ̂|
    threshold (statistic ``abs``) is above the fault's own amplitude (max |μ| of the faulty
    run), which that fault can then never cross: without noise the calibration measures only
    the fault-free runs' transients (their x0 spread), not a noise floor."""
    noisy = any(getattr(n, "power", 0.0) for n in (sc.process_noise, sc.measurement_noise))
    if noisy or record["settings"].get("residual") != "fault":
        return []
    import numpy as np

    mu = np.asarray(faulty.mu, dtype=float)
    amplitude = np.nanmax(np.abs(mu), axis=0) if mu.size else np.zeros(0)
    out = []
    for name, th in record["thresholds"].items():
        if name != "abs":  # only |μ̂| is compared in the fault's units (CUSUM sums it)
            continue
        for j, value in enumerate(th["values"]):
            if value is None or j >= amplitude.size or not value > amplitude[j]:
                continue
            out.append(
                f"the |μ̂| threshold on {inputs[j]} ({value:.4g}) is above the fault itself "
                f"(max |μ| = {amplitude[j]:.4g}): this noise-free case's calibration measured "
                "only the fault-free runs' transients (--x0-spread), so the fault cannot be "
                "detected; start the monitoring later (--monitor-from), draw a smaller "
                "--x0-spread, or give --threshold"
            )
    return out


def write_detection(record: dict[str, Any], metrics: dict[str, Any], out: Path) -> list[Path]:
    """``out/detection.json`` and ``out/metrics.json``, each written whole, then the folder's
    manifest (:func:`tsfault.io.run_folder.recording`)."""
    from tsfault.io.run_folder import recording

    out = Path(out)
    what = {"command": "detect", "case": record.get("case"), "estimator": record.get("estimator")}
    with recording(out, what) as written:
        written += [
            write_json(record, out / "detection.json"),
            write_json(metrics, out / "metrics.json"),
        ]
    return written


def _g(v, fmt: str = ".4g") -> str:
    return "—" if v is None else format(v, fmt)


def _list(values, fmt: str = ".4g") -> str:
    return "[" + ", ".join(_g(v, fmt) for v in values) + "]"


def table(record: dict[str, Any]) -> str:
    """The short text summary ``tsfault detect`` prints (isolated/first: each single-channel
    fault alarms on its own channel only / on its own channel first)."""
    w = record["window"]
    s = record["settings"]
    lines = [
        f"{record['case']}: estimator {record['estimator']}, noise power "
        f"{record['noise_power']:g}, residual {s['residual']}, hold {s['hold_s']:g} s, "
        f"monitoring [{w[0]:g}, {w[1]:g}] s",
        f"  requested false-alarm rate {s['rate_per_h']:g}/h; {s['runs']} calibration and "
        f"{s['validation_runs'] or s['runs']} validation fault-free runs; onsets "
        f"{_list(record['onsets_s'], 'g')} s",
        f"  {'statistic':<10} {'threshold':<22} {'FAR /h (alarmed/runs)':<24} "
        f"{'delay [s]':<22} {'missed':>6} {'false':>6} {'isolated/first':>15}",
    ]
    for name, th in record["thresholds"].items():
        far = record["false_alarms"][name]
        run = record["faulty_run"][name]
        iso = record["isolation"]
        iso = f"{iso['isolated'][name]}/{iso['first_alarm_isolated'][name]}" if iso else None
        far_text = f"{far['rate_per_h']:.3g} ({far['alarmed_runs']}/{far['runs']})"
        lines.append(
            f"  {name:<10} {_list(th['values']):<22} {far_text:<24} "
            f"{_list(run['detection_delay_s']):<22} {run['missed_detections']:>6} "
            f"{run['false_alarms']:>6} {'—' if iso is None else iso:>15}"
        )
    return "\n".join(lines)
