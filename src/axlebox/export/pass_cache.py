"""What one update of a route's pass tables keeps for the next: ``.cache/passes/route=<r>.cache``.

A route's multi-pass tables are made from every pass of the route; rebuilt from the dataset
each night they would read the route's whole history again (0.5–1.5 s of CPU per ride-hour of
it, measured in ``bench/RESULTS.md``). The update keeps, per route, what it would otherwise
recompute for the passes it has seen (:func:`axlebox.export.update_passes` with
``incremental=True`` reads it back):

- the inputs it was made from: each ride row of the route in ``rides/`` and the size and
  modification time of its ``samples/`` file, in the route's order, with the options and the
  software version (a cache that does not match them is not used);
- the alignment state: the reference pass and its profile length, the passes placed with their
  corrected extents in the order they were placed, the sweep that placed each, the alignment
  and its partner per pass, the first alignment tried in the first sweep;
- per pass, its segment statistics on its corrected positions (signal, band, segment index,
  σ, mean-to-peak): the rows the passes table aggregates.

The file is Parquet (the segment rows, its data pages checksummed) with the rest as JSON in
its metadata, with the JSON's SHA-256: a cache that fails either check is not used. Floats go
through JSON as their shortest repr, which reads back to the same number. The options it was
made with include :func:`numerics`: the code's hash and the numeric libraries' versions. It
sits outside the ``passes/`` and ``alignments/`` datasets, so no reader of them sees it;
deleting it only makes the next update a rebuild.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from importlib import import_module
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from axlebox.atomic import atomic_write
from axlebox.paths import output_path, safe_name

__all__ = [
    "CACHE_VERSION",
    "Entry",
    "cache_file",
    "numerics",
    "read_kept",
    "write_kept",
]

CACHE_VERSION = 1

#: One pass's statistics of one segment: (signal, band, segment index, σ, mean-to-peak)
Entry = tuple[str, str, int, float | None, float | None]

_SCHEMA = pa.schema(
    [
        ("ride_id", pa.string()),
        ("signal", pa.string()),
        ("band", pa.string()),
        ("segment_index", pa.int64()),
        ("std_m", pa.float64()),
        ("mean_to_peak_m", pa.float64()),
    ]
)
_KEY = b"axlebox.pass_cache"
_SHA = b"axlebox.pass_cache.sha256"

#: The modules whose code makes the tables' numbers
_CODE = (
    "axlebox.export.passes",
    "axlebox.export.segments",
    "axlebox.export.thresholds",
    "axlebox.export.pass_cache",
    "axlebox.process.invert.filters",
    "axlebox.process.invert.metrics",
)


@lru_cache(maxsize=1)
def numerics() -> dict[str, str]:
    """What the numbers depend on besides the inputs and options: the SHA-256 of the code that
    computes them, numpy's and scipy's versions and OpenBLAS's forced core type. A cache made
    with other ones is not resumed (the kept numbers would be another code's). The CPU's own
    BLAS kernels are not in it: on another machine a resumed update and a rebuild agree to
    rounding (~1e-14), not bit for bit."""
    import numpy
    import scipy

    code = hashlib.sha256()
    for name in _CODE:
        code.update(Path(str(import_module(name).__file__)).read_bytes())
    return {
        "code_sha256": code.hexdigest(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
    }


def cache_file(root: Path, route: str) -> Path:
    """``<root>/.cache/passes/route=<r>.cache`` (no symbolic link inside ``root``): a Parquet
    file, named so that no ``*.parquet`` glob over the datasets picks it up."""
    name = f"route={safe_name(route, what='route id')}.cache"
    return output_path(root, ".cache", "passes", name)


def write_kept(path: Path, state: dict[str, Any], segments: dict[str, list[Entry]]) -> None:
    """Write a route's ``state`` (JSON values, with ``options`` and ``inputs``) and its passes'
    ``segments`` (in the route's order) atomically (directory created)."""
    cols: dict[str, list[Any]] = {name: [] for name in _SCHEMA.names}
    for rid, entries in segments.items():
        for signal, band, k, std, ptp in entries:
            cols["ride_id"].append(rid)
            cols["signal"].append(signal)
            cols["band"].append(band)
            cols["segment_index"].append(k)
            cols["std_m"].append(std)
            cols["mean_to_peak_m"].append(ptp)
    meta = {"cache_version": CACHE_VERSION, **state, "passes": list(segments)}
    text = json.dumps(meta).encode()
    sha = hashlib.sha256(text).hexdigest().encode()
    table = pa.table(cols, schema=_SCHEMA.with_metadata({_KEY: text, _SHA: sha}))
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:  # the data pages checksummed, the metadata hashed
        pq.write_table(table, f, compression="zstd", write_page_checksum=True)


def read_kept(path: Path) -> tuple[dict[str, Any], dict[str, list[Entry]]] | None:
    """The state and the segments kept in ``path`` (as :func:`write_kept` was given them);
    None when there is none, it cannot be read or it fails its checks (a data page's
    checksum, the metadata's SHA-256, the cache version): the route is then rebuilt."""
    try:
        with pq.ParquetFile(path, page_checksum_verification=True) as f:
            kv = f.metadata.metadata or {}  # the file's own key-value metadata
            table = f.read()
        if hashlib.sha256(kv[_KEY]).hexdigest().encode() != kv[_SHA]:
            return None
        state = json.loads(kv[_KEY])
        if state.pop("cache_version", None) != CACHE_VERSION:
            return None
        segments: dict[str, list[Entry]] = {str(rid): [] for rid in state.pop("passes")}
        rows = zip(*(table.column(n).to_pylist() for n in _SCHEMA.names), strict=True)
        for rid, signal, band, k, std, ptp in rows:
            segments[rid].append((signal, band, k, std, ptp))
    except (OSError, KeyError, ValueError, TypeError, AttributeError, pa.ArrowInvalid):
        return None
    return state, segments
