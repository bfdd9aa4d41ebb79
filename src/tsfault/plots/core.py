"""PNG figures of a :class:`~tsfault.sim.result.SimulationResult`, in the style of the paper.

- :func:`plot_fault_estimate`: applied fault ``μ`` (solid) and its estimate ``μ̂`` (dashed), one
  subplot per fault channel (Figs. 3/4 top, Fig. 7).
- :func:`plot_state_errors`: the observer state error ``x̂ − x`` (Figs. 3/4 bottom).
- :func:`plot_states`: actual (solid) and estimated (dotted) states (Fig. 6).

Each function draws on the axes given as ``ax=`` (one per subplot, e.g. from
``matplotlib.pyplot.subplots``), or on a figure of its own; with a ``path`` it writes the
figure and returns the path, without one it returns the :class:`~matplotlib.figure.Figure`
(the idiom of pandas' and python-control's plots). A figure of its own is ``WIDTH_IN`` inches
wide at ``DPI``
(twice a screen's 110 dpi, so it is sharp on a high-density display), with its resolution in
the file, so the report shows it at its physical size. Titles are wrapped to the figure's
width (never clipped). A run that diverged before it has two samples to draw says so, with
the divergence time, on a time axis of the planned horizon (never an empty 0–1 s axis). The
figures are drawn on a :class:`matplotlib.figure.Figure` with an Agg canvas, so no global
backend is selected and ``pyplot`` is never imported. Long trajectories are decimated per
line by a min/max envelope (at most ``MAX_POINTS`` points), which keeps peaks and spikes
visible while the files stay small.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from tsfault.errors import ShapeError
from tsfault.files import atomic_path
from tsfault.sim.columns import result_columns
from tsfault.sim.result import SimulationResult

#: Largest number of points drawn per line.
MAX_POINTS = 4000
#: Figure width in inches and resolution.
WIDTH_IN = 7.0
DPI = 220
#: Font size of the figure title, in points, and its longest line in characters (about
#: ``WIDTH_IN`` inches of DejaVu Sans at that size, with a margin).
TITLE_FONTSIZE = 11
TITLE_CHARS = 72
#: Units that mean "dimensionless": printed as ``[–]``. An empty unit is not printed.
_DIMENSIONLESS = ("—", "-", "–", "1")

_MU_COLOUR = "#1f4e99"
_EST_COLOUR = "#d2691e"
_ONSET_COLOUR = "#555555"
_DIVERGED_COLOUR = "#c0392b"
_REGION_COLOUR = "#999999"


# ----------------------------------------------------------------------------- helpers


def tex_safe(text: str) -> str:
    """User text with ``$`` escaped, so that matplotlib does not parse it as mathtext."""
    return str(text).replace("$", r"\$")


def with_unit(name: str, unit: str) -> str:
    unit = str(unit).strip()
    if not unit:
        return name
    return f"{name} [–]" if unit in _DIMENSIONLESS else f"{name} [{tex_safe(unit)}]"


def decimate_indices(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of at most ``max_points`` samples of ``y`` (n_t,) that keep its envelope.

    The samples are split into ``max_points // 2`` consecutive buckets; the minimum and the
    maximum of each bucket are kept (NaNs ignored; an all-NaN bucket keeps a NaN, i.e. a gap),
    plus the first and the last sample. Indices are sorted and unique.
    """
    n = int(y.shape[0])
    if n <= max_points:
        return np.arange(n)
    n_buckets = max(max_points // 2 - 1, 1)
    k = math.ceil(n / n_buckets)
    pad = n_buckets * k - n
    lo = np.where(np.isnan(y), np.inf, y)
    hi = np.where(np.isnan(y), -np.inf, y)
    if pad:
        lo = np.concatenate([lo, np.full(pad, np.inf)])
        hi = np.concatenate([hi, np.full(pad, -np.inf)])
    offsets = np.arange(n_buckets) * k
    i_min = np.argmin(lo.reshape(n_buckets, k), axis=1) + offsets
    i_max = np.argmax(hi.reshape(n_buckets, k), axis=1) + offsets
    idx = np.unique(np.concatenate([[0, n - 1], i_min, i_max]))
    return idx[idx < n]


def _finite_or_nan(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, np.nan)


def _line(ax, t: np.ndarray, y: np.ndarray, **kwargs):
    y = _finite_or_nan(y)
    idx = decimate_indices(y)
    return ax.plot(t[idx], y[idx], **kwargs)


def detect_fault_onset(result: SimulationResult) -> float | None:
    """First time at which any channel of ``result.mu`` is nonzero, or None.

    "Nonzero" is relative to the fault's peak (``|μ| > 1e-9 max |μ|``), so that a sine that
    starts at a zero crossing (``20 sin(π t)`` from ``t = 3``) is not missed by round-off. A
    fault active from the first sample, or no fault at all, gives None.
    """
    mu = _finite_or_nan(result.mu)
    if mu.size == 0 or result.t.size == 0:
        return None
    peak = np.nanmax(np.abs(mu)) if np.any(np.isfinite(mu)) else 0.0
    if not peak > 0:
        return None
    active = np.any(np.abs(np.nan_to_num(mu)) > 1e-9 * peak, axis=1)
    i = int(np.argmax(active))
    return float(result.t[i]) if i > 0 else None


def new_figure(n_rows: int, *, height: float | None = None):
    if height is None:
        height = max(3.5, min(1.2 + 1.7 * n_rows, 8.5))
    fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def figure_axes(n_rows: int, ax, *, height: float | None = None):
    """``(figure, axes)``: a new figure of ``n_rows`` subplots, or the axes ``ax`` the caller
    gave (one Axes for one row, else a sequence of ``n_rows``) and their figure."""
    if ax is None:
        return new_figure(n_rows, height=height)
    axes = list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != n_rows or not all(hasattr(a, "plot") and hasattr(a, "figure") for a in axes):
        raise ShapeError(
            f"ax holds {len(axes)} item(s); expected {n_rows} matplotlib Axes (one per subplot)"
        )
    return axes[0].figure, axes


def finish(fig: Figure, axes, title: str, path, *, own: bool):
    """Title the figure (its suptitle, or the first of the caller's axes), then write it to
    ``path`` and return the path, or return the figure when there is no path."""
    if own:
        fig.suptitle(title, fontsize=TITLE_FONTSIZE)
    elif title:
        axes[0].set_title(title, fontsize=TITLE_FONTSIZE)
    return fig if path is None else save_figure(fig, path)


def wrap_title(text: str, width: int = TITLE_CHARS) -> str:
    """``text`` with every line wrapped at ``width`` characters (words are not split)."""
    lines = []
    for line in str(text).split("\n"):
        lines.extend(textwrap.wrap(line, width, break_long_words=False) or [""])
    return "\n".join(lines)


def _title(result: SimulationResult, title: str) -> str:
    text = wrap_title(tex_safe(title))
    if result.diverged:
        when = f" at t = {result.diverged_at:.4g} s" if result.diverged_at is not None else ""
        text = f"{text}\nDIVERGED{when}" if text else f"DIVERGED{when}"
    return text


def _too_short(result: SimulationResult) -> bool:
    """True if the run has fewer than two samples to draw (it diverged at once)."""
    return int(np.asarray(result.t).size) < 2


def _set_time_axis(ax, result: SimulationResult, time_unit: str) -> None:
    """The x label and limits: the samples' span, or, for a run too short to draw, the planned
    horizon (``steps · dt``) with a note that gives the divergence time."""
    t = _t(result)
    ax.set_xlabel(with_unit("t", time_unit))
    if not t.size:
        return
    end = t[-1]
    if _too_short(result):
        planned = float(result.steps) * float(result.dt)
        end = planned if planned > t[0] else t[0] + 1.0
    ax.set_xlim(t[0], end if end > t[0] else t[0] + 1.0)


def _short_run_note(ax, result: SimulationResult) -> None:
    if not _too_short(result):
        return
    if result.diverged and result.diverged_at is not None:
        steps = round(result.diverged_at / result.dt) if result.dt > 0 else None
        after = f" (after {steps} step{'s' if steps != 1 else ''})" if steps else ""
        _note(ax, f"diverged at t = {result.diverged_at:.4g} s{after}:\nno trajectory to plot")
    else:
        _note(ax, "fewer than two samples: nothing to plot")


def _mark_events(ax, result: SimulationResult, onset: float | None, *, label: bool) -> None:
    if onset is not None:
        ax.axvline(
            onset,
            color=_ONSET_COLOUR,
            linestyle=":",
            linewidth=1.0,
            label=f"fault onset ({onset:.4g} s)" if label else None,
        )
    if result.diverged and result.diverged_at is not None:
        ax.axvline(
            result.diverged_at,
            color=_DIVERGED_COLOUR,
            linestyle="-",
            linewidth=1.2,
            label=f"diverged ({result.diverged_at:.4g} s)" if label else None,
        )


def _note(ax, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=11,
        color="#666666",
        bbox={"facecolor": "white", "edgecolor": "#cccccc", "alpha": 0.9, "boxstyle": "round"},
    )


#: File formats by suffix: a palette PNG, or matplotlib's vector output.
FORMATS = ("png", "svg", "pdf")


def save_figure(fig: Figure, path) -> Path:
    """Render ``fig`` and write it whole (temporary name, then rename): ``.svg`` and ``.pdf``
    by ``savefig``, anything else as a 256-colour palette PNG (about a third of RGBA's size)."""
    path = Path(path)
    with atomic_path(path) as tmp:  # the file appears whole
        _render(fig, tmp, path.suffix.lower().lstrip("."))
    return path


def _render(fig: Figure, path: Path, fmt: str) -> None:
    if fmt in ("svg", "pdf"):
        fig.savefig(path, format=fmt)
        return
    canvas = fig.canvas
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    image = Image.fromarray(rgba[..., :3].copy(), mode="RGB")
    image = image.quantize(colors=256, method=Image.Quantize.FASTOCTREE)
    image.save(path, format="PNG", optimize=True, dpi=(fig.dpi, fig.dpi))


def _check_labels(result: SimulationResult, state_labels, units) -> tuple[list[str], list[str]]:
    n = result.x.shape[1]
    if state_labels is None:
        state_labels = result_columns(result)["x"]
    if units is None:
        units = [""] * n
    labels = [str(s) for s in state_labels]
    units = [str(s) for s in units]
    if len(labels) != n:
        raise ShapeError(f"state_labels has {len(labels)} entries; expected {n} (one per state)")
    if len(units) != n:
        raise ShapeError(f"units has {len(units)} entries; expected {n} (one per state)")
    return labels, units


def _has_state_estimate(result: SimulationResult) -> bool:
    return (
        result.xhat.ndim == 2
        and result.xhat.shape[1] == result.x.shape[1]
        and result.xhat.shape[1] > 0
        and bool(np.any(np.isfinite(result.xhat)))
    )


def _t(result: SimulationResult) -> np.ndarray:
    return np.asarray(result.t, dtype=float)


# ----------------------------------------------------------------------------- public


def plot_fault_estimate(
    result: SimulationResult,
    path=None,
    *,
    title: str = "",
    ax=None,
    fault_unit: str | Sequence[str] = "",
    time_unit: str = "s",
    fault_onset: float | None = None,
    clip_factor: float | None = 3.0,
    channel_names: Sequence[str] | None = None,
) -> Path:
    """Applied fault ``μ`` (solid) and estimate ``μ̂`` (dashed) per channel; write a PNG.

    The paper's Figs. 3/4 (top) and Fig. 7. ``result.mu`` and ``result.muhat`` are (n_t, m);
    one subplot per channel. The fault onset (``fault_onset``, or else the first time any
    channel of ``μ`` is nonzero) is marked by a dotted line; a diverged run is marked at
    ``result.diverged_at`` and says so in the title. A channel without an estimate (all NaN)
    shows ``μ`` and the note "no estimate".

    ``clip_factor``: when ``μ̂`` leaves the applied fault's range widened by ``clip_factor``
    times its span on either side (a diverged run, a large transient), the y axis is limited to
    that band and the subplot states the full range of ``μ̂``; ``None`` always autoscales.
    ``fault_unit``: one unit for every channel, or one per channel; ``channel_names``: the
    faulted inputs' names, shown next to ``μ`` on each axis. ``ax``: the axes to draw on (one
    per channel). Returns ``path`` as a :class:`~pathlib.Path`, or the Figure without a path.
    """
    t = _t(result)
    m = result.mu.shape[1]
    if result.muhat.shape != result.mu.shape:
        raise ShapeError(f"muhat has shape {result.muhat.shape}; expected {result.mu.shape}")
    onset = fault_onset if fault_onset is not None else detect_fault_onset(result)
    f_units = [fault_unit] * m if isinstance(fault_unit, str) else [str(u) for u in fault_unit]
    names = [""] * m if channel_names is None else [str(c) for c in channel_names]
    if len(f_units) != m or len(names) != m:
        raise ShapeError(
            f"fault_unit has {len(f_units)} and channel_names {len(names)} entries; expected {m}"
        )
    fig, axes = figure_axes(max(m, 1), ax)
    if m == 0:
        _note(axes[0], "no fault channels")
    for j in range(m):
        a = axes[j]
        mu = _finite_or_nan(result.mu[:, j])
        muhat = _finite_or_nan(result.muhat[:, j])
        sub = f"_{{{j + 1}}}" if m > 1 else ""
        _line(a, t, mu, color=_MU_COLOUR, linewidth=1.4, zorder=3, label=rf"fault $\mu{sub}$")
        has_est = bool(np.any(np.isfinite(muhat)))
        if has_est:
            _line(
                a,
                t,
                muhat,
                color=_EST_COLOUR,
                linewidth=1.2,
                linestyle="--",
                label=rf"estimate $\hat\mu{sub}$",
            )
        elif not _too_short(result):
            _note(a, "no estimate")
        _short_run_note(a, result)
        _mark_events(a, result, onset, label=True)
        if has_est and clip_factor is not None:
            _clip_to_fault(a, mu, muhat, clip_factor)
        label = rf"$\mu{sub}$" + (f" ({tex_safe(names[j])})" if names[j] else "")
        a.set_ylabel(with_unit(label, f_units[j]))
        a.grid(True, alpha=0.3)
        a.legend(loc="upper left", fontsize=8, framealpha=0.85)
    _set_time_axis(axes[-1], result, time_unit)
    return finish(fig, axes, _title(result, title), path, own=ax is None)


def _clip_to_fault(ax, mu: np.ndarray, muhat: np.ndarray, factor: float) -> None:
    if not np.any(np.isfinite(mu)):
        return
    lo, hi = float(np.nanmin(mu)), float(np.nanmax(mu))
    span = hi - lo
    if not span > 0:
        return
    band_lo, band_hi = lo - factor * span, hi + factor * span
    e_lo, e_hi = float(np.nanmin(muhat)), float(np.nanmax(muhat))
    if e_lo >= band_lo and e_hi <= band_hi:
        return
    ax.set_ylim(max(band_lo, e_lo) - 0.05 * span, min(band_hi, e_hi) + 0.05 * span)
    ax.text(
        0.99,
        0.03,
        f"axis clipped; estimate spans [{e_lo:.3g}, {e_hi:.3g}]",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=7.5,
        color=_DIVERGED_COLOUR,
    )


def plot_state_errors(
    result: SimulationResult,
    path=None,
    *,
    title: str = "",
    state_labels: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    ax=None,
    time_unit: str = "s",
) -> Path:
    """The observer state error ``x̂ − x`` per state (Figs. 3/4 bottom); write a PNG.

    ``result.x`` and ``result.xhat`` are (n_t, n); ``state_labels`` and ``units`` have one
    entry per state (``""`` or ``"—"`` for a dimensionless state). Without a state estimate
    (``xhat`` of width 0 or all NaN) the figure says "no state estimate". The fault onset and a
    divergence are marked as in :func:`plot_fault_estimate`. ``state_labels`` default to the
    run's declared state names, ``units`` to none; ``ax``: one Axes per state (one Axes
    when there is no state estimate). Returns ``path``, or the Figure without a path.
    """
    labels, units = _check_labels(result, state_labels, units)
    t = _t(result)
    n = len(labels)
    onset = detect_fault_onset(result)
    if not _has_state_estimate(result):
        fig, axes = figure_axes(1, ax, height=3.0)
        _note(axes[0], "no state estimate")
        _set_time_axis(axes[0], result, time_unit)
        return finish(fig, axes, _title(result, title), path, own=ax is None)
    fig, axes = figure_axes(n, ax)
    err = _finite_or_nan(result.xhat) - _finite_or_nan(result.x)
    for j in range(n):
        a = axes[j]
        name = tex_safe(labels[j])
        _line(a, t, err[:, j], color=_EST_COLOUR, linewidth=1.1, label="estimate − actual")
        a.axhline(0.0, color="black", linewidth=0.6, alpha=0.5)
        _short_run_note(a, result)
        _mark_events(a, result, onset, label=(j == 0))
        a.set_ylabel(with_unit(f"error {name}", units[j]), fontsize=9)
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8, framealpha=0.85)
    _set_time_axis(axes[-1], result, time_unit)
    return finish(fig, axes, _title(result, title), path, own=ax is None)


