"""One self-contained HTML page: the paper's claims, every case's numbers and figures, and
the reading notes (errata and open choices).

Layout, top to bottom: a one-screen summary (each claim with its verdict in colour, the
legend of the verdicts, the headline numbers with their units), the contents, the claims
with their evidence, the metrics of every case (units in a column of their own; the table
wraps in the page's width, and below 1100 px each case's row stacks as label: value lines,
so no column is clipped), the further
sections (the bench), one collapsible ``<details>`` per case with its figures, the notes
(collapsed), what was run, and the appendix sections (the reference).

The page has no external resource: CSS is inline and figures are embedded as base64 PNG data
URIs, so it reads offline and can be mailed as one file. The page is rendered from the
jinja2 template ``data/report.html.j2`` with autoescaping; Markdown (the notes, the text of
the claims) is rendered by :mod:`tsfault.report.markdown` (markdown-it-py, no raw HTML, no links).
A figure whose PNG states its resolution (``pHYs``, as :mod:`tsfault.plots.core` writes it) is
shown at its physical size (a 2× PNG at half its pixel width), so it stays sharp.
"""

from __future__ import annotations

import base64
import functools
import json
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from markupsafe import Markup

from tsfault.errors import InvalidValueError
from tsfault.files import atomic_write
from tsfault.io.html import escape as _e
from tsfault.io.html import number as _num
from tsfault.io.html import stylesheet
from tsfault.report.markdown import inline_markdown, markdown_to_html, slug

__all__ = [
    "VERDICTS",
    "VERDICT_MEANINGS",
    "Claim",
    "inline_markdown",
    "markdown_to_html",
    "reference_section",
    "write_report",
]

#: The verdicts a :class:`Claim` may carry, with their cell colours (background, text).
VERDICTS: dict[str, tuple[str, str]] = {
    "holds": ("#d4edda", "#155724"),
    "does not hold": ("#f8d7da", "#721c24"),
    "holds only with a named correction": ("#fff3cd", "#7a5a00"),
    "not tested": ("#e2e3e5", "#383d41"),
}

#: What each verdict means, for the legend.
VERDICT_MEANINGS: dict[str, str] = {
    "holds": "the reproduction confirms the statement as published",
    "does not hold": "the reproduction contradicts it",
    "holds only with a named correction": "it holds once the correction in its row is made",
    "not tested": "not a measurable statement, or not run",
}

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Claim:
    """One statement of the paper and what the reproduction says about it.

    ``id`` a short key (e.g. ``"C3"``), ``source`` where the paper makes it (e.g.
    ``"§5.1, Fig. 3"``), ``claim`` the statement, ``evidence`` the cases or numbers that decide
    it, ``verdict`` one of :data:`VERDICTS`, ``correction`` the correction under which it holds
    (required for ``"holds only with a named correction"``), ``tuned`` what the best tuned
    estimator of ``tsfault tune`` achieves on the claim's case (on its test seeds). Text fields
    may use inline ``**bold**`` and `` `code` ``.
    """

    id: str
    source: str
    claim: str
    evidence: str
    verdict: str
    correction: str = ""
    tuned: str = ""

    def __post_init__(self) -> None:
        for name in ("id", "source", "claim", "evidence", "verdict", "correction", "tuned"):
            value = getattr(self, name)
            if not isinstance(value, str):
                raise InvalidValueError(
                    f"Claim {self.id!r}: {name} is a {type(value).__name__}; expected a str"
                )
        if self.verdict not in VERDICTS:
            raise InvalidValueError(
                f"Claim {self.id!r}: verdict {self.verdict!r}; expected one of {list(VERDICTS)}"
            )
        if self.verdict == "holds only with a named correction" and not self.correction.strip():
            raise InvalidValueError(
                f"Claim {self.id!r}: verdict {self.verdict!r} needs a non-empty correction"
            )


# ----------------------------------------------------------------------------- formatting


def _nums(values: Any) -> str:
    if values is None:
        return "—"
    if isinstance(values, list | tuple):
        return ", ".join(_num(v) for v in values)
    return _num(values)


