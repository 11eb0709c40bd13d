"""One self-contained HTML report: figures and the GIF embedded as base64, no external files.

The page needs nothing but itself (no scripts, no web fonts, no network): a
browser opened on the file offline renders all of it.  Sections, in order: a
summary line; an optional comparison table (e.g. causal vs offline tracking)
and the metrics table beside the run facts and the animation; the figures
(each with its caption, two per row on a wide window); further sections
(e.g. the crowd analytics: a table and its figures); per-stage timings; the
configuration used (TOML, folded).
"""

from __future__ import annotations

import base64
import html
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from matplotlib.figure import Figure

from crowdscan.io.atomic import atomic_write
from crowdscan.viz.plots import figure_png

__all__ = ["ReportFigure", "ReportSection", "render_report", "write_report"]


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report.

    Parameters
    ----------
    key : str
        Short identifier, used as the HTML ``id`` (e.g. ``"scene"``).
    title : str
    caption : str
        What it shows and which paper figure it reproduces.
    png : bytes
        The image (see :meth:`from_figure`).
    """

    key: str
    title: str
    caption: str
    png: bytes = field(repr=False)

    @staticmethod
    def from_figure(key: str, title: str, caption: str, fig: Figure,
                    dpi: int = 90) -> ReportFigure:
        """Render a matplotlib figure into a report figure."""
        return ReportFigure(key, title, caption, figure_png(fig, dpi))


@dataclass(frozen=True)
class ReportSection:
    """A section of its own after the figures: a heading, a line of text, a table, figures.

    Parameters
    ----------
    key : str
        HTML ``id`` of the heading is ``sec-KEY``, of the table ``KEY``.
    title : str
    intro : str
        One paragraph (plain text).
    figures : tuple of ReportFigure
    table : mapping of name → value (or list of values, one per column)
    columns : tuple of str
        Headers of the table's value columns.
    """

    key: str
    title: str
    intro: str
    figures: tuple[ReportFigure, ...] = ()
    table: Mapping[str, object] = field(default_factory=dict)
    columns: tuple[str, ...] = ("value",)


_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 0 auto;
       max-width: 1400px; padding: 1.5em; color: #222; background: #fafafa; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em;
     margin-top: 1.6em; }
p.summary { font-size: 1.1em; }
table { border-collapse: collapse; margin: 0.5em 0; background: #fff; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.8em; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #eee; }
figure { margin: 0; background: #fff; border: 1px solid #ddd; padding: 0.6em;
         flex: 1 1 520px; box-sizing: border-box; }
figure h3 { margin: 0.2em 0 0.4em 0; font-size: 1.0em; }
.grid { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
.tables { display: flex; flex-wrap: wrap; gap: 2em; align-items: flex-start; }
.tables > div { flex: 0 1 auto; min-width: 0; }
.tables > div:last-child { flex: 1 1 540px; }
.tables h2 { margin-top: 0.6em; }
figure img { max-width: 100%; height: auto; display: block; }
figcaption { color: #555; font-size: 0.92em; margin-top: 0.4em; }
pre { background: #fff; border: 1px solid #ddd; padding: 0.8em; overflow-x: auto;
      font-size: 0.85em; }
nav a { margin-right: 1em; }
"""


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
            return f"{value:.3e}"
        return f"{value:.4g}" if abs(value) < 10 else f"{value:.2f}"
    return str(value)


