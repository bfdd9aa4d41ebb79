"""One call from a case name or a TOML file to a finished run: :func:`run` returns a
:class:`Run`, which :func:`read_run` also returns for a folder the run (or the CLI) wrote.

The idiom is that of pandas and python-control: a value with its numbers (``.metrics``), its
data (``.to_pandas()``, units in ``attrs``), a figure (``.plot(ax=None)`` returns the
Figure) and a way to keep it (``.save(dir)``)::

    import tsfault
    run = tsfault.run("ex2-s2", t_final=5.0)
    run.metrics["fault_rmse"]
    df = run.to_pandas()                  # df.attrs["units"]["mu_tau1"] == "N·m"
    fig = run.plot()                      # or run.plot(ax=axes) on axes of your own
    run.save("out/ex2")
    again = tsfault.read_run("out/ex2")   # the same type
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from tsfault.errors import InvalidValueError
from tsfault.io import run_folder
from tsfault.sim.columns import trajectory_array, trajectory_columns
from tsfault.sim.result import SimulationResult

#: The keyword overrides of :func:`run` (``None`` keeps the case's or the file's value).
OVERRIDES = ("dt", "t_final", "seed", "method", "noise_power", "tau", "allow_partial_step")


@dataclass(frozen=True)
class Run:
    """One finished run: ``result`` (the :class:`~tsfault.sim.result.SimulationResult`),
    ``metrics`` (the ``metrics.json`` record, read-only), ``trajectory`` (column name ->
    read-only array, the columns of ``trajectory.csv``); a run read from a folder also has
    its ``path`` and ``manifest``. ``warnings``: what the run was warned about (a T–S model
    far from the plant, a poor estimate)."""

    result: SimulationResult
    metrics: Mapping[str, Any]
    path: Path | None = None
    manifest: Mapping[str, Any] | None = None
    warnings: tuple[str, ...] = ()
    columns: Mapping[str, np.ndarray] | None = field(default=None, repr=False, compare=False)
    setup: Any = field(default=None, repr=False, compare=False)  # None for a stored run

    @property
    def trajectory(self) -> Mapping[str, np.ndarray]:
        """Column name -> read-only array: the file's columns for a run read from a folder,
        else the columns ``trajectory.csv`` would have (every sample)."""
        if self.columns is not None:
            return self.columns
        data = trajectory_array(self.result)
        out = {}
        for j, name in enumerate(trajectory_columns(self.result)):
            column = data[:, j].copy()
            column.setflags(write=False)
            out[name] = column
        return MappingProxyType(out)

    @property
    def units(self) -> dict[str, str]:
        """The declared units by signal name (``[plant] units``; a built-in case's own)."""
        return dict(self.metrics.get("units") or {})

    @property
    def name(self) -> str:
        return str(self.metrics.get("case") or (self.path.name if self.path else "run"))

    def to_pandas(self):
        """The trajectories as a DataFrame indexed by ``t`` [s] (the columns of
        ``trajectory.csv``); ``attrs["units"]`` maps each column to its unit, ``attrs["case"]``
        and ``attrs["estimator"]`` say what ran. Needs the extra ``tsfault[pandas]``."""
        from tsfault.interop.pandas import result_to_frame

        frame = result_to_frame(self.result, self.units)
        frame.attrs["case"] = self.name
        frame.attrs["estimator"] = str(self.metrics.get("estimator", ""))
        return frame

    def plot(self, ax=None, *, kind: str = "fault"):
        """The run's figure, returned as a :class:`matplotlib.figure.Figure`: ``kind =
        "fault"`` (μ and μ̂ per channel), ``"state_errors"`` or ``"states"``, labelled with the
        declared names and units. ``ax``: the axes to draw on, one per subplot (e.g. from
        ``matplotlib.pyplot.subplots(m, 1)``); the figure of those axes is returned."""
        from tsfault.plots.core import plot_fault_estimate, plot_state_errors, plot_states

        units, names = self.units, self.result.meta.get("names") or {}
        states = list(names.get("states") or ())
        inputs = list(names.get("inputs") or ())
        if kind == "fault":
            return plot_fault_estimate(
                self.result, title=self.name, ax=ax, channel_names=inputs or None,
                fault_unit=[units.get(a, "") for a in inputs] if inputs else "",
            )  # fmt: skip
        draw = {"state_errors": plot_state_errors, "states": plot_states}.get(kind)
        if draw is None:
            raise InvalidValueError(
                f"plot kind = {kind!r}; expected 'fault', 'state_errors' or 'states'"
            )
        s_units = [units.get(s, "") for s in states] if states else None
        return draw(self.result, title=self.name, ax=ax, units=s_units)

    def save(
        self, out: str | Path, *, every: int | None = None, figures: bool = False,
        fmt: str = "png",
    ) -> Path:  # fmt: skip
        """Write the run folder ``out`` (``metrics.json``, ``trajectory.csv`` with every
        ``every``-th sample, by default at most 10000 rows; ``figures``: the three figures
        too, in the format ``fmt``; the manifest last), which :func:`read_run` and
        ``tsfault plot`` read; returns ``out``."""
        from tsfault.app.runner import write_run

        out = Path(out)
        also = None
        if figures:
            from tsfault.plots.run import write_figures

            def also(folder: Path):
                return write_figures(
                    self.result, folder, title=self.name, fmt=fmt, units=self.units
                )

        write_run(self.result, plain(self.metrics), out, every=every, also=also)
        return out


def plain(value: Any) -> Any:
    """A read-only record as plain dicts and lists (for JSON)."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [plain(v) for v in value]
    return value


def run(case_or_toml: str | Path, *, warn: bool = True, ftc=None, **overrides) -> Run:
    """Run a built-in case (``"ex2-s2"``, see ``tsfault cases``) or a TOML configuration and
    return the :class:`Run`: the same run, metrics and warnings as ``tsfault run``.

    ``overrides``: ``dt``, ``t_final``, ``seed``, ``method``, ``noise_power``, ``tau`` and
    ``allow_partial_step``, as the command's options; ``ftc`` a
    :class:`~tsfault.control.ftc.FTC` request. ``warn``: issue the run's warnings as Python
    warnings (they are in ``Run.warnings`` either way). A diverged run is returned
    (``metrics["status"] == "diverged"``), not raised."""
    from tsfault.app import run_cache

    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise InvalidValueError(
            f"tsfault.run() got the override(s) {', '.join(unknown)}; expected "
            f"{', '.join(OVERRIDES)} or ftc"
        )
    ran = run_cache.run(str(case_or_toml), overrides, ftc=ftc)  # a stored run, or prepared now
    notes = list(ran.warnings)
    quality = quality_warning(ran.metrics, ran.setup, str(case_or_toml), ftc=ftc)
    if quality is not None:
        notes.append(quality)
    if warn:
        for text in notes:
            warnings.warn(text, UserWarning, stacklevel=2)
    setup = None if ran.cached else ran.setup()  # a stored run built no setup
    record = run_folder.frozen_record(ran.metrics)
    return Run(ran.result, record, warnings=tuple(notes), setup=setup)


def quality_warning(metrics: dict, setup_of, spec: str, *, ftc=None) -> str | None:
    """On a ``poor`` or ``useless`` run: add ``noise_gain`` (the estimator's noise gain along
    this run, :func:`tsfault.analysis.noise_gain.noise_gain`) to ``metrics`` and return the
    warning, which names it and the tune command; else None. ``setup_of()`` is the run's
    setup (built only here for a stored run, :mod:`tsfault.app.run_cache`)."""
    from tsfault.analysis.quality import warning_text

    if metrics.get("quality") not in ("poor", "useless"):
        return None
    noise = None
    setup = setup_of()
    if ftc is None and getattr(setup, "ftc", None) is None:
        from tsfault.analysis.noise_gain import noise_gain

        noise = noise_gain(setup).as_dict()
        metrics["noise_gain"] = noise
    return warning_text(metrics, spec, noise)


def read_run(folder: str | Path) -> Run:
    """Load the run folder ``folder`` (written by :meth:`Run.save` or ``tsfault run/simulate/
    estimate --out``) as a :class:`Run`; refuses (:class:`~tsfault.errors.RunFolderError`) an
    unfinished or changed folder."""
    record = run_folder.read_record(folder)
    result = run_folder.result_from_columns(
        record.trajectory, record.metrics, where=Path(folder) / "trajectory.csv"
    )
    return Run(
        result, record.metrics, path=record.path, manifest=record.manifest,
        columns=record.trajectory,
    )  # fmt: skip