def _plain(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, float | int | bool) or value is None:
        return _num(value) if isinstance(value, float) else str(value)
    try:
        return json.dumps(value, ensure_ascii=False, default=str)
    except (TypeError, ValueError):
        return str(value)


def _slug(text: str) -> str:
    return slug(text)


def _case_id(case: str) -> str:
    return "case-" + (re.sub(r"[^A-Za-z0-9_-]+", "-", str(case)).strip("-") or "unnamed")


def _status_cell(m: Mapping[str, Any], *, message: bool = True) -> str:
    status = str(m.get("status", "?"))
    diverged = bool(m.get("diverged")) or status == "diverged"
    message = str(m.get("message") or "") if message else ""
    if diverged:
        at = m.get("diverged_at")
        text = "diverged" + (f" at {_num(at)} s" if at is not None else "")
        cls = "bad"
    else:
        text, cls = status, ("ok" if status == "ok" else "")
    cell = f'<span class="{cls}">{_e(text)}</span>' if cls else _e(text)
    if message:
        cell += f'<span class="msg">{_e(message)}</span>'
    return cell


def _region_cell(m: Mapping[str, Any]) -> str:
    exit_t = m.get("region_exit_t")
    if exit_t is None:
        return "—" if m.get("outside_region_s") is None else "inside"
    return f"left at {_num(exit_t)} s ({_num(m.get('outside_region_s'))} s outside)"


# ----------------------------------------------------------------------------- pieces


#: The page's style sheet (also used by the bench's own page).
_CSS = stylesheet()


@functools.lru_cache(maxsize=1)
def _template():
    import jinja2

    env = jinja2.Environment(
        autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True
    )
    source = resources.files("tsfault").joinpath("data/report.html.j2").read_text("utf-8")
    return env.from_string(source)


def _md(text: str) -> Markup:
    return Markup(inline_markdown(text))


def _claim_rows(claims: Sequence[Claim]) -> list[dict[str, Any]]:
    rows = []
    for c in claims:
        bg, fg = VERDICTS[c.verdict]
        rows.append(
            {
                "id": c.id,
                "anchor": _slug(c.id),
                "source": _md(c.source),
                "claim": _md(c.claim),
                "evidence": _md(c.evidence),
                "verdict": c.verdict,
                "correction": _md(c.correction) if c.correction else "—",
                "tuned": _md(c.tuned) if c.tuned else "—",
                "bg": bg,
                "fg": fg,
            }
        )
    return rows


_DIMENSIONLESS = ("", "–", "-", "1")


def _units_cell(m: Mapping[str, Any]) -> str:
    """``"μ N·m; x rad, rad/s"``; ``"– (dimensionless)"`` if every unit is; ``"—"`` if none is
    recorded."""
    fault = m.get("fault_unit")
    states = m.get("state_units")
    if fault is None and states is None:
        return "—"
    every = [fault] if fault is not None else []
    every += list(states or [])
    if all(str(u) in _DIMENSIONLESS for u in every):
        return "– (dimensionless)"
    parts = []
    if fault is not None:
        parts.append(f"μ {fault or '–'}")
    if states is not None:
        parts.append("x " + ", ".join(u or "–" for u in states))
    return "; ".join(parts)


#: Column heads of the metrics table: every metric says where its unit is.
_METRICS_HEAD = (
    "case",
    "status",
    "estimator",
    "fault RMSE [μ]",
    "fault bias [μ]",
    "fault max |err| [μ]",
    "state RMSE [x]",
    "units of μ and x",
    "eval window [s]",
    "T–S region [s]",
    "compile or load [s]",
    "run [s]",
    "controller",
    "gains",
)


