"""Ride ids that clash: two different rides under one (vehicle, ride id) in one dataset.

A dataset keeps one file per vehicle and ride id (:mod:`axlebox.export.dataset`), so a ride
exported under an id the dataset already holds replaces what is there. That is right for the
*same* ride exported again (re-ingested, reconstructed with another model) and wrong for a
different ride that happens to share the id (another logger's numbering, a reused name).

Same or different is decided by content: the SHA-256 of the log the ride was read from
(``source.sha256`` of the table's metadata, recorded in the ``rides`` dataset as
``source_sha256``). Equal hashes: the same ride, replaced. Different hashes, or a hash missing
on either side (nothing to tell them apart by): a clash, handled by ``on_conflict``:

``"error"`` (the default)
    refuse with a :class:`~axlebox.errors.ClashError` naming both sources; nothing written.
``"replace"``
    overwrite the ride that was there (what every export did before).
``"rename"``
    export under ``<ride id>-<8 hex digits of its SHA-256>`` (16, 32, 64 digits when that is
    taken too; :func:`axlebox.paths.clash_names`), as the nightly batch names its clashes; the
    rows carry the new id. The same ride renamed once keeps its name on every later export.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from dataclasses import dataclass
from os import PathLike

from axlebox.errors import ClashError, InputError
from axlebox.export.dataset import ride_file, ride_keys
from axlebox.ingest import RideTable
from axlebox.parquet import read_parquet_file
from axlebox.paths import clash_names, safe_name

__all__ = ["ON_CONFLICT", "Claim", "claim_ride_id", "recorded_source"]

#: What to do when a ride id is taken by other content (module docstring).
ON_CONFLICT = ("error", "replace", "rename")


@dataclass(frozen=True)
class Claim:
    """Who holds a (vehicle, ride id): the log's SHA-256 (None: unknown) and a name for it."""

    sha256: str | None
    source: str


def _source_of(table: RideTable) -> Claim:
    src = table.source
    sha = src.get("sha256") or None
    return Claim(None if sha is None else str(sha), str(src.get("name") or "a table"))


def recorded_source(dataset_dir: str | PathLike[str], vehicle: str, ride: str) -> Claim | None:
    """The source of the ride ``(vehicle, ride)`` in the dataset's ``rides`` rows, if any.

    ``vehicle`` and ``ride`` are the safe partition names (:func:`~axlebox.export.ride_keys`);
    the ride's file may lie in any ``date=`` partition.
    """
    probe = ride_file(dataset_dir, "rides", vehicle=vehicle, date="2000-01-01", ride=ride)
    for path in sorted(probe.parent.parent.glob(f"date=*/{probe.name}")):
        try:
            rows = read_parquet_file(path, ["source_sha256", "source_file"]).to_pylist()
        except Exception:  # unreadable or of another layout: taken, by nobody we can name
            return Claim(None, str(path))
        for row in rows:
            sha = row.get("source_sha256") or None
            return Claim(None if sha is None else str(sha), str(row.get("source_file") or path))
    return None


def claim_ride_id(
    table: RideTable,
    dataset_dir: str | PathLike[str],
    *,
    on_conflict: str = "error",
    source: str | None = None,
    claimed: MutableMapping[tuple[str, str], Claim] | None = None,
) -> str:
    """The (safe) ride id ``table`` is exported under in ``dataset_dir`` (module docstring).

    Parameters
    ----------
    table : RideTable
        The ride to export.
    dataset_dir : path
        Root of the datasets.
    on_conflict : {"error", "replace", "rename"}
        What to do when the id is taken by other content.
    source : str, optional
        How to name this ride in messages (default: its source file name).
    claimed : mutable mapping, optional
        ``(vehicle, ride id) → Claim`` of rides claimed earlier in the same export but not
        written yet; this ride's claim is added.

    Raises
    ------
    ClashError
        ``on_conflict="error"`` and the id is taken by other content; or ``"rename"`` and the
        ride has no source SHA-256 to be renamed by.
    InputError
        An unknown ``on_conflict``.
    """
    if on_conflict not in ON_CONFLICT:
        raise InputError(
            f"on_conflict must be one of {', '.join(ON_CONFLICT)}, got {on_conflict!r}"
        )
    vehicle, _, ride = ride_keys(table)
    mine = _source_of(table)
    label = source or mine.source
    claimed = {} if claimed is None else claimed

    def holder(ride_id: str) -> Claim | None:
        key = (vehicle, ride_id)
        return claimed[key] if key in claimed else recorded_source(dataset_dir, vehicle, ride_id)

    def same(other: Claim | None) -> bool:
        return other is None or (mine.sha256 is not None and other.sha256 == mine.sha256)

    other = holder(ride)
    name = ride
    if not same(other) and on_conflict != "replace":
        assert other is not None
        if on_conflict == "error":
            theirs = f" (sha256 {other.sha256[:12]})" if other.sha256 else ""
            raise ClashError(
                f"{label}: ride id {ride} of vehicle {vehicle} is already in {dataset_dir} "
                f"from {other.source}{theirs}, other content; nothing written (export "
                f"--on-conflict rename keeps both, replace overwrites)"
            )
        if mine.sha256 is None:
            raise ClashError(
                f"{label}: ride id {ride} of vehicle {vehicle} is taken in {dataset_dir} by "
                f"{other.source}, and this ride records no source SHA-256 to be renamed by"
            )
        free = (n for n in clash_names(ride, mine.sha256) if same(holder(n)))
        found = next(free, None)
        if found is None:
            raise ClashError(f"{label}: every name for ride id {ride} is taken in {dataset_dir}")
        name = safe_name(found, what="ride id")
    claimed[(vehicle, name)] = Claim(mine.sha256, label)
    return name
