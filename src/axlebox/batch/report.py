"""The run report: what a batch did, as JSON (``report.json``), as a page people look at
(``report.html``, :mod:`axlebox.batch.html`) and as a short summary."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from axlebox.atomic import atomic_write_text
from axlebox.batch.work import STAGES, RideResult

__all__ = ["BatchReport", "write_html", "write_report"]


@dataclass(frozen=True)
class BatchReport:
    """One run of the batch.

    ``results`` holds the rides processed in this run (ok or failed, in source order);
    ``skipped`` the sources already done with the same content, model, software and options;
    ``error`` what made the batch itself fail after the rides (then :func:`.run_batch` raises
    it, after writing this report); ``config`` the effective configuration (configuration
    file and command line merged, paths absolute).
    """

    started: str
    finished: str
    wall_s: float
    out_dir: str
    model: str
    model_sha256: str
    software: str
    engine: str
    workers: int | None
    results: tuple[RideResult, ...]
    skipped: tuple[str, ...]
    notes: tuple[str, ...] = ()
    error: str | None = None
    config: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> tuple[RideResult, ...]:
        """Rides done in this run."""
        return tuple(r for r in self.results if r.ok)

    @property
    def failed(self) -> tuple[RideResult, ...]:
        """Rides that failed in this run."""
        return tuple(r for r in self.results if not r.ok)

    @property
    def exit_code(self) -> int:
        """0 when every ride was done, 1 when some failed, 2 when the batch itself failed."""
        return 2 if self.error else 1 if self.failed else 0

    def stage_seconds(self) -> dict[str, float]:
        """Seconds per stage, summed over the rides of this run (worker time, not wall time)."""
        total = dict.fromkeys(STAGES, 0.0)
        for r in self.results:
            for k, v in r.timings.items():
                total[k] = total.get(k, 0.0) + v
        return {k: v for k, v in total.items() if v}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the content of ``report.json``)."""
        ok = self.ok
        samples = sum(r.samples for r in ok)
        messages = sum(r.messages for r in ok)
        wall = max(self.wall_s, 1e-9)
        return {
            "started": self.started,
            "finished": self.finished,
            "wall_s": round(self.wall_s, 3),
            "out_dir": self.out_dir,
            "model": self.model,
            "model_sha256": self.model_sha256,
            "software": self.software,
            "engine": self.engine,
            "workers": self.workers,
            "config": dict(self.config),
            "rides": {
                "ok": len(ok),
                "failed": len(self.failed),
                "skipped": len(self.skipped),
                "total": len(self.results) + len(self.skipped),
            },
            "samples": samples,
            "messages": messages,
            "outside_domain": sum(1 for r in ok if r.outside_domain),
            "stage_s": {k: round(v, 3) for k, v in self.stage_seconds().items()},
            "throughput": {
                "rides_per_s": round(len(ok) / wall, 3),
                "messages_per_s": round(messages / wall, 1),
                "samples_per_s": round(samples / wall, 1),
            },
            "peak_rss_mb": round(max((r.peak_rss_mb for r in self.results), default=0.0), 1),
            "failures": [{"source": r.source, "error": r.error} for r in self.failed],
            "notes": list(self.notes),
            "error": self.error,
            "exit_code": self.exit_code,
            "results": [r.to_dict() for r in self.results],
            "skipped": list(self.skipped),
        }

    def summary(self) -> str:
        """A few lines for the operator."""
        d = self.to_dict()
        n = d["rides"]
        lines = [
            f"batch: {n['ok']} ok, {n['failed']} failed, {n['skipped']} skipped "
            f"(of {n['total']}) in {self.wall_s:.1f} s on {self.engine}",
            f"  {d['samples']} samples, {d['messages']} messages; "
            f"{d['throughput']['rides_per_s']:.2f} rides/s, "
            f"{d['throughput']['messages_per_s']:.0f} messages/s",
        ]
        if d["outside_domain"]:
            lines.append(
                f"  {d['outside_domain']} rides outside the model's identification domain "
                "(reconstructions are extrapolations; see outside_domain in report.json)"
            )
        if d["stage_s"]:
            stages = ", ".join(f"{k} {v:.1f} s" for k, v in d["stage_s"].items())
            lines.append(f"  worker time per stage: {stages}")
        lines.extend(f"  FAILED {f['source']}: {f['error']}" for f in d["failures"])
        lines.extend(f"  note: {note}" for note in self.notes)
        if self.error:
            lines.append(f"  BATCH FAILED: {self.error}")
        out = Path(self.out_dir)
        lines.append(f"  report: {out / 'report.json'}, {out / 'report.html'}")
        return "\n".join(lines)


def write_report(report: BatchReport, path: str | PathLike[str]) -> Path:
    """Write ``report.to_dict()`` as JSON, atomically."""
    return atomic_write_text(path, json.dumps(report.to_dict(), indent=2) + "\n")


def write_html(report: BatchReport, path: str | PathLike[str]) -> Path:
    """Write the run as a static, self-contained ``report.html`` (atomically).

    Rides ok, failed (with their errors) and skipped; the validation scores and the worst D1
    segments of this run's rides (their files in the ``rides`` and ``segments`` datasets);
    plots of every route's multi-pass table (:mod:`axlebox.batch.html`).
    """
    from axlebox.batch.html import RideLine, write_html_report
    from axlebox.batch.work import DATASETS_DIR

    out = Path(report.out_dir)
    lines = [
        RideLine(
            r.source,
            r.status,
            name=r.name,
            error=r.error,
            warnings=r.warnings,
            outside_domain=r.outside_domain,
        )
        for r in report.results
    ]
    lines += [RideLine(s, "skipped", error=None) for s in report.skipped]
    done = [out / o for r in report.ok for o in r.outputs]
    rides_dir, segments_dir = out / DATASETS_DIR / "rides", out / DATASETS_DIR / "segments"
    d = report.to_dict()
    facts = [
        ("started", report.started),
        ("finished", f"{report.finished} ({report.wall_s:.1f} s)"),
        ("model", f"{report.model} (sha256 {report.model_sha256[:12]}…)"),
        ("engine", report.engine),
        ("software", f"axlebox {report.software}"),
        ("samples", f"{d['samples']} in {d['rides']['ok']} rides"),
        ("output", report.out_dir),
    ]
    if report.error:
        facts.append(("BATCH FAILED", report.error))
    return write_html_report(
        path,
        title=f"axlebox batch {report.started}",
        rides=lines,
        rides_files=[p for p in done if p.is_relative_to(rides_dir)],
        segments_files=[p for p in done if p.is_relative_to(segments_dir)],
        passes_files=sorted((out / DATASETS_DIR / "passes").glob("route=*/passes.parquet")),
        facts=facts,
        notes=report.notes,
    )