def _metrics_rows(summary, cases_with_figures) -> list[dict[str, Any]]:
    rows = []
    for m in summary:
        case = str(m.get("case", "?"))
        name = Markup(
            f'<a href="#{_case_id(case)}"><code>{_e(case)}</code></a>'
            if case in cases_with_figures
            else f"<code>{_e(case)}</code>"
        )
        window = m.get("eval_window")
        cells = [
            (name, False),
            (Markup(_status_cell(m, message=False)), False),
            (m.get("estimator", "—"), False),
            (_nums(m.get("fault_rmse")), True),
            (_nums(m.get("fault_bias")), True),
            (_nums(m.get("fault_max_abs_error")), True),
            (_nums(m.get("state_rmse")), True),
            (_units_cell(m), False),
            ("[" + _nums(window) + "]" if window else "—", True),
            (_region_cell(m), False),
            (_num(m.get("compile_time_s"), 3), True),
            (_num(m.get("wall_time_s"), 3), True),
            (m.get("controller", "—"), False),
            (_plain(m.get("gains", "—")), False),
        ]
        diverged = bool(m.get("diverged")) or m.get("status") == "diverged"
        rows.append({"cells": cells, "diverged": diverged})
    return rows


def _figure_entry(entry) -> tuple[Path, str]:
    if isinstance(entry, tuple | list):
        if len(entry) != 2:
            raise InvalidValueError(
                f"figure entry {entry!r}; expected a path or a (path, caption) pair"
            )
        return Path(entry[0]), str(entry[1])
    path = Path(entry)
    return path, path.stem.replace("_", " ").replace("-", " ")


def _read_png(path: Path, case: str) -> bytes:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InvalidValueError(
            f"figure {str(path)!r} of case {case!r} cannot be read: {exc}"
        ) from exc
    if not data.startswith(_PNG_MAGIC):
        raise InvalidValueError(
            f"figure {str(path)!r} of case {case!r} is not a PNG (its first bytes are {data[:8]!r})"
        )
    return data


def css_width(png: bytes) -> int | None:
    """The display width in CSS pixels (1/96 in) of a PNG that states its resolution.

    Read from the ``IHDR`` width and the ``pHYs`` chunk (pixels per metre); ``None`` if the
    PNG has no ``pHYs`` in metres before its image data, or is malformed.
    """
    try:
        width = struct.unpack(">I", png[16:20])[0]
        pos = 8
        while pos + 8 <= len(png):
            length, kind = struct.unpack(">I4s", png[pos : pos + 8])
            if kind == b"pHYs" and length == 9:
                ppm_x, _ppm_y, unit = struct.unpack(">IIB", png[pos + 8 : pos + 17])
                if unit == 1 and ppm_x > 0:
                    return max(1, round(width * 96 / (ppm_x * 0.0254)))
                return None
            if kind == b"IDAT":
                return None
            pos += 12 + length
    except struct.error:
        return None
    return None


def _case_line(m: Mapping[str, Any] | None) -> Markup:
    if m is None:
        return Markup("")
    unit = m.get("fault_unit")
    unit_text = f" {unit}" if unit is not None and str(unit) not in _DIMENSIONLESS else ""
    rmse = m.get("fault_rmse")
    if rmse and all(v is not None for v in rmse):
        fault = f"fault RMSE {_nums(rmse)}{unit_text}"
    else:
        fault = "no fault estimate"
    return Markup(f"{_e(m.get('estimator', ''))} · {_e(fault)} · {_status_cell(m)}")


def _case_blocks(figures: Mapping[str, list], summary) -> list[dict[str, Any]]:
    by_case = {str(m.get("case")): m for m in summary}
    order = [str(m.get("case")) for m in summary if str(m.get("case")) in figures]
    order += [str(c) for c in figures if str(c) not in order]
    blocks = []
    for case in order:
        figs = []
        for entry in figures.get(case, ()):
            path, caption = _figure_entry(entry)
            data = _read_png(path, case)
            uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
            figs.append({"uri": uri, "caption": caption, "width": css_width(data)})
        blocks.append(
            {
                "id": _case_id(case),
                "name": case,
                "line": _case_line(by_case.get(case)),
                "figures": figs,
                "open": False,
            }
        )
    return blocks


def _lead(summary, claims) -> str:
    n_div = sum(1 for m in summary if m.get("diverged") or m.get("status") == "diverged")
    counts: dict[str, int] = {}
    for c in claims:
        counts[c.verdict] = counts.get(c.verdict, 0) + 1
    verdicts = "; ".join(f"{n} {v}" for v, n in counts.items()) or "none"
    return f"{len(summary)} case(s), {n_div} diverged; {len(claims)} claim(s): {verdicts}."


