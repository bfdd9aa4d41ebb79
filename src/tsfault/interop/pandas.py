"""A :class:`~tsfault.sim.result.SimulationResult` as a pandas DataFrame (extra ``[pandas]``)."""

from __future__ import annotations

from collections.abc import Mapping

from tsfault.interop._optional import require
from tsfault.sim.columns import result_columns, trajectory_array, trajectory_columns
from tsfault.sim.result import SimulationResult


def column_units(result: SimulationResult, units: Mapping[str, str] | None) -> dict[str, str]:
    """The unit of each column of ``trajectory.csv`` from the units of the declared names
    (``[plant] units``, which ``metrics.json`` repeats): a state's for the state and its
    estimate, an input's for the input, its fault and the fault's estimate, an output's for
    the output; ``t`` is in seconds. A column whose name has no declared unit is left out."""
    units = dict(units or {})
    names = result.meta.get("names") or {}
    cols = result_columns(result)
    out = {"t": "s"}
    pairs = (
        ("states", ("x", "xhat")),
        ("inputs", ("u", "mu", "muhat")),
        ("outputs", ("y",)),
    )
    for key, blocks in pairs:
        declared = list(names.get(key) or cols[blocks[0]])
        for block in blocks:
            for name, column in zip(declared, cols[block], strict=False):
                if units.get(name):
                    out[column] = units[name]
    return out


def result_to_frame(result: SimulationResult, units: Mapping[str, str] | None = None):
    """A DataFrame indexed by ``t`` (seconds), one column per recorded signal, named as in
    ``trajectory.csv``: the plant's declared names (:func:`tsfault.sim.columns.trajectory_columns`;
    ``x1..``, ``xhat1..``, ``u1..``, ``y1..``, ``mu1..``, ``muhat1..`` for the default names).
    The values are copies (the result's arrays stay read-only).

    ``units`` (by declared name, as ``[plant] units``; default ``result.meta["units"]``):
    ``frame.attrs["units"]`` maps each column (and ``t``) to its unit (:func:`column_units`).
    """
    pd = require("pandas", "pandas", "SimulationResult.to_pandas()")
    columns = trajectory_columns(result)
    data = trajectory_array(result)
    frame = pd.DataFrame(data[:, 1:].copy(), columns=columns[1:])
    frame.index = pd.Index(data[:, 0].copy(), name="t")
    if units is None:
        units = result.meta.get("units")
    frame.attrs["units"] = column_units(result, units)
    return frame
