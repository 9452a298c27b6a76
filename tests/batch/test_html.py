"""``report.html``: written by every batch, self-contained, errors escaped, plots inline."""

from __future__ import annotations

import re
from pathlib import Path

from axlebox.batch import run_batch
from axlebox.batch.html import RideLine, render_html_report


def assert_self_contained(text: str) -> None:
    """No external reference of any kind: no URL, no script, no stylesheet link, no import;
    every href/src/url() points inside the page."""
    assert not re.search(r"(?i)\b(?:https?|ftp|file)://", text)
    assert not re.search(r"""(?:=|\()\s*["']?//""", text)  # protocol-relative
    assert not re.search(r"(?i)<script|<link|<iframe|<img|<object|<embed|@import", text)
    for ref in re.findall(r"(?i)(?:href|src)\s*=\s*[\"']([^\"']*)", text):
        assert ref.startswith("#"), ref
    for ref in re.findall(r"(?i)url\(([^)]*)\)", text):
        assert ref.strip("'\"").startswith("#"), ref


def svgs(text: str) -> list[str]:
    """The inline <svg> elements."""
    return re.findall(r"<svg\b.*?</svg>", text, flags=re.S)


NASTY = "NotMcapError: <script>alert('x')</script> & \"quoted\" in a<b>.mcap"


def test_strings_from_the_data_are_escaped() -> None:
    page = render_html_report(
        title="night <1>",
        rides=[
            RideLine("logs/a<b>.mcap", "failed", name="vehicle=v/date=d/r&1", error=NASTY),
            RideLine("logs/ok.mcap", "ok", name="ok", warnings=("AxleboxWarning: <w>",)),
            RideLine("logs/old.mcap", "skipped"),
        ],
        notes=["<note>"],
    )
    assert "<script>" not in page and "a<b>" not in page and "<note>" not in page
    assert (
        "NotMcapError: &lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; "
        "&quot;quoted&quot; in a&lt;b&gt;.mcap"
    ) in page
    assert "<title>night &lt;1&gt;</title>" in page
    assert "Rides: 1 ok, 1 failed, 1 skipped" in page
    assert "AxleboxWarning: &lt;w&gt;" in page
    assert_self_contained(page)


def test_every_batch_writes_report_html(logs: Path, fleet: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "out"
    report = run_batch([logs], fleet["model"], out, workers=2)
    assert report.exit_code == 1
    page = (out / "report.html").read_text(encoding="utf-8")
    assert_self_contained(page)
    assert "Rides: 4 ok, 2 failed, 0 skipped" in page
    for r in report.failed:  # each failed ride with its one-line error, escaped
        assert r.error
        assert f'<span class="err">{_escape(r.error)}</span>' in page
    # the fleet's model reconstructs forces: scores per ride and target, no irregularity
    for r in report.ok:
        assert r.name.rsplit("/", 1)[-1] in page
    assert "ws1_left.force.z" in page and "Validation: reconstructed vs reference" in page
    assert "No observable D1 segment in this run" in page
    assert not list(out.glob(".*.tmp"))
    # a rerun skips every good ride: listed as skipped
    again = run_batch([logs], fleet["model"], out, workers=1)
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f"Rides: 0 ok, 2 failed, {len(again.skipped)} skipped" in page


def _escape(text: str) -> str:
    import html

    return html.escape(text, quote=True)