def plot_states(
    result: SimulationResult,
    path=None,
    *,
    title: str = "",
    state_labels: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    ax=None,
    time_unit: str = "s",
) -> Path:
    """Actual (solid) and estimated (dotted) states, one subplot per state (Fig. 6); a PNG.

    Without a state estimate only the actual states are drawn and each subplot's legend says
    "no estimate". When ``result.meta["region"]`` (the T–S model's premise box, one
    ``(lo, hi)`` per state) is given, its bounds that fall inside the plotted range are drawn
    as thin grey lines. ``state_labels``, ``units`` and ``ax`` as in :func:`plot_state_errors`.
    Returns ``path``, or the Figure without a path.
    """
    labels, units = _check_labels(result, state_labels, units)
    t = _t(result)
    n = len(labels)
    has_est = _has_state_estimate(result)
    onset = detect_fault_onset(result)
    region = result.meta.get("region") if isinstance(result.meta, dict) else None
    fig, axes = figure_axes(max(n, 1), ax)
    for j in range(n):
        name = tex_safe(labels[j])
        a = axes[j]
        _line(a, t, result.x[:, j], color=_MU_COLOUR, linewidth=1.3, label=f"{name} actual")
        if has_est:
            _line(
                a,
                t,
                result.xhat[:, j],
                color=_EST_COLOUR,
                linewidth=1.3,
                linestyle=":",
                label=f"{name} estimate",
            )
        else:
            a.plot([], [], " ", label="no estimate")
        _short_run_note(a, result)
        _mark_events(a, result, onset, label=(j == 0))
        _draw_region(a, region, j)
        a.set_ylabel(with_unit(name, units[j]))
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8, framealpha=0.85)
    _set_time_axis(axes[-1], result, time_unit)
    return finish(fig, axes, _title(result, title), path, own=ax is None)


def _draw_region(ax, region, j: int) -> None:
    if region is None:
        return
    try:
        bounds = [float(b) for b in region[j]]
    except (IndexError, TypeError, ValueError):
        return
    y_lo, y_hi = ax.get_ylim()
    label = "T–S model region"
    for b in bounds:
        if math.isfinite(b) and y_lo <= b <= y_hi:
            ax.axhline(
                b, color=_REGION_COLOUR, linewidth=0.8, linestyle="--", alpha=0.8, label=label
            )
            label = None
    ax.set_ylim(y_lo, y_hi)
