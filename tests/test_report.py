"""The HTML report: self-contained, complete, escaped, laid out as described (summary with a
legend, collapsible cases, units); Claim validation; Markdown rendered by markdown-it-py."""

from __future__ import annotations

import base64
import dataclasses
import re
import struct
import zlib
from html.parser import HTMLParser

import numpy as np
import pytest

from tsfault.errors import InvalidValueError
from tsfault.metrics import summarise
from tsfault.plots.core import plot_fault_estimate
from tsfault.report.page import (
    VERDICT_MEANINGS,
    VERDICTS,
    Claim,
    css_width,
    inline_markdown,
    markdown_to_html,
    write_report,
)
from tsfault.sim.result import SimulationResult


def _png_bytes(width: int = 2, height: int = 2) -> bytes:
    """A valid RGB PNG written by hand (independent of matplotlib)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    raw = b"".join(b"\x00" + b"\x80\x40\x20" * width for _ in range(height))
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def _result(*, estimate: bool, diverged: bool = False) -> SimulationResult:
    t = np.linspace(0.0, 10.0, 401)
    x = np.column_stack([np.sin(t), np.cos(t)])
    mu = np.where(t >= 3.0, 20.0, 0.0)[:, None]
    status, at, msg = "ok", None, ""
    if diverged:
        keep = 300
        t, x, mu = t[:keep], x[:keep], mu[:keep]
        status, at, msg = "diverged", float(t[-1]), "diverged at t = 7.475 s: estimate of x1"
    n_t = t.size
    return SimulationResult(
        t=t,
        x=x,
        xhat=x + 0.01 if estimate else np.zeros((n_t, 0)),
        u=np.zeros((n_t, 1)),
        y=x[:, :1],
        mu=mu,
        muhat=mu + 0.1 if estimate else np.full((n_t, 1), np.nan),
        status=status,
        message=msg,
        diverged_at=at,
        dt=float(t[1] - t[0]),
        steps=n_t - 1,
        meta={"estimator": "s2" if estimate else "none", "controller": "pdc"},
    )


NOTES = """# Reading the paper

Intro paragraph with `code <b>` and **bold** text,
continued on a second line.

## Example 1: a choice

- **Paper:** says `mu = 0` for `t < 3`;
  continuation line of the first bullet.
- **Findings:**
  - nested one
    with a continuation
  - nested two
- back at the top level

A paragraph with <script>alert("x")</script> & an ampersand.

