"""``leaderboard.html`` of ``tsfault bench``: a ranked table and one overlay figure per cell.

A *cell* is one (case, noise power). Its table ranks the estimators by ``fault_rmse_max``
(mean over the seeds), best first; then the estimators that ran without a fault estimate, then
those that diverged or failed, then those that do not apply, with their reason. Its figure
overlays every estimator's μ̂ (seed 0) on the applied μ, one subplot per fault channel, drawn
on an Agg canvas as in :mod:`tsfault.plots.core`; the PNG files are written to ``figures/`` next
to the page and embedded in it as data URIs, so the page alone is self-contained.
"""

from __future__ import annotations

import base64
import datetime as _dt
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tsfault import __version__
from tsfault.files import atomic_write
from tsfault.io.html import escape as _e
from tsfault.io.html import number as _num
from tsfault.io.html import stylesheet

#: Ranking classes, best first.
_RANKED, _NO_ESTIMATE, _FAILED, _NOT_APPLICABLE = range(4)
_MU_COLOUR = "#000000"


def _mean(values) -> float | None:
    vals = [v for v in values]
    if not vals or any(v is None for v in vals):
        return None
    return float(np.mean(vals))


def _mean_lists(values) -> list[float | None] | None:
    vals = list(values)
    if not vals or any(v is None for v in vals):
        return None
    return [_mean(col) for col in zip(*vals, strict=True)]


def worst_quality(verdicts) -> str | None:
    """The worst of the seeds' ``quality`` verdicts (``useless`` > ``poor`` > ``good``); None
    if any seed has none (a diverged or fault-free run)."""
    order = ("good", "poor", "useless")
    vs = list(verdicts)
    if not vs or any(v not in order for v in vs):
        return None
    return max(vs, key=order.index)


def _tuning(e) -> str:
    """The row's tuning (default, yours, tuned), said beside its name."""
    return f' <span class="tuning">{_e(e.get("tuning") or "default")}</span>'


def summarise_cell(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per estimator of a cell's rows (all seeds), ranked best first: seed means of
    the error columns, ``klass`` (the ranking class), ``seeds``, ``diverged`` (how many)."""
    by_kind: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_kind.setdefault(r["estimator"], []).append(r)
    entries = []
    for kind, rs in by_kind.items():
        first = rs[0]
        n_div = sum(r["status"] == "diverged" for r in rs)
        e: dict[str, Any] = {
            "estimator": kind,
            "tuning": first.get("tuning") or "default",
            "derivative": first["derivative"],
            "applicable": first["applicable"],
            "reason": next((r["reason"] for r in rs if r["reason"]), ""),
            "seeds": len(rs),
            "diverged": n_div,
            "status": first["status"] if n_div == 0 else f"diverged ({n_div} of {len(rs)})",
        }
        for key in ("fault_rmse_max", "state_rmse_max", "design_time_s", "run_time_s"):
            e[key] = _mean(r[key] for r in rs)
        for key in ("fault_rmse", "fault_bias", "fault_max_abs_error"):
            e[key] = _mean_lists(r[key] for r in rs)
        vals = [r["fault_rmse_max"] for r in rs]
        e["fault_rmse_max_range"] = (
            (min(vals), max(vals)) if len(rs) > 1 and None not in vals else None
        )
        settle = [r["settling_time_s"] for r in rs]
        e["settling_time_s"] = _mean(settle)
        e["quality"] = worst_quality(r.get("quality") for r in rs)
        e.update(_detection_summary(rs))
        if not first["applicable"]:
            e["klass"] = _NOT_APPLICABLE
        elif n_div or any(r["status"] not in ("ok", "diverged") for r in rs):
            e["klass"] = _FAILED
        elif e["fault_rmse_max"] is None:
            e["klass"] = _NO_ESTIMATE
        else:
            e["klass"] = _RANKED
        entries.append(e)
    big = float("inf")
    entries.sort(key=lambda e: (e["klass"], e["fault_rmse_max"] or big))
    for i, e in enumerate(entries):
        e["rank"] = i + 1 if e["klass"] == _RANKED else None
    return entries


def _detection_summary(rs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The detection columns over the seeds: mean delay per channel (None if a seed missed),
    missed detections summed, the cell's false-alarm rate, isolated on every seed."""
    missed = [r.get("missed_detections") for r in rs]
    iso = [r.get("isolated") for r in rs]
    return {
        "detection_delay_s": _mean_lists(r.get("detection_delay_s") for r in rs),
        "missed_detections": None if None in missed else int(sum(missed)),
        "false_alarm_rate_per_h": rs[0].get("false_alarm_rate_per_h"),
        "isolated": None if None in iso else all(iso),
    }


def detection_cells(e: dict[str, Any]) -> tuple[str, str, str]:
    """``(delay, false-alarm rate, isolated)`` texts of a summary entry."""
    delays = e.get("detection_delay_s")
    if e.get("missed_detections"):
        delay = f"missed {e['missed_detections']}"
    else:
        delay = "—" if delays is None else "; ".join(_num(v, 3) for v in delays if v is not None)
    iso = e.get("isolated")
    return delay, _num(e.get("false_alarm_rate_per_h"), 3), "—" if iso is None else str(iso).lower()


def cells(rows: Sequence[dict[str, Any]]) -> list[tuple[str, float, list[dict[str, Any]]]]:
    """``(case, noise_power, rows)`` in the rows' order."""
    out: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["case"], r["noise_power"]), []).append(r)
    return [(c, p, rs) for (c, p), rs in out.items()]


