"""File-level export: what ``axlebox export`` does with tables or MCAP logs."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from axlebox.export.passes import update_passes
from axlebox.export.segments import Thresholds, check_segment_m, check_thresholds
from axlebox.export.write import export_ride, ride_paths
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
    """

    source: Path
    ride_id: str
    route_id: str | None
    files: tuple[Path, ...]
    samples: int
    reconstructed: bool


def export_files(
    paths: Sequence[str | PathLike[str]],
    dataset_dir: str | PathLike[str],
    *,
    model: str | PathLike[str] | None = None,
    segment_m: float = 200.0,
    thresholds: Mapping[str, Thresholds] | None = None,
    passes: bool = True,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[ExportedRide], list[Path]]:
    """Export every file in ``paths``; then rebuild the pass tables of the routes touched.

    Inputs are reconstruction or ride tables (Parquet) or MCAP logs (ingested with the default
    options). With ``model``, every ride is reconstructed with that model file first (measured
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

    Returns
    -------
    (list of ExportedRide, list of Path)
        The rides exported, and the pass files written.
    """
    L = check_segment_m(segment_m)
    th = check_thresholds(thresholds)
    loaded = None if model is None else load_model(model)
    done = []
    for p in paths:
        src = Path(p)
        table = load_ride(src)
        check_not_inputs(ride_paths(table, dataset_dir), [*paths, model])
        if loaded is not None:
            table = reconstruct_ride(table, loaded)
        files = export_ride(table, dataset_dir, segment_m=L, thresholds=th)
        route = table.meta.get("route_id")
        done.append(
            ExportedRide(
                src,
                str(table.meta.get("ride_id", src.stem)),
                None if route is None else str(route),
                tuple(files),
                len(table),
                any(n.startswith(RECON_PREFIX) for n in table.signals),
            )
        )
        if progress:
            progress(src.name)
    routes = sorted({d.route_id for d in done if d.route_id and d.reconstructed})
    written = update_passes(dataset_dir, segment_m=L, routes=routes) if passes and routes else []
    return done, written