### Sub-heading with `x'`
"""

CASES = ["ex1-with-estimate", "ex1-no-estimate", "ex1-diverged"]


@pytest.fixture
def report_inputs(tmp_path):
    results = {
        CASES[0]: _result(estimate=True),
        CASES[1]: _result(estimate=False),
        CASES[2]: _result(estimate=True, diverged=True),
    }
    summary = [
        summarise(r, case=name, extra={"gains": "designed, alpha = 1", "seed": 0})
        for name, r in results.items()
    ]
    figures: dict[str, list] = {}
    n_fig = 0
    for i, name in enumerate(CASES):
        paths = []
        for k in range(i + 1):  # 1, 2 and 3 figures
            p = tmp_path / name / f"fig{k}.png"
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(_png_bytes(2 + k, 2))
            paths.append(p if k else (p, f"caption of {name}"))
            n_fig += 1
        figures[name] = paths
    claims = [
        Claim("C1", "§5.1, Fig. 3", "Strategy 1 estimates a constant fault", "ex1", "holds"),
        Claim("C2", "Theorem 1", "The published K_i satisfy Theorem 1", "+0.84", "does not hold"),
        Claim(
            "C3",
            "(53)",
            "The fault is reconstructed by (53)",
            "`ex1-with-estimate`",
            "holds only with a named correction",
            correction="μ̂ = D⁻¹(y_e^(r) − Γ x̂) − u",
        ),
        Claim("C4", "§5.2", "Noise is handled", "—", "not tested"),
    ]
    meta = {"version": "0.1.0", "date": "2025-01-01", "dt": 1e-4, "cases": CASES}
    return summary, figures, claims, meta, n_fig


class _Balance(HTMLParser):
    VOID = frozenset({"meta", "img", "br", "hr", "link", "input", "col"})

    def __init__(self):
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> at {self.getpos()} with open {self.stack[-3:]}")
        else:
            self.stack.pop()


def test_report_is_complete_and_self_contained(tmp_path, report_inputs):
    summary, figures, claims, meta, n_fig = report_inputs
    path = write_report(
        tmp_path / "out" / "report.html",
        title="Reproduction <of> the paper",
        summary=summary,
        figures=figures,
        claims=claims,
        notes_markdown=NOTES,
        meta=meta,
    )
    page = path.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    # every case, in the metrics table and as a figure section
    for name in CASES:
        assert page.count(name) >= 3, name
        assert f'id="case-{name}"' in page
    # every figure embedded, byte for byte
    uris = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(uris) == n_fig == 6
    assert base64.b64decode(uris[0]) == _png_bytes(2, 2)
    assert "caption of ex1-with-estimate" in page
    # claims with their verdicts and colours
    for c in claims:
        assert f"<td data-label=\"id\">{c.id}</td>" in page
        bg, _ = VERDICTS[c.verdict]
        assert f"background:{bg}" in page
        assert f"<strong>{c.verdict}</strong></td>" in page
    assert "D⁻¹(y_e^(r) − Γ x̂) − u" in page
    # the diverged case is flagged, the one without estimate shows dashes
    assert "diverged at 7.475 s" in page
    assert '<tr class="diverged">' in page
    # nothing external: no resource links, no scripts, no stylesheets
    assert "http://" not in page and "https://" not in page
    assert "<script" not in page.lower()
    assert "<link" not in page.lower()
    # the title and the notes are escaped
    assert "Reproduction &lt;of&gt; the paper" in page
    assert "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; &amp; an ampersand" in page
    assert "<code>code &lt;b&gt;</code>" in page
    # balanced markup
    checker = _Balance()
    checker.feed(page)
    assert checker.errors == [] and checker.stack == []


def test_report_with_figures_only_and_nothing_else(tmp_path):
    p = tmp_path / "a.png"
    p.write_bytes(_png_bytes())
    page = write_report(
        tmp_path / "r.html",
        title="t",
        summary=[],
        figures={"only-figures": [p]},
        claims=[],
        notes_markdown="",
        meta={},
    ).read_text()
    assert "only-figures" in page
    assert page.count("data:image/png;base64,") == 1
    assert "No claims were assessed." in page


def test_real_plot_is_embedded(tmp_path):
    r = _result(estimate=True)
    png = plot_fault_estimate(r, tmp_path / "fault.png", title="real")
    page = write_report(
        tmp_path / "r.html",
        title="t",
        summary=[summarise(r, case="real")],
        figures={"real": [png]},
        claims=[],
        notes_markdown="",
        meta={"version": "x"},
    ).read_text()
    (uri,) = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", page)
    assert base64.b64decode(uri) == png.read_bytes()


def test_non_png_or_missing_figure_raises(tmp_path):
    bad = tmp_path / "fig.png"
    bad.write_text("not a png")
    kwargs = dict(title="t", summary=[], claims=[], notes_markdown="", meta={})
    with pytest.raises(InvalidValueError, match="is not a PNG"):
        write_report(tmp_path / "r.html", figures={"c": [bad]}, **kwargs)
    with pytest.raises(InvalidValueError, match="cannot be read"):
        write_report(tmp_path / "r.html", figures={"c": [tmp_path / "nope.png"]}, **kwargs)
    with pytest.raises(InvalidValueError, match="expected Claim"):
        write_report(
            tmp_path / "r.html",
            figures={},
            **{**kwargs, "claims": [{"id": "C1"}]},
        )


def test_claim_validation():
    with pytest.raises(InvalidValueError, match="verdict 'true'"):
        Claim("C1", "s", "c", "e", "true")
    with pytest.raises(ValueError, match="expected one of"):  # also a ValueError
        Claim("C1", "s", "c", "e", "Holds")
    with pytest.raises(InvalidValueError, match="needs a non-empty correction"):
        Claim("C1", "s", "c", "e", "holds only with a named correction")
    with pytest.raises(InvalidValueError, match="evidence is a int"):
        Claim("C1", "s", "c", 3, "holds")
    c = Claim("C1", "s", "c", "e", "holds")
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.verdict = "does not hold"  # type: ignore[misc]


def test_markdown_subset():
    out = markdown_to_html(NOTES)
    assert '<h1 id="reading-the-paper">Reading the paper</h1>' in out
    assert '<h2 id="example-1-a-choice">Example 1: a choice</h2>' in out
    assert "<h3" in out and "<code>x'</code>" in out
    assert (
        "<p>Intro paragraph with <code>code &lt;b&gt;</code> and <strong>bold</strong> text,\n"
        "continued on a second line.</p>"
    ) in out
    assert (
        "<li><strong>Paper:</strong> says <code>mu = 0</code> for <code>t &lt; 3</code>;\n"
        "continuation line of the first bullet.</li>"
    ) in out
    assert "<li><strong>Findings:</strong>\n<ul>\n<li>nested one\nwith a continuation</li>" in out
    assert "<li>nested two</li>\n</ul>\n</li>\n<li>back at the top level</li>\n</ul>" in out
    assert "<script>" not in out
    assert out.count("<ul>") == 2 and out.count("</ul>") == 2


def test_markdown_heading_offset_and_unique_ids():
    out = markdown_to_html("# A\n\n## A\n\n### A\n", heading_offset=2, id_prefix="n-")
    assert '<h3 id="n-a">A</h3>' in out
    assert '<h4 id="n-a-2">A</h4>' in out
    assert '<h5 id="n-a-3">A</h5>' in out
    assert "<h6" in markdown_to_html("### deep", heading_offset=5)


def test_markdown_has_no_raw_html_or_links():
    out = markdown_to_html('<img src="http://x/y.png"> [link](https://example.org) <b>b</b>')
    assert "<img" not in out and "<b>" not in out
    assert 'href="' not in out and 'src="' not in out
    assert "&lt;img src=&quot;http://x/y.png&quot;&gt;" in out


def test_markdown_italics_and_tables():
    # the old hand-written converter left "*step start*" as raw Markdown
    out = markdown_to_html("taken at the *step start*: _so_\n\n| a | b |\n|---|---|\n| 1 | 2 |\n")
    assert "<em>step start</em>" in out and "<em>so</em>" in out
    assert "*" not in out
    assert '<div class="scroll"><table>' in out and "<td>2</td>" in out


def test_inline_markdown():
    assert inline_markdown("**a** `**b**` c") == "<strong>a</strong> <code>**b**</code> c"
    assert inline_markdown("a < b & `x > y`") == "a &lt; b &amp; <code>x &gt; y</code>"
    assert inline_markdown("lone ** stars and ` tick") == "lone ** stars and ` tick"
    assert "\x00" not in inline_markdown("nul \x00 byte")


def _png_with_dpi(tmp_path, dpi):
    from PIL import Image

    path = tmp_path / f"d{dpi}.png"
    Image.new("RGB", (440, 20)).save(path, dpi=(dpi, dpi))
    return path.read_bytes()


def test_css_width_follows_the_png_resolution(tmp_path):
    # 440 px at 220 dpi is 2 inches, i.e. 192 CSS px; at 96 dpi 440 px are 440 CSS px
    assert css_width(_png_with_dpi(tmp_path, 220)) == 192
    assert css_width(_png_with_dpi(tmp_path, 96)) == 440
    assert css_width(_png_bytes()) is None  # no pHYs: the browser's own size
    assert css_width(b"\x89PNG\r\n\x1a\n" + b"\x00" * 5) is None  # truncated


def test_layout_summary_legend_units_and_collapsed_cases(tmp_path, report_inputs):
    summary, figures, claims, meta, _n = report_inputs
    summary = [{**m, "fault_unit": "N·m", "state_units": ["rad", "rad/s"]} for m in summary]
    page = write_report(
        tmp_path / "r.html",
        title="t",
        summary=summary,
        figures=figures,
        claims=claims,
        notes_markdown=NOTES,
        meta=meta,
        headline=[("fault RMSE of `s2`", "0.02 N·m")],
        appendix=[("reference", "Reference", '<h2 id="reference">Reference</h2>')],
    ).read_text()
    top = page[: page.index('id="claims"')]
    # the summary comes first: every claim with its verdict colour, the legend, the numbers
    for c in claims:
        assert f'href="#claim-{c.id.lower()}"' in top
    for verdict, (bg, fg) in VERDICTS.items():
        assert (
            f'style="background:{bg};color:{fg}">{verdict}</span> {VERDICT_MEANINGS[verdict]}'
            in top
        )
    assert "<td>fault RMSE of <code>s2</code></td>" in top and "0.02 N·m" in top
    # metrics: a unit on every metric column, the units column, compile and run apart; the
    # table wraps in the page's width and stacks each row below 1100 px (no sideways scroll)
    metrics = page[page.index('id="metrics"') : page.index('id="cases"')]
    heads = re.findall(r"<th>([^<]*)</th>", metrics)
    for h in heads:
        if any(k in h for k in ("RMSE", "bias", "err", "window", "compile", "run")):
            assert re.search(r"\[(μ|x|s)\]$", h), h
    assert "μ N·m; x rad, rad/s" in metrics
    assert '<table class="metrics stack">' in metrics and 'class="scroll"' not in metrics
    assert "compile or load [s]" in heads and "run [s]" in heads
    assert 'data-label="fault RMSE [μ]"' in metrics
    # every case is a collapsed <details>, its summary line names status and fault unit
    assert page.count('<details id="case-') == len(CASES)
    assert re.search(r'<details id="case-ex1-diverged">\s*<summary>.*diverged at 7.475 s', page)
    # the notes are collapsed, the appendix is last and linked from the contents
    assert '<h2 id="notes">Errata and open choices</h2>\n<details>' in page
    assert page.rstrip().endswith('<h2 id="reference">Reference</h2>\n</body>\n</html>')
    assert '<a href="#reference">Reference</a>' in page


def test_dimensionless_units_cell(tmp_path):
    m = {"case": "c", "status": "ok", "fault_unit": "–", "state_units": ["–", "–"]}
    page = write_report(
        tmp_path / "r.html",
        title="t",
        summary=[m],
        figures={},
        claims=[],
        notes_markdown="",
        meta={},
    ).read_text()
    assert '<td data-label="units of μ and x">– (dimensionless)</td>' in page


def test_report_is_written_whole(tmp_path, monkeypatch):
    # a failure while writing leaves the previous report and no temporary file
    from tsfault import files

    path = tmp_path / "r.html"
    path.write_text("previous")

    def broken(fd, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "fdopen", broken)
    with pytest.raises(OSError, match="disk full"):
        write_report(path, title="t", summary=[], figures={}, claims=[], notes_markdown="", meta={})
    assert path.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]