# ------------------------------------------------------------------------------ figure


def _colour(kinds: Sequence[str], kind: str):
    from matplotlib import colormaps

    i = list(kinds).index(kind) if kind in kinds else len(kinds)
    cmap = colormaps["tab10" if len(kinds) <= 10 else "tab20"]
    return cmap(i % cmap.N)


def plot_cell(bench, case: str, power: float, entries, path: Path, *, unit: str = "") -> Path:
    """μ (black, dashed, on top) and every applicable estimator's μ̂ (seed 0), one subplot per
    channel, in rank order (the best three opaque, the best on top); the y axis keeps the
    fault's range widened by its span, so that a diverging estimate does not flatten the
    others. Written atomically as a PNG."""
    from tsfault.plots.core import new_figure, tex_safe, with_unit

    traces = {
        tr.estimator: tr for tr in bench.traces if tr.case == case and tr.noise_power == power
    }
    mu = traces.get("")
    m = len(mu.t) if mu is not None else 1
    fig, axes = new_figure(max(m, 1), height=max(3.8, min(1.6 + 2.3 * m, 9.0)))
    for j in range(m):
        ax = axes[j]
        sub = f"_{{{j + 1}}}" if m > 1 else ""
        if mu is not None:
            ax.plot(mu.t[j], mu.values[j], color=_MU_COLOUR, lw=1.3, ls=(0, (5, 2)), zorder=6,
                    label=rf"fault $\mu{sub}$")  # fmt: skip
        for i, e in enumerate(entries):  # the best on top
            tr = traces.get(e["estimator"])
            if tr is None or not np.any(np.isfinite(tr.values[j])):
                continue
            rmse = e["fault_rmse"][j] if e["fault_rmse"] else None
            label = f"{e['estimator']} ({_num(rmse, 3)})" if rmse is not None else e["estimator"]
            ax.plot(tr.t[j], np.where(np.isfinite(tr.values[j]), tr.values[j], np.nan),
                    color=_colour(bench.kinds, e["estimator"]), lw=1.1,
                    alpha=0.95 if i < 3 else 0.4,
                    zorder=4 - i / (len(entries) + 1), label=tex_safe(label))  # fmt: skip
        if mu is not None and np.all(np.isfinite(mu.values[j])):
            lo, hi = float(np.min(mu.values[j])), float(np.max(mu.values[j]))
            span = hi - lo if hi > lo else max(abs(hi), 1.0)
            ax.set_ylim(lo - span, hi + span)
        ax.set_ylabel(with_unit(rf"$\mu{sub}$", unit))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, framealpha=0.85, ncol=2)
    axes[-1].set_xlabel("t [s]")
    noise = "noise-free" if power == 0 else f"noise power {power:g}"
    fig.suptitle(tex_safe(f"{case}, {noise}: fault estimates (seed 0; RMSE in legend)"),
                 fontsize=11)  # fmt: skip
    return _save_png(fig, path)


