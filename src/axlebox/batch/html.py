"""``report.html``: what a night's batch (or the demo) did, as one static page people open.

Self-contained: inline CSS and inline SVG plots (matplotlib, text as paths), no script, no
external reference of any kind, so the file opens from a file share without a server or a
network. Every string from the data (ride ids, sources, error messages) is HTML-escaped.

Sections
--------
- **Rides** — ok, failed and skipped, each failed ride with its one-line error, and the
  warnings of the others.
- **Validation** — per ride and target, the Pearson correlation and fit % of the
  reconstruction against its reference (the ``rides`` dataset's ``scores``), and whether the
  ride lies inside the model's identification domain.
- **Worst D1 segments per route** — the segments of this run's rides (``segments`` dataset)
  with the largest σ of the reconstructed vertical irregularity in D1 (3–25 m).
- **Pass to pass** — per route and band, plots of the multi-pass table (``passes``): σ over
  the passes (mean, min–max) along the route, per rail, and its trend per day.

matplotlib is imported only here, when a report is written (``axlebox --help`` and the
workers never load it); figures are made with :class:`matplotlib.figure.Figure`, without
pyplot or a global backend.
"""

from __future__ import annotations

import html
import io
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from axlebox.atomic import atomic_write_text

__all__ = ["RideLine", "render_html_report", "write_html_report"]

#: Rows of the worst-segments table per route.
WORST_SEGMENTS = 10
_BANDS = ("D1", "D2", "D3")
_RAIL_COLORS = {"left": "#1f77b4", "right": "#ff7f0e"}
_SEGMENT_COLUMNS = (
    "ride_id",
    "route_id",
    "rail",
    "band",
    "start_m",
    "end_m",
    "speed_mps",
    "observable",
    "std_m",
    "mean_to_peak_m",
    "exceeds_std",
)
_PASS_COLUMNS = (
    "rail",
    "band",
    "start_m",
    "end_m",
    "passes",
    "std_mean_m",
    "std_min_m",
    "std_max_m",
    "std_trend_m_per_day",
)


@dataclass(frozen=True)
class RideLine:
    """One ride of the run: ``status`` is ``"ok"``, ``"failed"`` or ``"skipped"``."""

    source: str
    status: str
    name: str = ""
    error: str | None = None
    warnings: tuple[str, ...] = ()
    outside_domain: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Data:
    rides: list[dict[str, Any]] = field(default_factory=list)
    segments: list[dict[str, Any]] = field(default_factory=list)
    passes: list[dict[str, Any]] = field(default_factory=list)


def _e(value: object) -> str:
    return html.escape("" if value is None else str(value), quote=True)


def _read(files: Iterable[Path], columns: Sequence[str]) -> list[dict[str, Any]]:
    from axlebox.parquet import read_parquet_file

    rows: list[dict[str, Any]] = []
    for f in sorted(set(files)):
        if f.is_file():
            table = read_parquet_file(f)
            have = [c for c in columns if c in table.column_names]
            rows.extend(table.select(have).to_pylist())
    return rows


def _route_of(path: Path) -> str:
    for part in path.parts:
        if part.startswith("route="):
            return part.removeprefix("route=")
    return "?"


def _load(
    rides_files: Iterable[Path], segments_files: Iterable[Path], passes_files: Iterable[Path]
) -> _Data:
    rides = _read(
        rides_files,
        ("ride_id", "route_id", "scores", "domain_inside", "domain_reasons", "quality_ok"),
    )
    segments = _read(
        segments_files,
        _SEGMENT_COLUMNS,
    )
    passes = []
    for f in sorted(set(passes_files)):
        for row in _read([f], _PASS_COLUMNS):
            row["route"] = _route_of(f)
            passes.append(row)
    return _Data(rides, segments, passes)


