"""Work functions for the worker-loss tests (importable by pool workers)."""

from __future__ import annotations

import os

from axlebox.batch import RideResult, RideTask, process_ride


def die_on_killer(task: RideTask) -> RideResult:
    """Kill the worker process on a ride whose file is named ``killer*``; work on the others."""
    if os.path.basename(task.source).startswith("killer"):
        os._exit(3)
    return process_ride(task)
