"""The demo: a simulated fleet through the whole pipeline, like the paper's experiment.

Eight 20 s rides at 30–100 km/h are simulated, ingested and used to fit (four identify, four
validate, by speed); two 60 s rides on another line (another route id) at speeds none of the
eight had are reconstructed from their accelerations alone and scored against the simulator's
truth.
Contact forces are fitted on the forces *measured* by the instrumented wheelset (strain gauges
→ bending moments → forces, the paper's experiment and its Table 3); irregularities on the
simulator's true rail profile (the paper's simulation and its Table 2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from axlebox.ingest import ingest_file
from axlebox.process.fit import FitOptions
from axlebox.process.pipeline import fit_files, reconstruct_files
from axlebox.process.reconstruct import results_table
from axlebox.sim import simulate_fleet

__all__ = ["DEMO_TARGETS", "DemoResult", "run_demo"]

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

    ``options``: the fit's search (default :class:`~axlebox.process.fit.FitOptions`); tests of
    the plumbing pass a smaller one.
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
    tables = [ingest_file(p, out / "tables") for p in (*train, *test)]
    say(f"fitting {len(DEMO_TARGETS)} reconstructions (identify + select + invert) ...")
    model_path = out / "model.json"
    model = fit_files(tables[:train_rides], model_path, targets=DEMO_TARGETS, options=options)
    say("reconstructing the test rides from accelerations alone ...")
    done = reconstruct_files(tables[train_rides:], model_path, out / "recon")
    lines = [
        f"Validation rides ({', '.join(model.validation_rides)}), fitted on "
        f"{', '.join(model.identification_rides)}:"
    ]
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
