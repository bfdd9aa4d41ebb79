"""``run_config``: simulate a configuration file, summarise it, write the files.

The same steps and files as ``tsfault simulate`` (``metrics.json`` by
:func:`tsfault.metrics.summarise`, ``trajectory.csv`` by :func:`tsfault.io.write_trajectory`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tsfault.config.load import Config, _as_config, build_setup
from tsfault.io import write_json, write_trajectory
from tsfault.metrics import summarise
from tsfault.sim.simulate import simulate


def run_config(
    path: Config | str | Path,
    out: Path | None = None,
    *,
    every: int = 1,
    t_final: float | None = None,
    dt: float | None = None,
    seed: int | None = None,
    method: str | None = None,
) -> dict[str, Any]:
    """Simulate the configuration ``path`` (a file or a loaded :class:`Config`).

    Returns the ``metrics.json`` record (``case`` is the configuration's name; ``config`` its
    file). With ``out``, writes ``out/metrics.json`` and ``out/trajectory.csv`` (every
    ``every``-th sample). ``t_final``, ``dt``, ``seed``, ``method`` override ``[simulation]``.
    A run that diverges is reported in the metrics (``status = "diverged"``), not raised.
    """
    config = _as_config(path)
    setup = build_setup(config, t_final=t_final, dt=dt, seed=seed, method=method)
    result = simulate(
        setup.plant,
        setup.scenario,
        estimator=setup.estimator,
        controller=setup.controller,
        xhat0=setup.xhat0,
    )
    metrics = summarise(
        result,
        case=config.name,
        window=setup.eval_window,
        extra={
            "seed": setup.scenario.seed,
            "noise_power": getattr(setup.scenario.process_noise, "power", 0.0),
            "tau": getattr(setup.estimator, "tau", None),
            **setup.notes,
        },
    )
    if out is not None:
        out = Path(out)
        write_json(metrics, out / "metrics.json")
        write_trajectory(result, out / "trajectory.csv", every=every)
    return metrics
