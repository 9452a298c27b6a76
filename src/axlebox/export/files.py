"""File-level export: what ``axlebox export`` does with tables or MCAP logs."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from axlebox.export.clash import Claim, claim_ride_id
from axlebox.export.passes import update_passes
from axlebox.export.thresholds import Thresholds, check_segment_m, check_thresholds
from axlebox.export.write import export_ride, renamed, ride_paths
from axlebox.ingest import load_ride
from axlebox.paths import check_not_inputs
from axlebox.process.modelfile import load_model
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.signals import RECON_PREFIX

__all__ = ["ExportedRide", "export_files"]


@dataclass(frozen=True)
class ExportedRide:
    """One exported input file.

    Attributes
    ----------
    source : Path
        The input (Parquet table or MCAP log).
    ride_id : str
        Its ride id.
    route_id : str or None
        Its route id.
    files : tuple of Path
        The samples, rides and segments files written.
    samples : int
        Grid samples.
    reconstructed : bool
        Whether the exported table has ``recon.*`` columns (else its segments are empty).
    renamed_from : str or None
        The ride id it had, when a clash renamed it (``on_conflict="rename"``).
    """

    source: Path
    ride_id: str
    route_id: str | None
    files: tuple[Path, ...]
    samples: int
    reconstructed: bool
    renamed_from: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "source": str(self.source),
            "ride_id": self.ride_id,
            "route_id": self.route_id,
            "samples": self.samples,
            "reconstructed": self.reconstructed,
            "files": [str(f) for f in self.files],
            "renamed_from": self.renamed_from,
        }


def export_files(
    paths: Sequence[str | PathLike[str]],
    dataset_dir: str | PathLike[str],
    *,
    model: str | PathLike[str] | None = None,
    segment_m: float = 200.0,
    thresholds: Mapping[str, Thresholds] | None = None,
    passes: bool = True,
    progress: Callable[[str], None] | None = None,
    on_conflict: str = "error",
    **ingest_options: Any,
) -> tuple[list[ExportedRide], list[Path]]:
    """Export every file in ``paths``; then rebuild the pass tables of the routes touched.

    Two different rides under one vehicle and ride id — two inputs, or an input and a ride
    already in the dataset — are a clash (:mod:`axlebox.export.clash`), settled by
    ``on_conflict`` for every input before the first is written: a refused export writes
    nothing. (Each input is read twice for it: once to name it, once to export it.)

    Inputs are reconstruction or ride tables (Parquet) or MCAP logs (ingested with
    ``ingest_options``, the keywords of :func:`axlebox.ingest.read_ride`). With ``model``,
    every ride is reconstructed with that model file first (measured
    forces derived from strain where possible), replacing reconstructions it already had. An
    input that is one of the files its ride would be exported to is refused
    (:func:`axlebox.paths.check_not_inputs`) before anything of that ride is written.

    Parameters
    ----------
    paths : sequence of path
        ``.parquet`` tables or ``.mcap`` logs.
    dataset_dir : path
        Root of the datasets.
    model : path, optional
        Model file from ``axlebox fit``.
    segment_m : float
        Segment length, m.
    thresholds : mapping of band to Thresholds, optional
        Exceedance limits.
    passes : bool
        Rebuild the pass tables of the routes touched.
    progress : callable, optional
        Called with each input's file name when it is done.
    on_conflict : {"error", "replace", "rename"}
        When a ride id is taken by another ride (:func:`axlebox.export.export_ride`).
    **ingest_options
        How MCAP inputs are read (:func:`axlebox.ingest.read_ride`'s keywords, e.g.
        ``**IngestOptions(...).read_kwargs()``).

    Returns
    -------
    (list of ExportedRide, list of Path)
        The rides exported, and the pass files written.

    Raises
    ------
    ClashError
        ``on_conflict="error"`` and two different rides share a vehicle and ride id.
    """
    L = check_segment_m(segment_m)
    th = check_thresholds(thresholds)
    loaded = None if model is None else load_model(model)
    claimed: dict[tuple[str, str], Claim] = {}
    names = []
    for p in paths:  # name every ride first: a clash must stop the export before any write
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # read again below, where its warnings count
            table = load_ride(p, **ingest_options)
        name = claim_ride_id(
            table, dataset_dir, on_conflict=on_conflict, source=str(p), claimed=claimed
        )
        check_not_inputs(ride_paths(renamed(table, name), dataset_dir), [*paths, model])
        names.append(name)
    done = []
    for p, name in zip(paths, names, strict=True):
        src = Path(p)
        table = load_ride(src, **ingest_options)
        before = table.ride_id or src.stem
        table = renamed(table, name)
        if loaded is not None:
            table = reconstruct_ride(table, loaded)
        files = export_ride(table, dataset_dir, segment_m=L, thresholds=th, on_conflict="replace")
        route = table.route_id
        ride_id = table.ride_id or src.stem
        done.append(
            ExportedRide(
                src,
                ride_id,
                None if route is None else str(route),
                tuple(files),
                len(table),
                any(n.startswith(RECON_PREFIX) for n in table.signals),
                None if ride_id == before else before,
            )
        )
        if progress:
            progress(src.name)
    routes = sorted({d.route_id for d in done if d.route_id and d.reconstructed})
    written = (
        update_passes(dataset_dir, segment_m=L, routes=routes, incremental=True)
        if passes and routes
        else []
    )
    return done, written
