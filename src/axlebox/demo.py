"""``axlebox demo``: the whole pipeline on a built-in simulated fleet, like the paper's experiment.

:func:`run_demo` simulates, ingests, fits and reconstructs: eight 20 s rides at 30–100 km/h are
simulated, ingested and used to fit (cross-validated by whole rides); two 60 s rides on another
line at speeds none of the eight had are reconstructed from their accelerations alone and scored
against the simulator's truth. Contact forces are fitted on the forces *measured* by the
instrumented wheelset (strain gauges → bending moments → forces, the paper's experiment and its
Table 3); irregularities on the simulator's true rail profile (the paper's simulation and its
Table 2). :func:`run_full_demo` adds what analysts and engineers get: every ride
reconstructed and exported to the partitioned datasets (with the multi-pass tables of both
lines), a Rerun recording of each test ride with the model's diagnostics, and
``report.html`` (the page a batch writes: rides, validation scores, worst D1 segments,
pass-to-pass plots).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from axlebox.export import export_files
from axlebox.ingest import ingest_file
from axlebox.process.fit import FitOptions
from axlebox.process.pipeline import fit_files, reconstruct_files
from axlebox.process.reconstruct import results_table
from axlebox.sim import simulate_fleet
from axlebox.viz import write_recordings

__all__ = ["DEMO_TARGETS", "DemoResult", "FullDemo", "run_demo", "run_full_demo"]

DEMO_TARGETS = (
    "ws1_left.force.z",
    "ws1_right.force.z",
    "ws1_left.force.y",
    "ws1_right.force.y",
    "truth.ws1_left.irr.z",
    "truth.ws1_right.irr.z",
    "truth.ws1_left.irr.y",
    "truth.ws1_right.irr.y",
)


@dataclass(frozen=True)
class DemoResult:
    """What the demo wrote and printed."""

    rides: tuple[Path, ...]
    tables: tuple[Path, ...]
    model: Path
    reconstructions: tuple[Path, ...]
    text: str
    test_scores: dict[str, float]


def run_demo(
    out_dir: str | Path,
    *,
    seed: int = 0,
    train_rides: int = 8,
    train_duration_s: float = 20.0,
    test_rides: int = 2,
    test_duration_s: float = 60.0,
    say: Callable[[str], None] = lambda line: None,
    options: FitOptions | None = None,
) -> DemoResult:
    """Run the demo pipeline under ``out_dir`` (rides/, tables/, model.json, recon/).

    Parameters
    ----------
    out_dir
        Where everything is written (created).
    seed
        Seeds the identification fleet; the test rides use ``seed + 1`` (another line).
    train_rides, train_duration_s
        Identification rides and their length in s (30–100 km/h).
    test_rides, test_duration_s
        Test rides and their length in s (45–85 km/h, on another line).
    say
        Called with one line per step (the CLI prints them).
    options
        The fit's search (default :class:`~axlebox.process.fit.FitOptions`); tests of the
        plumbing pass a smaller one.

    Returns
    -------
    DemoResult
        The files written, the printed text and the mean test score per target.
    """
    out = Path(out_dir)
    say(f"simulating {train_rides} rides of {train_duration_s:g} s at 30-100 km/h ...")
    train = list(
        simulate_fleet(
            out / "rides",
            rides=train_rides,
            seed=seed,
            duration_s=train_duration_s,
            speed_kmh=(30.0, 100.0),
        )
    )
    say(f"simulating {test_rides} test rides of {test_duration_s:g} s on another line ...")
    test = list(
        simulate_fleet(
            out / "rides",
            rides=test_rides,
            seed=seed + 1,
            duration_s=test_duration_s,
            speed_kmh=(45.0, 85.0),
            first_index=train_rides,
        )
    )
    say("ingesting MCAP -> Parquet ride tables ...")
    tables = [ingest_file(p, out / "tables").output for p in (*train, *test)]
    say(f"fitting {len(DEMO_TARGETS)} reconstructions (identify + select + invert) ...")
    model_path = out / "model.json"
    model = fit_files(tables[:train_rides], model_path, targets=DEMO_TARGETS, options=options)
    say("reconstructing the test rides from accelerations alone ...")
    done = reconstruct_files(tables[train_rides:], model_path, out / "recon")
    scheme = next(iter(model.targets)).validation.get("scheme", "cross-validation")
    lines = (
        [
            f"Validation rides ({', '.join(model.validation_rides)}), fitted on "
            f"{', '.join(model.identification_rides)}:"
        ]
        if model.validation_rides
        else [
            f"Held-out scores ({scheme} over {len(model.identification_rides)} rides, each "
            f"scored by a model that never saw it); final models refitted on all of them:"
        ]
    )
    for t in model.targets:
        lines.append(f"  {t.name:24s} {t.method}: Pearson {100 * t.validation['pearson']:.1f} %")
    scores = [s for d in done for s in d.scores]
    lines.append("")
    lines.append(
        results_table(
            scores,
            title=f"Test rides ({', '.join(d.ride_id for d in done)})"
            ", reconstructed vs true, Pearson correlation (paper: Tables 2-3)",
        )
    )
    for d in done:
        lines.append(f"  {d.ride_id}: {d.observable}")
    per_target: dict[str, list[float]] = {}
    for s in scores:
        per_target.setdefault(s.target, []).append(s.pearson)
    return DemoResult(
        tuple(train + test),
        tuple(tables),
        model_path,
        tuple(d.output for d in done),
        "\n".join(lines),
        {k: sum(v) / len(v) for k, v in per_target.items()},
    )


@dataclass(frozen=True)
class FullDemo:
    """The demo's fit and test-ride result plus the dataset, the recordings and the report page."""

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
    ``options`` of :func:`run_demo`) shrink the fleet and the search, for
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
