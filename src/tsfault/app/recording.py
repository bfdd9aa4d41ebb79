"""An estimator on a plain log: which columns, where the premises come from, which window.

:func:`estimate_log` reads a log (:func:`tsfault.io.datalog.read_log`), finds the time, input
and output columns (declared names, the canonical ``u1``/``y1`` of ``trajectory.csv``, or a
``columns`` mapping), optionally the recorded states ``x`` and a known fault ``mu``, puts an
irregular log on a uniform step (``resample``) and runs the estimator
(:func:`tsfault.sim.estimate.estimate_from_data`).

Premise variables. An estimator that takes them from the measured state needs states; a log
of ``t, u, y`` has none. With ``premise_source = "auto"`` they come from the recorded states
if the log has them, else from the outputs when every state the premise variables use is an
affine function of one output (``y_k = a x_i + b``, e.g. the robot's angles), else from the
estimate ``x̂`` (with a warning: the weights then follow the estimate, not the plant).

The evaluation window is counted from the log's first sample, so a log that starts at
t = 100 s is scored on [100 + lo, 100 + hi] s; a window past the log's end is cut to it (with
a warning, unless the log ends within one sample step of the window's end, as a
``trajectory.csv`` written one sample in N does), and one that holds no sample is an error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tsfault.app.cases import CaseSetup, fit_window
from tsfault.config.data import DataSpec
from tsfault.errors import DataColumnError, DataTimeError, InvalidValueError
from tsfault.io.datalog import Log, is_uniform, read_log, resample, sample_times
from tsfault.sim.columns import channel_columns
from tsfault.sim.estimate import estimate_from_data
from tsfault.sim.premise_check import output_states, premise_source
from tsfault.sim.result import SimulationResult

#: Blocks of a log, in the order their columns are looked up: (block, required).
BLOCKS = (("u", True), ("y", True), ("x", False), ("mu", False))


@dataclass(frozen=True)
class Recording:
    """The estimate on a log: ``result``, the absolute evaluation ``window``, the premise
    source used, the columns read per block and the ``warnings`` to show."""

    result: SimulationResult
    window: tuple[float, float]
    premise_source: str
    columns: Mapping[str, tuple[str, ...]]
    warnings: tuple[str, ...]


def _candidates(plant) -> dict[str, list[list[str]]]:
    """Per block, per channel: the column names that may hold it, preferred first."""
    cols = channel_columns(plant.state_names, plant.input_names, plant.output_names)
    widths = {"u": plant.n_inputs, "y": plant.n_outputs, "x": plant.n_states, "mu": plant.n_inputs}
    out: dict[str, list[list[str]]] = {}
    for block, width in widths.items():
        per = []
        for j in range(width):
            names = [cols[block][j], f"{block}{j + 1}"]
            if width == 1:
                names.append(block)
            per.append(list(dict.fromkeys(names)))
        out[block] = per
    return out


def _mapping_keys(plant, candidates) -> dict[str, tuple[str, int]]:
    """Every key a ``columns`` mapping may use -> (block, channel)."""
    keys: dict[str, tuple[str, int]] = {}
    for block, per in candidates.items():
        for j, names in enumerate(per):
            for name in names:
                keys.setdefault(name, (block, j))
    return keys


def select_columns(
    plant, log: Log, columns: Mapping[str, str]
) -> tuple[str, dict[str, list[str] | None]]:
    """``(time column, {block: [log column per channel] or None})`` of ``log``.

    ``columns`` maps ``t``, channel names or block names to log columns (see
    :mod:`tsfault.config.data`). DataColumnError for an unknown key, a mapped column the log
    lacks, or a required block (``u``, ``y``) that is missing or only partly present.
    """
    cand = _candidates(plant)
    keys = _mapping_keys(plant, cand)
    chosen: dict[tuple[str, int], str] = {}
    t_col = "t"
    for key, col in columns.items():
        if col not in log:
            raise DataColumnError(
                f"{log.path}: the mapping {key}={col} names a column the log does not have; "
                f"columns: {', '.join(log.names)}"
            )
        if key == "t":
            t_col = col
        elif key in keys:
            chosen[keys[key]] = col
        else:
            raise DataColumnError(
                f"columns: {key!r} is not a channel of {plant.name!r}; expected t or one of "
                f"{', '.join(sorted(keys))}"
            )
    if t_col not in log:
        raise DataColumnError(
            f"{log.path}: no time column 't'; columns: {', '.join(log.names)} "
            "(map one with --columns t=NAME)"
        )
    found: dict[str, list[str] | None] = {}
    for block, required in BLOCKS:
        per = []
        for j, names in enumerate(cand[block]):
            col = chosen.get((block, j)) or next((c for c in names if c in log), None)
            per.append(col)
        missing = [cand[block][j][0] for j, c in enumerate(per) if c is None]
        if not missing:
            found[block] = per
        elif required or len(missing) < len(per):
            raise DataColumnError(
                f"{log.path}: no column for {block} channel(s) {', '.join(missing)}; columns: "
                f"{', '.join(log.names)} (name them as declared, as {block}1.., or map them "
                f"with --columns {missing[0]}=NAME)"
            )
        else:
            found[block] = None
    return t_col, found


def premise_plan(setup: CaseSetup, source: str, has_x: bool):
    """``(estimator, source used, output map or None, warnings)`` for the premise source."""
    est = setup.estimator
    model = None if est is None else est.model
    own = premise_source(est)
    if model is None or model.n_rules <= 1 or (source == "auto" and own == "estimate"):
        return est, own, None, ()
    if source == "estimate":
        return replace(est, premise_source="estimate"), "estimate", None, ()
    stateful = est if own == "state" else replace(est, premise_source="state")
    if source == "state" or (source == "auto" and has_x):
        if not has_x:
            raise DataColumnError(
                "premise_source = 'state' needs the recorded states (columns x1.. or the state "
                "names) in the log"
            )
        return stateful, "state", None, ()
    omap = output_states(setup.plant, model.premise.variables)
    if omap is not None:
        return stateful, "output", omap, ()
    if source == "output":
        raise InvalidValueError(
            f"premise_source = 'output': the premise variables {list(model.premise.variables)} "
            "use a state that is not an affine function of one output; use 'estimate', or "
            "record the states"
        )
    warning = (
        f"the log has no states and the premise variables {list(model.premise.variables)} are "
        "not functions of the outputs: the rule weights are taken from the estimate x̂ "
        "(premise_source = 'estimate'; --premise-source chooses)"
    )
    return replace(est, premise_source="estimate"), "estimate", None, (warning,)


def _window(spec: DataSpec, setup: CaseSetup, t: np.ndarray, path) -> tuple[tuple, list[str]]:
    lo, hi = spec.eval_window or setup.eval_window
    span = float(t[-1] - t[0])
    notes = []
    if lo >= span:
        raise DataTimeError(
            f"{path}: the evaluation window [{lo:g}, {hi:g}] s after the log start starts "
            f"after the log ends ({span:g} s long); give --eval-window inside it"
        )
    if hi > span * (1 + 1e-9):
        cut = hi - span
        lo, hi = fit_window((lo, hi), span)
        # a log that ends within its last sample step of the window's end (a trajectory.csv
        # written one sample in N) covers the window as far as its samples go: no warning
        step = float(t[1] - t[0]) if t.size > 1 else 0.0
        if cut > step * (1 + 1e-6):
            notes.append(
                f"the evaluation window is cut to [{lo:g}, {hi:g}] s after the log start (the "
                f"log lasts {span:g} s)"
            )
    return (float(t[0] + lo), float(t[0] + hi)), notes


def _step_note(t: np.ndarray, dt: float) -> list[str]:
    """A note when the log's step is coarser than the case's: the estimator integrates at the
    log's step, so its estimate is not the closed loop's (a ``trajectory.csv`` written one
    sample in N replays with N times the step; written with ``--every 1`` it replays within
    about 1e-6 of the run, while one sample in 11 of ex2-s2 differed by 7 % in μ̂)."""
    if t.size < 2:
        return []
    step = float(t[1] - t[0])
    if step <= dt * (1 + 1e-6):
        return []
    return [
        f"the log's step {step:.6g} s is {step / dt:.3g} times the case's dt {dt:g} s: the "
        "estimator integrates at the log's step, so its estimate differs from a run at dt "
        "(a tsfault run written with --every 1 replays at its own step)"
    ]


def estimate_log(
    setup: CaseSetup,
    path: str | Path,
    *,
    spec: DataSpec | None = None,
    method: str = "rk4",
    name: str = "",
) -> Recording:
    """Run ``setup``'s estimator on the log at ``path`` (see the module docstring)."""
    if setup.estimator is None:
        raise InvalidValueError(f"{name or 'the case'} has no estimator to run on the data")
    spec = spec or DataSpec()
    plant = setup.plant
    log = read_log(path)
    t_col, cols = select_columns(plant, log, spec.columns)
    t = sample_times(log, t_col)
    blocks = {b: np.column_stack([log.column(c) for c in v]) for b, v in cols.items() if v}
    warnings: list[str] = []
    if spec.resample is not None:
        names = list(blocks)
        stacked = np.column_stack([blocks[b] for b in names])
        t, stacked = resample(t, stacked, spec.resample)
        widths = np.cumsum([0] + [blocks[b].shape[1] for b in names])
        blocks = {b: stacked[:, widths[i] : widths[i + 1]] for i, b in enumerate(names)}
    elif not is_uniform(t):
        d = np.diff(t)
        odd = int(np.argmax(np.abs(d - d[0]) > 1e-6 * d[0])) + 1
        raise DataTimeError(
            f"{log.path}: the sample times are not evenly spaced (steps from {d.min():.6g} to "
            f"{d.max():.6g} s; line {log.line[odd]} is the first off the step {d[0]:.6g} s); "
            "give --resample DT to interpolate the log on a uniform step"
        )
    warnings += _step_note(t, setup.scenario.dt)
    est, source, omap, notes = premise_plan(setup, spec.premise_source, "x" in blocks)
    warnings += notes
    premise_x = None
    if omap is not None:
        premise_x = np.full((t.shape[0], plant.n_states), np.nan)
        for i, (k, a, b) in omap.items():
            premise_x[:, i] = (blocks["y"][:, k] - b) / a
    window, notes = _window(spec, setup, t, log.path)
    warnings += notes
    result = estimate_from_data(
        plant, est, t, blocks["u"], blocks["y"],
        x=blocks.get("x"), mu=blocks.get("mu"), xhat0=setup.xhat0, method=method,
        premise_x=premise_x,
    )  # fmt: skip
    return Recording(
        result=result,
        window=window,
        premise_source=source,
        columns={"t": (t_col,), **{b: tuple(v) for b, v in cols.items() if v}},
        warnings=tuple(warnings),
    )
