"""Batch benchmark: ``run_batch`` over simulated rides with 1 and 2 pool workers (and Dask).

Usage::

    .venv/bin/python -m bench.bench_batch [--rides 200] [--duration 10] [--no-dask]

Simulates ``--rides`` rides of ``--duration`` s (``bench/out/batch/logs-…``, kept between
runs), fits the demo's model (forces and irregularities, six targets) on four of them, then runs
the whole batch (discover + hash, ingest, forces, reconstruct, write, export, the multi-pass
tables at the end) into a fresh output directory:

- ``pool-1``, ``pool-2``: the default process pool with 1 and 2 workers;
- ``dask-2`` (unless ``--no-dask``): a ``distributed.LocalCluster`` of 2 worker processes, one
  thread each, through ``scheduler=<its address>`` — the cluster path, with its overheads.

Reports wall time, rides/s, messages/s, worker time per stage per ride, peak RSS per worker
(the largest ``ru_maxrss`` a worker reported), then projects a fleet night from the measured
worker cost per ride-second. Prints Markdown (for ``bench/RESULTS.md``) and writes
``bench/out/batch/results.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import time
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parent / "out" / "batch"


def _logs(rides: int, duration: float) -> list[Path]:
    from axlebox.sim import simulate_fleet

    logs = OUT / f"logs-{rides}x{duration:g}s"
    have = sorted(logs.glob("*.mcap"))
    if len(have) == rides:
        return have
    shutil.rmtree(logs, ignore_errors=True)
    t0 = time.perf_counter()
    paths = list(simulate_fleet(logs, rides=rides, seed=8, duration_s=duration))
    print(f"simulated {rides} rides of {duration:g} s in {time.perf_counter() - t0:.0f} s")
    return paths


def _model(logs: list[Path]) -> Path:
    from axlebox.demo import DEMO_TARGETS
    from axlebox.process.pipeline import fit_files

    model = OUT / "model.json"  # the demo's six targets: forces and both rails' irregularities
    if not model.exists():
        fit_files(logs[:4], model, targets=DEMO_TARGETS)
    return model


def _case(name: str, logs: Path, model: Path, **kw: Any) -> dict[str, Any]:
    from axlebox.batch import run_batch

    out = OUT / f"run-{name}"
    shutil.rmtree(out, ignore_errors=True)
    report = run_batch([logs], model, out, **kw)
    d = report.to_dict()
    n = max(1, d["rides"]["ok"])
    workers: dict[str, float] = {}
    for r in report.results:
        workers[r.worker] = max(workers.get(r.worker, 0.0), r.peak_rss_mb)
    out_bytes = sum(p.stat().st_size for p in out.rglob("*.parquet"))
    return {
        "case": name,
        "wall_s": report.wall_s,
        "rides_ok": d["rides"]["ok"],
        "rides_failed": d["rides"]["failed"],
        "samples": d["samples"],
        "messages": d["messages"],
        "rides_per_s": d["rides"]["ok"] / report.wall_s,
        "messages_per_s": d["messages"] / report.wall_s,
        "stage_s_per_ride": {k: v / n for k, v in d["stage_s"].items()},
        "worker_s_per_ride": sum(d["stage_s"].values()) / n,
        "peak_rss_mb_per_worker": max(workers.values(), default=0.0),
        "workers_seen": len(workers),
        "output_bytes": out_bytes,
        "notes": d["notes"],
    }


def _project(
    base: dict[str, Any], duo: dict[str, Any], duration: float, in_bytes: int, rides: int
) -> list[str]:
    """A fleet night from the measured costs (Markdown lines)."""
    night_s = 100 * 8 * 3600.0  # 100 vehicles × 8 h of ride
    per_ride_s = base["wall_s"] / max(1, base["rides_ok"])  # 1 worker, overheads included
    core_s = per_ride_s / duration * night_s  # core-seconds per night
    eff2 = base["wall_s"] / (2 * duo["wall_s"])  # parallel efficiency measured on 2 workers
    bytes_per_ride_s = in_bytes / (rides * duration)
    out_per_ride_s = base["output_bytes"] / (rides * duration)
    lines = [
        f"- Measured cost, 1 worker, everything included: {per_ride_s:.2f} s per "
        f"{duration:g} s ride = **{per_ride_s / duration * 3600:.0f} core-s per ride-hour** "
        f"(worker time in the stages alone: {base['worker_s_per_ride'] / duration * 3600:.0f} "
        "core-s per ride-hour).",
        f"- A fleet night, 100 vehicles × 8 h = 800 ride-hours: **{core_s / 3600:.0f} "
        f"core-hours**; input {bytes_per_ride_s * night_s / 1e9:.0f} GB of MCAP, output "
        f"{out_per_ride_s * night_s / 1e9:.0f} GB of Parquet.",
        f"- Parallel efficiency measured here with 2 workers: {100 * eff2:.0f} % (2 shared "
        "cores; other jobs were running).",
    ]
    for cores in (8, 16, 32, 64):
        for eff in (0.9,):
            hours = core_s / (cores * eff) / 3600
            lines.append(f"  - {cores} cores at {100 * eff:.0f} % efficiency: {hours:.1f} h wall")
    lines.append(
        "- On a Dask cluster the same per-ride cost applies per worker core (each ride is one "
        "task, no data crosses the scheduler but a small result record); with W worker cores "
        f"the night takes ≈ {core_s / 3600:.0f} / (0.9·W) h, e.g. W = 64 → "
        f"{core_s / (0.9 * 64) / 3600:.1f} h, W = 128 → {core_s / (0.9 * 128) / 3600:.1f} h, "
        "as long as the shared filesystem delivers "
        f"{bytes_per_ride_s * night_s / 1e6 / (core_s / (0.9 * 64)):.1f} MB/s per 64 cores "
        "of input (and about as much again of output). The multi-pass tables run once at "
        "the end, on the client, and are not in these figures' per-ride part."
    )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rides", type=int, default=200)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    logs = _logs(args.rides, args.duration)
    model = _model(logs)
    in_bytes = sum(p.stat().st_size for p in logs)
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load0 = os.getloadavg()
    cases = [
        _case("pool-1", logs[0].parent, model, workers=1),
        _case("pool-2", logs[0].parent, model, workers=2),
    ]
    if not args.no_dask:
        try:
            from distributed import LocalCluster
        except ImportError:
            print("distributed not installed: no dask case")
        else:
            with LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster:
                cases.append(
                    _case("dask-2", logs[0].parent, model, scheduler=cluster.scheduler_address)
                )
    load1 = os.getloadavg()
    info = {
        "date": started,
        "machine": f"{platform.node()} {platform.system()} {platform.release()} "
        f"{platform.machine()}, {os.cpu_count()} CPUs",
        "python": platform.python_version(),
        "rides": args.rides,
        "duration_s": args.duration,
        "input_bytes": in_bytes,
        "load_avg_before_after": [load0, load1],
        "driver_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "cases": cases,
    }
    (OUT / "results.json").write_text(json.dumps(info, indent=2) + "\n")
    print(
        f"\n{args.rides} rides × {args.duration:g} s, {in_bytes / 1e6:.0f} MB of MCAP; "
        f"{info['machine']}; load average {load0[0]:.1f} → {load1[0]:.1f}\n"
    )
    stages = sorted(
        {k for c in cases for k in c["stage_s_per_ride"]},
        key=["ingest", "reconstruct", "write", "export", "viz"].index,
    )
    print(
        "| case | wall s | rides/s | messages/s | "
        + " | ".join(f"{s} s/ride" for s in stages)
        + " | peak RSS/worker MB |"
    )
    print("|---|---:|---:|---:|" + "---:|" * len(stages) + "---:|")
    for c in cases:
        per = " | ".join(f"{c['stage_s_per_ride'].get(s, 0.0):.3f}" for s in stages)
        print(
            f"| {c['case']} | {c['wall_s']:.1f} | {c['rides_per_s']:.2f} | "
            f"{c['messages_per_s']:.0f} | {per} | {c['peak_rss_mb_per_worker']:.0f} |"
        )
    print()
    print("\n".join(_project(cases[0], cases[1], args.duration, in_bytes, args.rides)))
    for c in cases:
        for note in c["notes"]:
            print(f"- {c['case']}: {note}")


if __name__ == "__main__":
    main()
