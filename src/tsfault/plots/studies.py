"""Figures of a study: the distribution of a Monte Carlo study's fault RMSE, and the map of
a sweep's fault RMSE over noise power and τ.

Both read the study's rows (the metrics of each run, as ``montecarlo.json`` and
``sweep.json`` hold them) once, through :mod:`tsfault.analysis.studies` (the numbers the
command prints), and label the axes with the faulted inputs' declared names and units. Like
:mod:`tsfault.plots.core`, each takes ``ax=`` (one Axes per fault channel) and returns the
Figure, or writes it to ``path`` and returns the path.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
from matplotlib import patheffects

from tsfault.analysis.studies import grid_cells, mc_statistics
from tsfault.plots.core import figure_axes, finish, tex_safe, with_unit, wrap_title

_BAR = "#1f4e99"
_OUTLINE = [patheffects.withStroke(linewidth=2, foreground="black")]
_MARK = "#d2691e"


class _First:
    """The rows, read once, remembering the first (its channel names and units)."""

    def __init__(self, rows: Iterable[dict[str, Any]]):
        self.rows = rows
        self.first: dict[str, Any] = {}

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for r in self.rows:
            if not self.first:
                self.first = r
            yield r

    def channels(self, m: int) -> tuple[list[str], list[str]]:
        declared = (self.first.get("channels") or {}).get("inputs") or ()
        names = [str(a) for a in declared][:m] or [f"u{j + 1}" for j in range(m)]
        units = self.first.get("units") or {}
        return names, [str(units.get(a, "")) for a in names]


def _label(names: list[str], units: list[str], j: int) -> str:
    name = names[j] if j < len(names) else str(j + 1)
    return with_unit(tex_safe(f"fault RMSE {name}"), units[j] if j < len(units) else "")


def plot_montecarlo(rows: Iterable[dict[str, Any]], path=None, *, title: str = "", ax=None):
    """Histogram of the fault RMSE of each channel over the runs that did not diverge, with
    the 5, 50 and 95 % quantiles of :func:`tsfault.analysis.studies.mc_statistics` marked;
    the title counts the runs and the diverged ones. Returns the Figure, or ``path``."""
    seen = _First(rows)
    st = mc_statistics(seen, keep=True)
    data = st.get("fault_rmse_runs")
    m = data.shape[1] if data is not None else len(seen.first.get("fault_rmse") or ()) or 1
    names, units = seen.channels(m)
    fig, axes = figure_axes(m, ax)
    for j, a in enumerate(axes):
        if data is not None:
            col = data[:, j]
            a.hist(col, bins=min(40, max(5, 2 * int(np.sqrt(col.size)))), color=_BAR, alpha=0.8)
            for q, style in (("p5", ":"), ("p50", "-"), ("p95", ":")):
                v = st[f"fault_rmse_{q}"][j]
                a.axvline(v, color=_MARK, ls=style, lw=1.2, label=f"{q} = {v:.4g}")
            a.legend(loc="upper right", fontsize=8, framealpha=0.85)
        else:
            a.text(0.5, 0.5, "no run to evaluate", ha="center", transform=a.transAxes)
        a.set_xlabel(_label(names, units, j))
        a.set_ylabel("runs")
        a.grid(True, alpha=0.3)
    head = title or str(seen.first.get("case", "montecarlo"))
    text = f"{head}: fault RMSE over {st['runs']} runs ({st['diverged']} diverged)"
    return finish(fig, axes, wrap_title(tex_safe(text)), path, own=ax is None)


def plot_sweep(rows: Iterable[dict[str, Any]], path=None, *, title: str = "", ax=None):
    """Map of the fault RMSE (mean over the seeds, :func:`tsfault.analysis.studies.grid_cells`)
    of each channel over noise power (rows) and τ (columns); a cell where a run diverged says
    "diverged". Returns the Figure, or ``path``."""
    seen = _First(rows)
    cells = grid_cells(seen)
    powers = sorted({c["noise_power"] for c in cells})
    taus = sorted({c["tau"] for c in cells})
    m = len(seen.first.get("fault_rmse") or ()) or 1
    names, units = seen.channels(m)
    grid = np.full((m, len(powers), len(taus)), np.nan)
    broken = []
    for c in cells:
        i, k = powers.index(c["noise_power"]), taus.index(c["tau"])
        if c["diverged"]:
            broken.append((i, k))
        if c["fault_rmse_mean"] is not None:
            grid[:, i, k] = c["fault_rmse_mean"]
    fig, axes = figure_axes(m, ax, height=max(3.5, min(1.4 + 2.6 * m, 9.0)))
    for j, a in enumerate(axes):
        image = a.imshow(grid[j], origin="lower", aspect="auto", cmap="viridis")
        a.set_xticks(range(len(taus)), [f"{t:g}" for t in taus])
        a.set_yticks(range(len(powers)), [f"{p:g}" for p in powers])
        a.set_xlabel(with_unit("τ", "s"))
        a.set_ylabel("noise power")
        for i, k in np.ndindex(grid[j].shape):  # the number in each cell
            v = grid[j, i, k]
            text = "diverged" if (i, k) in broken else ("—" if np.isnan(v) else f"{v:.3g}")
            a.text(k, i, text, ha="center", va="center", fontsize=8, color="#c0392b"
                   if (i, k) in broken else "white", path_effects=_OUTLINE)  # fmt: skip
        fig.colorbar(image, ax=a).set_label(_label(names, units, j))
    head = title or str(seen.first.get("case", "sweep"))
    text = f"{head}: fault RMSE (mean over seeds) by noise power and τ"
    return finish(fig, axes, wrap_title(tex_safe(text)), path, own=ax is None)
