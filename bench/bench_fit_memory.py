"""Peak memory of a fit against the length of its identification rides (issue 16).

One log (e.g. the 10 min ride of ``bench_cost``) cut into ``--parts`` rides of equal length,
then ``fit_targets`` of one target (``--target``, default ``ws1_left.force.z``) with one method
and no blends; the process's peak
resident set (``VmHWM``, reset after loading) and the fit's wall time.

Run: ``.venv/bin/python -m bench.bench_fit_memory LOG [--parts 3] [--method narx] [--target T]``
"""

from __future__ import annotations

import argparse
import gc
import time
import warnings
from pathlib import Path

from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.pipeline import load_rides
from axlebox.process.tables import table_rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--parts", type=int, default=3)
    ap.add_argument("--method", default="narx")
    ap.add_argument("--target", default="ws1_left.force.z")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    (table,) = load_rides([args.log])
    n = len(table) // args.parts
    rides = [table_rows(table, slice(i * n, (i + 1) * n)) for i in range(args.parts)]
    gc.collect()
    Path("/proc/self/clear_refs").write_text("5")  # VmHWM := VmRSS
    t0 = time.perf_counter()
    opts = FitOptions(methods=(args.method,), blend=False)
    fit_targets(rides, [args.target], options=opts)
    wall = time.perf_counter() - t0
    peak = next(
        int(line.split()[1]) / 1024
        for line in Path("/proc/self/status").read_text().splitlines()
        if line.startswith("VmHWM:")
    )
    print(
        f"| {args.method}, {args.target} | {args.parts} × {n} rows | {peak:.0f} MB | {wall:.0f} s |"
    )


if __name__ == "__main__":
    main()
