"""``axlebox demo``: the whole pipeline on a built-in simulated fleet.

:func:`axlebox.process.demo.run_demo` simulates, ingests, fits and reconstructs (the paper's
experiment); this adds what analysts and engineers get: every ride reconstructed and exported
to the partitioned datasets (with the multi-pass tables of both lines), a Rerun recording
of each test ride with the model's diagnostics, and ``report.html`` (the page a batch writes:
rides, validation scores, worst D1 segments, pass-to-pass plots).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from axlebox.export import export_files
from axlebox.process.demo import DemoResult, run_demo
from axlebox.process.pipeline import reconstruct_files
from axlebox.viz import write_recordings

__all__ = ["FullDemo", "run_full_demo"]


@dataclass(frozen=True)
class FullDemo:
    """The process demo's result plus the dataset, the recordings and the report page."""

    process: DemoResult
    dataset: Path
    recordings: tuple[Path, ...]
    text: str
    report: Path | None = None
    report_s: float = 0.0  # seconds it took to write the report page


def run_full_demo(
    out_dir: str | Path,
    *,
    seed: int = 0,
    say: Callable[[str], None] = lambda line: None,
    **sizes: Any,
) -> FullDemo:
    """Run the demo under ``out_dir``: rides/, tables/, model.json, recon/, dataset/, rrd/,
    report.html.

    ``sizes`` (``train_rides``, ``train_duration_s``, ``test_rides``, ``test_duration_s`` and
    ``options`` of :func:`axlebox.process.demo.run_demo`) shrink the fleet and the search, for
    tests.
    """
    out = Path(out_dir)
    result = run_demo(out, seed=seed, say=say, **sizes)
    n_train = len(result.tables) - len(result.reconstructions)
    say("reconstructing the identification rides too (repeated passes of line 1) ...")
    train = reconstruct_files(result.tables[:n_train], result.model, out / "recon")
    say("exporting the datasets (samples, rides, segments, passes) ...")
    dataset = out / "dataset"
    exported, passes = export_files([*(d.output for d in train), *result.reconstructions], dataset)
    say("writing Rerun recordings of the test rides ...")
    rrd = write_recordings(result.reconstructions, out / "rrd", model_path=result.model)
    say("writing the report page ...")
    t0 = time.perf_counter()
    report = _write_report(out / "report.html", exported, passes, result.model, dataset)
    report_s = time.perf_counter() - t0
    say(f"report page written in {report_s:.1f} s")
    text = "\n".join(
        [
            result.text,
            "",
            f"ride logs     {out / 'rides'}/*.mcap",
            f"ride tables   {out / 'tables'}/*.parquet",
            f"model file    {result.model}",
            f"reconstructed {out / 'recon'}/*.parquet",
            f"datasets      {dataset}/{{samples,rides,segments,passes,alignments}}/",
            f"recordings    {out / 'rrd'}/*.rrd   (open with: rerun {rrd[0]})" if rrd else "",
            f"report page   {report}   (any web browser, no network needed)",
        ]
    )
    return FullDemo(result, dataset, tuple(rrd), text, report, report_s)


def _write_report(
    path: Path, exported: list[Any], passes: list[Path], model: Path, dataset: Path
) -> Path:
    from axlebox.batch.html import RideLine, write_html_report

    files = [f for e in exported for f in e.files]
    return write_html_report(
        path,
        title="axlebox demo",
        rides=[RideLine(str(e.source), "ok", name=e.ride_id) for e in exported],
        rides_files=[f for f in files if "rides" in Path(f).relative_to(dataset).parts[:1]],
        segments_files=[f for f in files if "segments" in Path(f).relative_to(dataset).parts[:1]],
        passes_files=[p for p in passes if Path(p).name == "passes.parquet"],
        facts=[("model", str(model)), ("datasets", str(dataset))],
    )
