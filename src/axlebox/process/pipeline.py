"""File-level process stage: what ``axlebox fit`` and ``axlebox reconstruct`` do.

Inputs are ride tables (Parquet from ``axlebox ingest``) or MCAP logs (ingested on the fly);
measured contact forces ``ws1_{left,right}.force.{z,y}`` are derived from the axle strain
bridges when the rides have them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from axlebox.errors import InputError
from axlebox.ingest import RideTable, load_ride, write_ride_table
from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.measured import with_measured_forces
from axlebox.process.modelfile import ModelFile, load_model, save_model
from axlebox.process.reconstruct import TargetScore, choose_model, reconstruct_ride, score_ride
from axlebox.vehicle import Vehicle

__all__ = ["ReconstructedRide", "fit_files", "load_rides", "reconstruct_files"]


def load_rides(
    paths: Sequence[str | PathLike[str]],
    *,
    progress: Callable[[str], None] | None = None,
    vehicle: Vehicle | None = None,
    **ingest_options: Any,
) -> list[RideTable]:
    """Ride tables of every path, with measured forces derived from strain where possible.

    Parameters
    ----------
    paths
        Ride tables or ride logs (:func:`axlebox.ingest.load_ride`).
    progress
        Called with each input's file name when it is loaded.
    vehicle
        The axle and lever arms that turn strain into forces (default: the vehicle each ride
        names).
    **ingest_options
        Keywords of :func:`axlebox.ingest.read_ride` for the logs.

    Returns
    -------
    list of RideTable
        In the order of ``paths``, with ``ws1_{left,right}.force.{z,y}`` where the ride has
        strain signals.
    """
    tables = []
    for p in paths:
        tables.append(with_measured_forces(load_ride(p, **ingest_options), vehicle))
        if progress:
            progress(Path(p).name)
    return tables


def fit_files(
    paths: Sequence[str | PathLike[str]],
    out: str | PathLike[str],
    *,
    targets: Sequence[str],
    outputs: Sequence[str] | None = None,
    channels: Sequence[str] | None = None,
    validation: Sequence[str] | None = None,
    options: FitOptions | None = None,
    progress: Callable[[str], None] | None = None,
    vehicle: Vehicle | None = None,
    search_progress: Callable[[int, int, str], None] | None = None,
    **ingest_options: Any,
) -> ModelFile:
    """Fit reconstructions of ``targets`` on the rides in ``paths``; write the model file.

    Parameters
    ----------
    paths : sequence of path-like
        Ride tables (``.parquet``) or MCAP logs.
    out : path-like
        The model file to write (JSON).
    targets, outputs, channels, validation, options
        As :func:`axlebox.process.fit.fit_targets`.
    progress : callable, optional
        ``progress(name)``, called per ride loaded.
    vehicle : Vehicle, optional
        The measured forces' axle and lever arms and ``narx``'s axle-box positions (default:
        the vehicle each ride names).
    search_progress : callable, optional
        ``search_progress(done, total, what)``, called per candidate scored
        (:func:`axlebox.process.fit.fit_targets`'s ``progress``).
    **ingest_options
        How MCAP logs are read (:func:`axlebox.ingest.read_ride`'s keywords).

    Returns
    -------
    ModelFile
        The model file as written and read back (its hash included).
    """
    tables = load_rides(paths, progress=progress, vehicle=vehicle, **ingest_options)
    if vehicle is not None:
        options = dataclasses.replace(options or FitOptions(), vehicle=vehicle)
    model = fit_targets(
        tables,
        targets,
        channels=channels,
        outputs=outputs,
        validation=validation,
        options=options,
        progress=search_progress,
    )
    save_model(model, out)
    return load_model(out)  # as a user will read it back (hash included)


@dataclass(frozen=True)
class ReconstructedRide:
    """One reconstructed ride: where it was written, its scores (when it has references) and
    the model file that reconstructed it (of several: the one chosen)."""

    source: Path
    output: Path
    ride_id: str
    scores: tuple[TargetScore, ...]
    observable: str
    model_sha256: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "source": str(self.source),
            "output": str(self.output),
            "ride_id": self.ride_id,
            "observable": self.observable,
            "model_sha256": self.model_sha256,
            "scores": [dataclasses.asdict(s) for s in self.scores],
        }


def reconstruct_files(
    paths: Sequence[str | PathLike[str]],
    model_path: str | PathLike[str] | Sequence[str | PathLike[str]],
    out_dir: str | PathLike[str],
    *,
    progress: Callable[[str], None] | None = None,
    vehicle: Vehicle | None = None,
    **ingest_options: Any,
) -> list[ReconstructedRide]:
    """Reconstruct every ride with the model file; write ``<out_dir>/<stem>.parquet`` each.

    Each ride goes through :func:`~axlebox.process.reconstruct.reconstruct_ride` (measured
    forces, every target, the domain check); the outputs are checked against the inputs
    before anything is written (no two inputs may share a stem, none may be overwritten).

    Parameters
    ----------
    paths
        Ride tables or ride logs (:func:`axlebox.ingest.load_ride`).
    model_path
        Model file from ``axlebox fit``; or several (one per build or load state), each ride
        reconstructed by the first whose identification domain holds it, else by the first
        (:func:`~axlebox.process.reconstruct.choose_model`).
    out_dir
        Directory of the reconstruction tables (created).
    progress
        Called with each input's file name when it is done.
    vehicle
        The axle and lever arms that turn strain into forces (default: the vehicle each ride
        names).
    **ingest_options
        Keywords of :func:`axlebox.ingest.read_ride` for the logs.

    Returns
    -------
    list of ReconstructedRide
        Where each ride was written, its id, scores (against the truth or the measured
        signals, where the ride has them) and the observable band.

    Raises
    ------
    InputError
        Two inputs with one stem, or an output that would overwrite its input.
    ConfigError
        A missing or invalid model file.
    """
    paths_of_models = [model_path] if isinstance(model_path, str | PathLike) else model_path
    models = [load_model(m) for m in paths_of_models]
    if not models:
        raise InputError("give at least one model file")
    out = Path(out_dir)
    stems: dict[str, Path] = {}
    for p in paths:
        src = Path(p)
        if src.stem in stems:
            raise InputError(
                f"{src} and {stems[src.stem]} would both write "
                f"{out / (src.stem + '.parquet')}; reconstruct them separately"
            )
        stems[src.stem] = src
        if (out / f"{src.stem}.parquet").resolve() == src.resolve():
            raise InputError(
                f"{src}: the reconstruction would overwrite its own ride table; "
                f"choose another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    done = []
    for p in paths:
        src = Path(p)
        ride = load_ride(src, **ingest_options)
        model = choose_model(ride, models)
        table = reconstruct_ride(ride, model, vehicle=vehicle)
        target = write_ride_table(table, out / f"{src.stem}.parquet")
        obs = table.reconstruction["observable"]
        done.append(
            ReconstructedRide(
                src,
                target,
                table.ride_id or src.stem,
                tuple(score_ride(table)),
                obs["text"] if obs else "",
                model.sha256,
            )
        )
        if progress:
            progress(src.name)
    return done
