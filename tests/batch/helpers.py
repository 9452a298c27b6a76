"""Work functions for the worker-loss tests (importable by pool workers)."""

from __future__ import annotations

import os

from axlebox.batch import RideResult, RideTask, process_ride


def die_on_killer(task: RideTask) -> RideResult:
    """Kill the worker process on a ride whose file is named ``killer*``; work on the others."""
    if os.path.basename(task.source).startswith("killer"):
        os._exit(3)
    return process_ride(task)


def hold_a_while(task: RideTask) -> RideResult:
    """Record when this ride starts and ends (a line each in ``<out_dir>/times``), sleeping
    between: the memory-budget test reads which rides overlapped."""
    import time

    with open(os.path.join(task.out_dir, "times"), "a") as f:
        f.write(f"start {task.key} {time.monotonic()!r}\n")
    time.sleep(0.8)  # long beside a worker start: rides that may overlap do
    with open(os.path.join(task.out_dir, "times"), "a") as f:
        f.write(f"end {task.key} {time.monotonic()!r}\n")
    return RideResult(task.key, task.source, task.name, "ok")