def _save_png(fig, path: Path) -> Path:
    from tsfault.plots.core import save_figure  # writes through a temporary name, then a rename

    return save_figure(fig, Path(path))


# ------------------------------------------------------------------------------ page


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "case"


def _nums(values) -> str:
    if values is None:
        return "—"
    return "; ".join(_num(v) for v in values)


def _rmse_cell(e: dict[str, Any]) -> str:
    text = _num(e["fault_rmse_max"])
    if e["fault_rmse_max_range"] is not None:
        lo, hi = e["fault_rmse_max_range"]
        text += f" ({_num(lo, 3)}–{_num(hi, 3)})"
    return text


def _settle_cell(e: dict[str, Any]) -> str:
    if e["klass"] != _RANKED:
        return "—"
    return "never" if e["settling_time_s"] is None else _num(e["settling_time_s"])


def _table(entries, *, detection: bool = False, unit: str = "") -> str:
    """The cell's table; the fault columns' headers carry the fault ``unit``. It wraps in the
    page's width, and on a narrow screen each row stacks as label: value lines (the report's
    ``table.stack``), so no column is hidden in a sideways scroll."""
    u = f" [{unit}]" if unit else ""
    labels = [
        "rank", "estimator", "derivative", f"fault RMSE max{u}", f"fault RMSE per channel{u}",
        f"bias{u}", f"max |error|{u}", "settling time [s]", "state RMSE max", "design [s]",
        "run [s]",
        *(("detection delay [s]", "false alarms [1/h]", "isolated") if detection else ()),
        "status", "quality",
    ]  # fmt: skip
    head = '<tr class="head">' + "".join(f"<th>{_e(h)}</th>" for h in labels) + "</tr>"

    def td(label: str, html: str, attrs: str = "") -> str:
        return f'<td data-label="{_e(label)}"{attrs}>{html}</td>'

    body = []
    for e in entries:
        name = f"<code>{_e(e['estimator'])}</code>{_tuning(e)}"
        if e["klass"] == _NOT_APPLICABLE:
            span = f' colspan="{len(labels) - 4}"'
            body.append(
                f'<tr class="na">{td("rank", "—")}{td("estimator", name)}'
                + td("reason", f'<span class="msg">{_e(e["reason"])}</span>', span)
                + f'{td("status", _e(e["status"]))}{td("quality", "—")}</tr>'
            )
            continue
        cls = ' class="diverged"' if e["klass"] == _FAILED else ""
        status = _e(e["status"]) + (
            f'<span class="msg">{_e(e["reason"])}</span>' if e["reason"] else ""
        )
        if e["klass"] == _NO_ESTIMATE:
            status += '<span class="msg">no fault estimate</span>'
        values = [
            (str(e["rank"] or "—"), ""), (name, ""), (_e(e["derivative"]), ""),
            (f"<b>{_e(_rmse_cell(e))}</b>", " class=num"),
            *((_e(v), " class=num") for v in (
                _nums(e["fault_rmse"]), _nums(e["fault_bias"]), _nums(e["fault_max_abs_error"]),
                _settle_cell(e), _num(e["state_rmse_max"]), _num(e["design_time_s"], 3),
                _num(e["run_time_s"], 3), *(detection_cells(e) if detection else ()),
            )),
            (status, ""), (_e(e.get("quality") or "—"), ""),
        ]  # fmt: skip
        pairs = zip(labels, values, strict=True)
        cells = "".join(td(label, html, attrs) for label, (html, attrs) in pairs)
        body.append(f"<tr{cls}>{cells}</tr>")
    return f'<table class="stack wrap">{head}\n' + "\n".join(body) + "</table>"