def reference_section(ref) -> tuple[str, str, str]:
    """``(anchor, title, html)`` of the "Reference" section for a
    :class:`tsfault.report.reference.Reference`: the full title, what is established, and the fields
    that are not."""
    known = "".join(
        f"<tr><th>{_e(field)}</th><td>{_e(value)}</td></tr>" for field, value in ref.established
    )
    unknown = ", ".join(ref.not_established)
    body = (
        '<h2 id="reference">Reference</h2>\n'
        f"<p>The paper: <cite>{_e(ref.title)}</cite>.</p>\n"
        f'<table class="meta">{known}</table>\n'
        f"<p><strong>Not established</strong> from the text of the paper: {_e(unknown)}. "
        "They are left blank rather than guessed.</p>"
    )
    return "reference", "Reference", body


# ----------------------------------------------------------------------------- public


def write_report(
    path,
    *,
    title: str,
    summary: Sequence[Mapping[str, Any]],
    figures: Mapping[str, Sequence],
    claims: Sequence[Claim],
    notes_markdown: str,
    meta: Mapping[str, Any],
    sections: Sequence[tuple[str, str, str]] = (),
    headline: Sequence[tuple[str, str]] = (),
    appendix: Sequence[tuple[str, str, str]] = (),
) -> Path:
    """Write one self-contained HTML report (whole or not at all); return its path.

    ``summary``: the metrics records of :func:`tsfault.metrics.summarise`, one per case, in
    the order they are shown (``fault_unit`` and ``state_units``, if present, fill the
    "units" column). ``figures``: case name -> PNG paths (or ``(path, caption)`` pairs; the
    caption defaults to the file name), embedded as base64 data URIs; cases with figures but
    no metrics are shown after the others. ``claims``: :class:`Claim` values.
    ``notes_markdown``: the text of ``docs/paper-notes.md``. ``meta``: what was run
    (version, date, settings), a key/value table. ``headline``: ``(label, value)`` pairs of
    the summary's headline numbers (Markdown allowed in the label; the value carries its
    unit). ``sections``: ``(anchor, title, html)`` of further sections, shown after the
    metrics; ``appendix``: the same, shown last; both are linked from the contents and their
    ``html`` must already be safe (escaped).
    Raises :class:`~tsfault.errors.InvalidValueError` for a figure that cannot be read or is
    not a PNG, or a claim that is not a :class:`Claim`.
    """
    summary = list(summary)
    claims = list(claims)
    for c in claims:
        if not isinstance(c, Claim):
            raise InvalidValueError(f"claims contains a {type(c).__name__}; expected Claim")
    figures = {str(k): list(v) for k, v in figures.items()}
    notes_html = markdown_to_html(notes_markdown or "", heading_offset=2, id_prefix="note-")
    cases = _case_blocks(figures, summary)
    nav = [
        ("summary", "Summary"),
        ("claims", "Claims and their evidence"),
        ("metrics", "Metrics"),
        *((a, t) for a, t, _h in sections),
        ("cases", "Figures per case"),
        *((("notes", "Errata and open choices"),) if notes_html else ()),
        ("run", "What was run"),
        *((a, t) for a, t, _h in appendix),
    ]
    page = _template().render(
        title=title,
        css=Markup(_CSS),
        lead=_lead(summary, claims),
        claims=_claim_rows(claims),
        headline=[(_md(label), value) for label, value in headline],
        legend=[
            {"verdict": v, "bg": bg, "fg": fg, "meaning": VERDICT_MEANINGS[v]}
            for v, (bg, fg) in VERDICTS.items()
        ],
        nav=nav,
        metrics_head=_METRICS_HEAD,
        metrics_rows=_metrics_rows(summary, set(figures)),
        sections=[Markup(h) for _a, _t, h in sections],
        cases=cases,
        notes=Markup(notes_html),
        meta=[(k, _plain(v)) for k, v in meta.items()],
        appendix=[Markup(h) for _a, _t, h in appendix],
    )
    return atomic_write(Path(path), [page], encoding="utf-8")
