"""Peak memory of each stage of one ride, each stage in a process of its own (issue 16, item 2).

For a log and a model: ``read_ride``, ``reconstruct_ride`` and ``export_ride``, each in a fresh
child process that reads its input from the previous stage's file (the ride table's Parquet,
then the samples file, which reads back as the reconstruction table), is warmed up on the
first 3000 rows of it (imports, compiled kernels, caches: not what is measured), then runs the
stage on the whole ride. Per stage: the resident set at its start (input and libraries held),
its peak (``VmHWM``, reset through ``/proc/self/clear_refs``), the difference, and its CPU
seconds. A stage in a process of its own, Arrow on the system allocator, freed memory handed
back (``malloc_trim``) before the stage: memory freed earlier and kept by an allocator would
hide a later stage's peak.

Run: ``.venv/bin/python -m bench.bench_memory LOG MODEL`` — e.g. the 1 h ride and the model
``bench_cost`` keeps in ``bench/out/cost/``. Compare code side by side with
``PYTHONPATH=<worktree>/src``. Linux only.
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

STAGES = ("ingest", "reconstruct", "export")


def _status(key: str) -> float:
    """``/proc/self/status`` entry ``key`` in MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no {key} in /proc/self/status")


def _rows(table: Any, n: int) -> Any:
    """The table's first ``n`` rows (views), for the warm-up (not ``tables.table_rows``: the
    older trees this bench compares side by side lack it)."""
    import dataclasses
    from types import MappingProxyType

    return dataclasses.replace(
        table,
        time=table.time[:n],
        distance=table.distance[:n],
        signals=MappingProxyType({k: v[:n] for k, v in table.signals.items()}),
        valid=MappingProxyType({k: v[:n] for k, v in table.valid.items()}),
    )


def _measure(run: Callable[..., Any], *args: Any) -> tuple[Any, str]:
    import ctypes

    import pyarrow as pa

    gc.collect()
    pa.default_memory_pool().release_unused()
    ctypes.CDLL("libc.so.6").malloc_trim(0)  # freed memory back to the system: a clean start
    Path("/proc/self/clear_refs").write_text("5")  # VmHWM := VmRSS
    before = _status("VmRSS")
    t0 = time.process_time()
    out = run(*args)
    cpu = time.process_time() - t0
    peak = _status("VmHWM")
    return out, f"{before:.0f} MB | {peak:.0f} MB | +{peak - before:.0f} MB | {cpu:.2f}"


def _stage(stage: str, log: str, model_path: str, tmp: Path) -> str:
    """One stage, in this process; writes its output for the next stage."""
    from axlebox.export import export_ride
    from axlebox.ingest import load_ride, read_ride, write_ride_table
    from axlebox.process.modelfile import load_model
    from axlebox.process.reconstruct import reconstruct_ride

    warnings.simplefilter("ignore")  # domain and quality warnings: not what is measured
    model = load_model(model_path)
    if stage == "ingest":
        table, row = _measure(read_ride, log)
        write_ride_table(table, tmp / "ride.parquet")
        return row
    if stage == "reconstruct":
        table = load_ride(tmp / "ride.parquet")
        reconstruct_ride(_rows(table, 3000), model)
        recon, row = _measure(reconstruct_ride, table, model)
        (samples, *_) = export_ride(recon, tmp / "datasets")
        (tmp / "samples").write_text(str(samples))
        return row
    recon = load_ride((tmp / "samples").read_text())
    export_ride(_rows(recon, 3000), tmp / "warm")
    return _measure(export_ride, recon, tmp / "again")[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("model")
    ap.add_argument("--stage", choices=STAGES, help=argparse.SUPPRESS)  # a child's
    ap.add_argument("--tmp", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.stage:
        print(_stage(args.stage, args.log, args.model, Path(args.tmp)))
        return
    print("| stage | RSS at start | peak | + | CPU s |")
    print("|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for stage in STAGES:
            cmd = [sys.executable, "-m", "bench.bench_memory", args.log, args.model]
            out = subprocess.run(
                [*cmd, "--stage", stage, "--tmp", tmp],
                check=True,
                capture_output=True,
                text=True,
                env={**os.environ, "ARROW_DEFAULT_MEMORY_POOL": "system"},  # trimmable
            )
            print(f"| {stage} | {out.stdout.strip().splitlines()[-1]} |")


if __name__ == "__main__":
    main()