def _settings_table(bench) -> str:
    s = bench.settings
    items = [
        ("tsfault", __version__),
        ("date", _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")),
        ("closed loop", s.get("loop", "")),
        ("cases", "; ".join(f"{k}: {v}" for k, v in s.get("cases", {}).items())),
        ("estimators", ", ".join(bench.kinds)),
        ("seeds per noisy cell", str(bench.seeds) + " (a noise-free cell runs once, seed 0)"),
        (
            "evaluation windows",
            "; ".join(f"{k}: {v}" for k, v in s.get("eval_windows", {}).items()),
        ),
        ("settling time", s.get("settling", "")),
        ("detection", _detection_text(s.get("detection"))),
        ("run time", s.get("run_time_s", "")),
        ("wall time", f"{bench.wall_time_s:.1f} s with {s.get('jobs', 1)} process(es)"),
    ]
    rows = "\n".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in items)
    return f'<table class="meta">{rows}</table>'


def _detection_text(d) -> str:
    if d is None:
        return "not run (tsfault bench --false-alarm-rate R)"
    return (
        f"|fault estimate| thresholds per cell for {d['rate_per_h']:g} false alarms per hour, "
        f"hold {d['hold_s']:g} s, from {d['runs']} fault-free runs (x0 within "
        f"±{d['x0_spread']:g}); the rate shown is measured on as many fresh runs; isolated: "
        "each actuator's fault alone alarms on its own channel only (docs/detection.md)"
    )


def write_html(bench, path: Path) -> Path:
    """Write ``leaderboard.html`` (and ``figures/<case>_<noise>.png`` next to it)."""
    path = Path(path)
    units = {c.name: c.fault_unit for c in bench.cases}
    detection = bench.settings.get("detection") is not None
    nav, sections = [], []
    for case, power, rows in cells(bench.rows):
        entries = summarise_cell(rows)
        noise = "noise-free" if power == 0 else f"noise power {power:g}"
        anchor = _slug(f"{case}-{power:g}")
        nav.append(f'<li><a href="#{anchor}"><code>{_e(case)}</code>, {_e(noise)}</a></li>')
        figure = path.parent / "figures" / f"{anchor}.png"
        png = plot_cell(bench, case, power, entries, figure, unit=units.get(case, ""))
        uri = "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode("ascii")
        best = next((e for e in entries if e["klass"] == _RANKED), None)
        lead = (
            f"best: <code>{_e(best['estimator'])}</code>, fault RMSE max "
            f"{_e(_num(best['fault_rmse_max']))}"
            if best
            else "no estimator gave a fault estimate"
        )
        sections.append(
            f'<section id="{anchor}"><h2><code>{_e(case)}</code>, {_e(noise)}</h2>'
            f'<p class="summary-line">{lead}</p>'
            f'{_table(entries, detection=detection, unit=units.get(case, ""))}'
            f'<figure><img src="{uri}" alt="{_e(case)}, {_e(noise)}: fault estimates">'
            f"<figcaption>every estimator's μ̂ on μ (seed 0); figures/{_e(png.name)}"
            "</figcaption></figure></section>"
        )
    page = (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        "<title>tsfault bench: the leaderboard</title>\n"
        f"<style>{stylesheet()}tr.na td{{color:#666;background:#f7f7f7}}</style>\n</head>\n<body>\n"
        "<h1>tsfault bench: fault estimators side by side</h1>\n"
        "<p>Ranked by the worst channel's fault RMSE on the evaluation window (mean over the "
        "seeds; min–max in brackets), best first. Each estimator is its kind's documented "
        "default tuning; estimators that do not apply are listed with their reason.</p>\n"
        + _settings_table(bench)
        + "<nav><ul>\n"
        + "\n".join(nav)
        + "\n</ul></nav>\n"
        + "\n".join(sections)
        + "\n</body>\n</html>\n"
    )
    return atomic_write(path, [page], encoding="utf-8")