def _svg(fig: Any, salt: str) -> str:
    """The figure as an inline ``<svg>`` element: no XML prolog, DOCTYPE or namespace URLs."""
    import matplotlib

    buf = io.StringIO()
    meta = {"Date": None, "Creator": None, "Format": None, "Type": None}
    # unique ids per figure (clip paths, markers) within one page, and reproducible bytes
    with matplotlib.rc_context({"svg.hashsalt": salt, "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata=meta)
    text = buf.getvalue()
    text = text[text.index("<svg") :]
    return re.sub(r'\s+xmlns(:xlink)?="[^"]*"', "", text, count=2)


def _passes_figure(rows: list[dict[str, Any]], band: str, salt: str) -> str:
    # no string from the data goes into the figure (matplotlib would parse "$…$" as math):
    # the route is named in the HTML caption
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    for rail in ("left", "right"):
        pts = sorted(
            (r for r in rows if r["rail"] == rail and r.get("std_mean_m") is not None),
            key=lambda r: r["start_m"],
        )
        if not pts:
            continue
        color = _RAIL_COLORS[rail]
        mid = [0.5 * (r["start_m"] + r["end_m"]) for r in pts]
        mean = [1e3 * r["std_mean_m"] for r in pts]
        low = [1e3 * (r.get("std_min_m") or r["std_mean_m"]) for r in pts]
        high = [1e3 * (r.get("std_max_m") or r["std_mean_m"]) for r in pts]
        top.fill_between(mid, low, high, color=color, alpha=0.2, linewidth=0)
        top.plot(mid, mean, marker="o", markersize=3, color=color, label=f"{rail} rail")
        trend = [(m, r.get("std_trend_m_per_day")) for m, r in zip(mid, pts, strict=True)]
        trend = [(m, 1e3 * t) for m, t in trend if t is not None and math.isfinite(t)]
        if trend:
            width = 0.35 * (pts[0]["end_m"] - pts[0]["start_m"])
            offset = -width / 2 if rail == "left" else width / 2
            bottom.bar(
                [m + offset for m, _ in trend],
                [t for _, t in trend],
                width=width,
                color=color,
                label=f"{rail} rail",
            )
    passes = max((r.get("passes") or 0 for r in rows), default=0)
    top.set_title(f"{band}: σ of the vertical irregularity, up to {passes} passes")
    top.set_ylabel("σ [mm] (mean, min–max)")
    top.legend(loc="upper right", fontsize="small")
    top.grid(alpha=0.3)
    bottom.axhline(0.0, color="#777777", linewidth=0.8)
    bottom.set_ylabel("trend [mm/day]")
    bottom.set_xlabel("route position [m]")
    bottom.grid(alpha=0.3)
    return _svg(fig, salt)


def _pct(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:.1f} %"


def _num(x: float | None, scale: float = 1.0, digits: int = 2) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{scale * x:.{digits}f}"


def _rides_section(rides: Sequence[RideLine]) -> str:
    counts = {k: sum(1 for r in rides if r.status == k) for k in ("ok", "failed", "skipped")}
    rows = []
    order = {"failed": 0, "ok": 1, "skipped": 2}
    for r in sorted(rides, key=lambda r: (order.get(r.status, 3), r.source)):
        detail = [f'<span class="err">{_e(r.error)}</span>'] if r.error else []
        if r.outside_domain:
            detail.append(f"outside the identification domain: {_e(', '.join(r.outside_domain))}")
        detail.extend(f'<span class="warn">{_e(w)}</span>' for w in r.warnings)
        rows.append(
            f'<tr class="{_e(r.status)}"><td>{_e(r.status)}</td><td>{_e(r.name)}</td>'
            f"<td><code>{_e(r.source)}</code></td><td>{'<br>'.join(detail)}</td></tr>"
        )
    return (
        f'<h2 id="rides">Rides: {counts["ok"]} ok, {counts["failed"]} failed, '
        f"{counts['skipped']} skipped</h2>\n"
        + (
            "<table><tr><th>status</th><th>ride</th><th>source</th><th>error, notes</th></tr>\n"
            + "\n".join(rows)
            + "\n</table>"
            if rows
            else "<p>No rides.</p>"
        )
    )


def _scores_section(data: _Data) -> str:
    rides = [r for r in data.rides if r.get("scores")]
    if not rides:
        return (
            '<h2 id="validation">Validation</h2>\n<p>No scores: the rides carry no reference '
            "(true or measured) signal to compare the reconstructions with.</p>"
        )
    targets = sorted({s["target"] for r in rides for s in r["scores"]})
    head = "".join(f"<th>{_e(t)}</th>" for t in targets)
    lines = []
    for r in sorted(rides, key=lambda r: str(r.get("ride_id"))):
        by = {s["target"]: s for s in r["scores"]}
        cells = []
        for t in targets:
            s = by.get(t)
            cells.append(
                "<td>–</td>"
                if s is None
                else f'<td title="{_e(s.get("reference"))}, band {_e(s.get("band"))}">'
                f"{_pct(s.get('pearson'))}<br><small>fit {_num(s.get('fit_percent'), 1, 1)} %"
                "</small></td>"
            )
        inside = r.get("domain_inside")
        domain = "–" if inside is None else "inside" if inside else "outside"
        lines.append(
            f"<tr><td>{_e(r.get('ride_id'))}</td><td>{_e(r.get('route_id'))}</td>"
            f"<td>{_e(domain)}</td>{''.join(cells)}</tr>"
        )
    return (
        '<h2 id="validation">Validation: reconstructed vs reference</h2>\n'
        "<p>Pearson correlation (fit % below) of each reconstruction against its reference "
        "(true signal on simulated rides, the strain-gauge force on measured ones).</p>\n"
        f"<table><tr><th>ride</th><th>route</th><th>domain</th>{head}</tr>\n"
        + "\n".join(lines)
        + "\n</table>"
    )


def _worst_section(data: _Data) -> str:
    seg = [
        s
        for s in data.segments
        if s.get("band") == "D1" and s.get("observable") and s.get("std_m") is not None
    ]
    out = ['<h2 id="worst">Worst D1 segments (3–25 m) per route</h2>']
    if not seg:
        out.append(
            "<p>No observable D1 segment in this run (no irregularity reconstructed, or "
            "every ride too slow for D1).</p>"
        )
        return "\n".join(out)
    routes = sorted({str(s.get("route_id")) for s in seg})
    for route in routes:
        worst = sorted(
            (s for s in seg if str(s.get("route_id")) == route),
            key=lambda s: -s["std_m"],
        )[:WORST_SEGMENTS]
        out.append(f"<h3>Route {_e(route)}</h3>")
        out.append(
            "<table><tr><th>ride</th><th>rail</th><th>from [m]</th><th>to [m]</th>"
            "<th>σ [mm]</th><th>mean to peak [mm]</th><th>speed [km/h]</th>"
            "<th>over limit</th></tr>"
        )
        for s in worst:
            over = s.get("exceeds_std")
            out.append(
                f"<tr><td>{_e(s.get('ride_id'))}</td><td>{_e(s.get('rail'))}</td>"
                f"<td>{_num(s.get('start_m'), 1, 0)}</td><td>{_num(s.get('end_m'), 1, 0)}</td>"
                f"<td>{_num(s['std_m'], 1e3)}</td><td>{_num(s.get('mean_to_peak_m'), 1e3)}</td>"
                f"<td>{_num(s.get('speed_mps'), 3.6, 0)}</td>"
                f"<td>{'–' if over is None else 'yes' if over else 'no'}</td></tr>"
            )
        out.append("</table>")
    return "\n".join(out)


def _passes_section(data: _Data) -> str:
    out = ['<h2 id="passes">Pass to pass</h2>']
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in data.passes:
        if r.get("std_mean_m") is not None and r.get("band") in _BANDS:
            groups.setdefault((r["route"], r["band"]), []).append(r)
    if not groups:
        out.append("<p>No multi-pass table yet (no route with reconstructed irregularities).</p>")
        return "\n".join(out)
    out.append(
        "<p>Per route and band, over every pass in the multi-pass table: σ of the "
        "reconstructed vertical irregularity per segment (line: mean, band: min–max), per "
        "rail, and its least-squares trend per day (bars; none with a single pass).</p>"
    )
    keys = sorted(groups, key=lambda k: (k[0], _BANDS.index(k[1])))
    for i, (route, band) in enumerate(keys):
        out.append(
            f"<figure>{_passes_figure(groups[(route, band)], band, f'axlebox-{i}')}"
            f"<figcaption>Route {_e(route)}, {_e(band)}</figcaption></figure>"
        )
    return "\n".join(out)


_CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 70em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
tr.failed td:first-child { color: #b00020; font-weight: bold; }
tr.skipped td { color: #777; }
.err { color: #b00020; } .warn { color: #8a5a00; }
figure { margin: 1em 0; } figure svg { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
code { font-size: 0.9em; }
"""


def render_html_report(
    *,
    title: str,
    rides: Sequence[RideLine],
    rides_files: Iterable[str | PathLike[str]] = (),
    segments_files: Iterable[str | PathLike[str]] = (),
    passes_files: Iterable[str | PathLike[str]] = (),
    facts: Sequence[tuple[str, str]] = (),
    notes: Sequence[str] = (),
) -> str:
    """The report page as one HTML string (see the module docstring for its sections).

    Parameters
    ----------
    title : str
        Page title (escaped).
    rides : sequence of RideLine
        Every ride of the run, with its status and error.
    rides_files, segments_files : iterable of path
        The run's files of the ``rides`` and ``segments`` datasets (scores, worst segments:
        only these rides).
    passes_files : iterable of path
        ``passes/route=<r>/passes.parquet`` files (every pass so far).
    facts : sequence of (str, str)
        Lines of the header table (started, model, engine, …).
    notes : sequence of str
        Notes of the run.
    """
    data = _load(
        [Path(p) for p in rides_files],
        [Path(p) for p in segments_files],
        [Path(p) for p in passes_files],
    )
    head = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in facts)
    note_list = "".join(f"<li>{_e(n)}</li>" for n in notes)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_e(title)}</h1>",
        f"<table>{head}</table>" if head else "",
        f"<ul>{note_list}</ul>" if note_list else "",
        _rides_section(rides),
        _scores_section(data),
        _worst_section(data),
        _passes_section(data),
        "</body></html>",
    ]
    return "\n".join(p for p in parts if p) + "\n"


def write_html_report(path: str | PathLike[str], **kw: Any) -> Path:
    """:func:`render_html_report` written to ``path`` atomically (temporary file + rename)."""
    return atomic_write_text(path, render_html_report(**kw))