def _table(rows: Mapping[str, object], headers: Sequence[str], table_id: str) -> str:
    """A table of ``name → value`` (a list of values: one per column after the first)."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    out = [f'<table id="{table_id}"><thead><tr>{head}</tr></thead><tbody>']
    for name, value in rows.items():
        values = list(value) if isinstance(value, list | tuple) else [value]
        values += [None] * (len(headers) - 1 - len(values))
        cells = []
        for v in values:
            cls = ' class="num"' if isinstance(v, int | float) else ""
            cells.append(f"<td{cls}>{'' if v is None else html.escape(_fmt(v))}</td>")
        out.append(f"<tr><td>{html.escape(str(name))}</td>{''.join(cells)}</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _img(data: bytes, mime: str, alt: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img src="data:{mime};base64,{b64}" alt="{html.escape(alt)}">'


def render_report(*, title: str, summary: str, metrics: Mapping[str, object],
                  figures: Sequence[ReportFigure] = (), animation: bytes | None = None,
                  timings: Mapping[str, object] | None = None, config_toml: str = "",
                  details: Mapping[str, object] | None = None,
                  columns: Sequence[str] = ("value",),
                  sections: Sequence[ReportSection] = (),
                  comparison: Mapping[str, object] | None = None,
                  comparison_columns: Sequence[str] = ()) -> str:
    """The report as one HTML string.

    Parameters
    ----------
    title : str
    summary : str
        One sentence under the title (plain text).
    metrics : mapping of name → value
        The evaluation (MOTA, IDF1, …); rendered as the table ``#metrics``.
        With several ``columns`` (e.g. one per run), each value is a list
        with one entry per column (``None`` = blank).
    figures : sequence of ReportFigure
        Embedded as base64 PNG, in order.
    animation : bytes, optional
        A GIF, embedded as base64.
    timings : mapping of stage → ms per frame, optional
        Rendered as the table ``#timings`` (per column, like ``metrics``).
    config_toml : str
        The effective configuration, shown verbatim.
    details : mapping of name → value, optional
        Run facts (recording, preset, seed, frames, wall time, …): table ``#run``
        (per column, like ``metrics``).
    columns : sequence of str
        Headers of the value columns of the three tables (default one, "value").
    sections : sequence of ReportSection
        Rendered after the figures, in order.
    comparison : mapping of name → values, optional
        A table ``#comparison`` above the metrics, with its own
        ``comparison_columns`` (the demo: each run's causal and offline
        tracking side by side).
    comparison_columns : sequence of str

    Returns
    -------
    str
    """
    parts = [_head(title, summary), _nav(figures, animation, timings, config_toml, sections)]
    parts += _tables(metrics, details, animation, columns, comparison, comparison_columns)
    if figures:
        parts.append('<h2 id="sec-figures">Figures</h2><div class="grid">')
        parts += [_figure(f) for f in figures]
        parts.append("</div>")
    for sec in sections:
        parts.append(_section(sec))
    if timings:
        parts.append('<h2 id="sec-timings">Per-stage timings</h2>')
        parts.append(_table(timings, ("stage (ms per frame)", *columns), "timings"))
    if config_toml:
        parts.append('<h2 id="sec-config">Configuration</h2>')
        parts.append("<details><summary>the effective configuration of every run "
                     "(TOML, as written to config.toml)</summary>"
                     f'<pre id="config">{html.escape(config_toml)}</pre></details>')
    parts.append("</body></html>")
    return "\n".join(parts)


def _head(title: str, summary: str) -> str:
    """The document's head, the title and the summary line."""
    return "\n".join(["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
                      f"<title>{html.escape(title)}</title>",
                      '<meta name="viewport" content="width=device-width, initial-scale=1">',
                      f"<style>{_CSS}</style></head><body>",
                      f"<h1>{html.escape(title)}</h1>",
                      f'<p class="summary">{html.escape(summary)}</p>'])


def _figure(f: ReportFigure) -> str:
    return (f'<figure id="fig-{html.escape(f.key)}"><h3>{html.escape(f.title)}</h3>'
            f"{_img(f.png, 'image/png', f.title)}"
            f"<figcaption>{html.escape(f.caption)}</figcaption></figure>")


def _section(sec: ReportSection) -> str:
    """One further section: heading, intro, table, figures."""
    parts = [f'<h2 id="sec-{html.escape(sec.key)}">{html.escape(sec.title)}</h2>',
             f"<p>{html.escape(sec.intro)}</p>"]
    if sec.table:
        parts.append(_table(sec.table, ("", *sec.columns), html.escape(sec.key)))
    if sec.figures:
        parts.append('<div class="grid">' + "".join(_figure(f) for f in sec.figures) + "</div>")
    return "\n".join(parts)


def _nav(figures: Sequence[ReportFigure], animation: bytes | None,
         timings: Mapping[str, object] | None, config_toml: str,
         sections: Sequence[ReportSection] = ()) -> str:
    """Links to the sections the report has."""
    nav = ['<a href="#sec-metrics">metrics</a>']
    if figures:
        nav.append('<a href="#sec-figures">figures</a>')
    nav += [f'<a href="#sec-{html.escape(s.key)}">{html.escape(s.key)}</a>' for s in sections]
    if animation:
        nav.append('<a href="#sec-animation">animation</a>')
    if timings:
        nav.append('<a href="#sec-timings">timings</a>')
    if config_toml:
        nav.append('<a href="#sec-config">configuration</a>')
    return f"<nav>{''.join(nav)}</nav>"


def _tables(metrics: Mapping[str, object], details: Mapping[str, object] | None,
            animation: bytes | None, columns: Sequence[str],
            comparison: Mapping[str, object] | None = None,
            comparison_columns: Sequence[str] = ()) -> list[str]:
    """The comparison and metrics tables beside the run facts and the animation."""
    parts = ['<div class="tables"><div>']
    if comparison:
        parts += ['<h2 id="sec-comparison">Causal vs offline tracking</h2>',
                  _table(comparison, ("metric", *comparison_columns), "comparison")]
    parts += ['<h2 id="sec-metrics">Metrics</h2>',
              _table(metrics, ("metric", *columns), "metrics"), "</div>"]
    if details or animation:
        parts.append("<div>")
    if details:
        parts.append('<h2 id="sec-run">Run</h2>')
        parts.append(_table(details, ("", *columns), "run"))
    if animation:
        parts.append('<h2 id="sec-animation">Animation</h2>')
        parts.append(f'<figure id="fig-animation">{_img(animation, "image/gif", "animation")}'
                     "<figcaption>Foreground returns (orange) and tracks (coloured by id, "
                     "with their recent path) over time; grey crosses are the ground truth."
                     "</figcaption></figure>")
    if details or animation:
        parts.append("</div>")
    parts.append("</div>")
    return parts


def write_report(path: str | os.PathLike[str], **kwargs: object) -> str:
    """Render the report (see :func:`render_report`) and write it atomically; returns the HTML."""
    text = render_report(**kwargs)  # type: ignore[arg-type]
    atomic_write(path, text)
    return text
