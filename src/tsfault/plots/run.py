"""Figures of any run: ``simulate``/``run --plot`` and ``tsfault plot DIR``.

:func:`write_figures` draws, with :mod:`tsfault.plots.core`, the fault estimate against the
fault, the state errors and the states of a result, labelled with the plant's declared names
(``result.meta["names"]``), as ``fault.<fmt>``, ``state_errors.<fmt>`` and ``states.<fmt>``
(PNG by default, SVG or PDF on request). :func:`load_run` reads a run folder
(``metrics.json`` and ``trajectory.csv``) back into a result, so the figures can be drawn
from files written earlier.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tsfault.errors import DataFileError, InvalidValueError
from tsfault.io.run_folder import result_from_columns
from tsfault.io.trajectory import read_trajectory
from tsfault.plots.core import FORMATS, plot_fault_estimate, plot_state_errors, plot_states
from tsfault.sim.columns import result_columns
from tsfault.sim.result import SimulationResult


def write_figures(
    result: SimulationResult,
    out: str | Path,
    *,
    title: str,
    fmt: str = "png",
    units: dict[str, str] | None = None,
) -> list[Path]:
    """Write the figures of ``result`` into the folder ``out``; their paths (no state errors
    for a result without recorded states, e.g. an estimate on a plain log).

    ``units``: by declared state or input name (``[plant] units`` of a configuration, which
    ``metrics.json`` repeats); the axes of the states and the faults carry them."""
    if fmt not in FORMATS:
        raise InvalidValueError(f"figure format {fmt!r}; expected one of {', '.join(FORMATS)}")
    out = Path(out)
    units = units or {}
    cols = result_columns(result)
    names = result.meta.get("names") or {}
    states = list(names.get("states") or cols["x"])
    inputs = list(names.get("inputs") or cols["u"])
    labels = list(cols["x"])
    s_units = [units.get(s, "") for s in states]
    paths = [
        plot_fault_estimate(
            result,
            out / f"fault.{fmt}",
            title=f"{title}: fault estimate",
            fault_unit=[units.get(a, "") for a in inputs],
            channel_names=inputs,
        )
    ]
    if np.any(np.isfinite(result.x)):  # a log without recorded states has no state error
        paths.append(
            plot_state_errors(
                result,
                out / f"state_errors.{fmt}",
                title=f"{title}: state errors",
                state_labels=labels,
                units=s_units,
            )
        )
    paths.append(
        plot_states(
            result,
            out / f"states.{fmt}",
            title=f"{title}: states",
            state_labels=labels,
            units=s_units,
        )
    )
    return paths


def load_run(folder: str | Path) -> tuple[SimulationResult, dict]:
    """``(result, metrics)`` of a run folder written by ``simulate``, ``run`` or ``estimate``."""
    folder = Path(folder)
    traj, mpath = folder / "trajectory.csv", folder / "metrics.json"
    if not folder.is_dir():
        raise DataFileError(f"{folder}: no such run folder")
    if not traj.is_file():
        raise DataFileError(f"{folder}: no trajectory.csv (write one with --out)")
    cols = read_trajectory(traj)
    try:
        metrics = json.loads(mpath.read_text(encoding="utf-8")) if mpath.is_file() else {}
    except ValueError as exc:  # not JSON, or not UTF-8
        raise DataFileError(f"{mpath}: not a metrics file of tsfault ({exc})") from None
    if not isinstance(metrics, dict):
        raise DataFileError(f"{mpath}: not a metrics file of tsfault (not a JSON object)")
    return result_from_columns(cols, metrics, where=traj), metrics
