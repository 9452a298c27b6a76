"""What the nightly multi-pass update costs as a route's history grows: incremental vs rebuild.

Usage::

    .venv/bin/python -m bench.bench_passes DATASETS [--at 25,50,100]

``DATASETS`` is a batch's ``datasets/`` directory whose rides share a route (e.g. ``bench_cost
--cases 10s --keep``: ``bench/out/cost/run-10s/datasets``, 100 passes of 10 s). Its rides, in
start-time order, are copied into two scratch datasets. For each history size N of ``--at``:
the first N - 1 passes are there and one dataset's tables updated (the night before), then
pass N arrives and, in one process, ``update_passes(incremental=True)`` updates that dataset
(the batch's way) and ``update_passes()`` rebuilds the other; the CPU seconds of each are
printed, and whether their tables are the same (the inputs' digest aside: the two datasets'
files have other modification times).
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from axlebox.export import update_passes
from axlebox.parquet import read_parquet_file


def _rides(root: Path) -> list[tuple[int, list[Path]]]:
    """(start time, the ride's files of each per-ride dataset), in start-time order."""
    out = []
    for f in sorted((root / "rides").rglob("*.parquet")):
        start = read_parquet_file(f, ["start_time"]).column(0).cast(pa.int64())[0].as_py()
        rel = f.relative_to(root / "rides")
        kinds = ("rides", "samples", "segments")
        out.append((int(start), [root / d / rel for d in kinds if (root / d / rel).exists()]))
    return sorted(out, key=lambda r: r[0])


def _copy(files: list[Path], src: Path, dst: Path) -> None:
    for f in files:
        target = dst / f.relative_to(src)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)


def _tables(root: Path) -> list[object]:
    out = []
    for kind in ("passes", "alignments"):
        for f in sorted((root / kind).rglob(f"{kind}.parquet")):
            t = pq.read_table(f)
            meta = json.loads(t.schema.metadata[b"axlebox"])
            meta.pop("inputs_sha256", None)
            out.append(t.replace_schema_metadata({b"axlebox": json.dumps(meta)}))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", type=Path)
    parser.add_argument(
        "--at", default="25,50,100", help="history sizes: the night that brings pass N, each N"
    )
    args = parser.parse_args()
    rides = _rides(args.datasets)
    sizes = sorted({min(int(n), len(rides)) for n in args.at.split(",")})
    if sizes[0] < 2:
        raise SystemExit("--at: every history size must be at least 2 passes")
    with tempfile.TemporaryDirectory() as tmp:
        nightly, rebuilt = Path(tmp) / "nightly", Path(tmp) / "rebuilt"
        print("| passes | incremental, CPU s | rebuild, CPU s | ratio | same tables |")
        print("|---:|---:|---:|---:|---|")
        have = 0
        for n in sizes:
            for root in (nightly, rebuilt):
                for _, files in rides[have : n - 1]:
                    _copy(files, args.datasets, root)
            update_passes(nightly, incremental=True)  # the night before (not timed)
            for root in (nightly, rebuilt):
                _copy(rides[n - 1][1], args.datasets, root)
            have = n
            c = time.process_time()
            update_passes(nightly, incremental=True)
            inc = time.process_time() - c
            c = time.process_time()
            update_passes(rebuilt)
            full = time.process_time() - c
            same = all(
                a.equals(b, check_metadata=True)  # type: ignore[attr-defined]
                for a, b in zip(_tables(nightly), _tables(rebuilt), strict=True)
            )
            print(
                f"| {n} | {inc:.2f} | {full:.2f} | {full / max(inc, 1e-9):.1f}× | "
                f"{'yes' if same else 'NO'} |"
            )


if __name__ == "__main__":
    main()
