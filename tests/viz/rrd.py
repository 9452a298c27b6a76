"""Read a recording back with Rerun's own reader (``rerun.chunk.RrdReader``) for the tests."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader


@dataclass
class Entity:
    """What one entity holds: static components and the temporal rows (concatenated)."""

    static: dict[str, Any] = field(default_factory=dict)
    temporal: list[pa.RecordBatch] = field(default_factory=list)

    def table(self) -> pa.Table:
        return pa.Table.from_batches(self.temporal)

    @property
    def rows(self) -> int:
        return sum(b.num_rows for b in self.temporal)

    @property
    def timelines(self) -> set[str]:
        names = set()
        for b in self.temporal:
            for f in b.schema:
                if (f.metadata or {}).get(b"rerun:kind") == b"index":
                    names.add(f.name)
        return names


def read(path: Path) -> tuple[dict[str, Any], dict[str, Entity]]:
    """(store info, entity path → Entity) of the recording in ``path``."""
    reader = RrdReader(path)
    (rec,) = reader.recordings()
    info = {
        "application_id": rec.application_id,
        "recording_id": rec.recording_id,
        "blueprints": len(reader.blueprints()),
    }
    return info, _entities(reader, rec)


def read_all(path: Path) -> dict[str, tuple[str, dict[str, Entity]]]:
    """recording id → (application id, entities) of every recording in ``path``, and
    ``"blueprints"`` → the application ids of its blueprints (e.g. one file a server saved)."""
    reader = RrdReader(path)
    out: dict[str, Any] = {
        rec.recording_id: (rec.application_id, _entities(reader, rec))
        for rec in reader.recordings()
    }
    out["blueprints"] = sorted(bp.application_id for bp in reader.blueprints())
    return out


def _entities(reader: RrdReader, store: Any) -> dict[str, Entity]:
    entities: dict[str, Entity] = {}
    for chunk in reader.stream(store=store):
        ent = entities.setdefault(chunk.entity_path, Entity())
        rb = chunk.to_record_batch()
        if chunk.is_static:
            for name in rb.schema.names:
                if name != "rerun.controls.RowId":
                    ent.static[name] = rb.column(name)[0].as_py()
        else:
            ent.temporal.append(rb)
    return entities


def scalars(ent: Entity) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(timestamp ns, values (rows, series), distance_mm or None), sorted by time."""
    t = ent.table()
    stamp = t.column("timestamp").cast(pa.int64()).to_numpy()
    lists = t.column("Scalars:scalars").combine_chunks()
    width = len(lists[0].as_py())
    values = lists.flatten().to_numpy(zero_copy_only=False).reshape(-1, width)
    dist = t.column("distance_mm").to_numpy() if "distance_mm" in t.column_names else None
    order = np.argsort(stamp, kind="stable")
    return stamp[order], values[order], None if dist is None else dist[order]


def tensor(value: Any) -> np.ndarray:
    """The numbers of a static TensorData component read back as Python (BarChart values)."""
    (item,) = value
    buf = item["buffer"]
    return np.asarray(buf[1] if isinstance(buf, tuple) else buf, dtype=np.float64)


def text(ent: Entity) -> str:
    """The text of a static TextDocument."""
    (value,) = ent.static["TextDocument:text"]
    return str(value)


def strip(ent: Entity) -> np.ndarray:
    """The one line strip of a static LineStrips2D, shape (n, 2) (a chart curve: x, y)."""
    (points,) = ent.static["LineStrips2D:strips"]
    return np.asarray(points, dtype=np.float64)


def blueprint_views(path: Path, *, last: bool = False) -> tuple[set[str], dict[str, str]]:
    """(container and view names, view name → origin) of the recording's blueprint (the
    only one, or with ``last`` the last of several)."""
    reader = RrdReader(path)
    if last:
        bp = reader.blueprints()[-1]
    else:
        (bp,) = reader.blueprints()
    names: set[str] = set()
    origins: dict[str, str] = {}
    for chunk in reader.stream(store=bp):
        rb = chunk.to_record_batch()
        cols = rb.schema.names
        display = next((n for n in cols if n.endswith("display_name")), None)
        if display is None:
            continue
        label = [x for row in rb.column(display).to_pylist() for x in (row or [])]
        names.update(label)
        if "ViewBlueprint:space_origin" in cols and label:
            (origin,) = rb.column("ViewBlueprint:space_origin").to_pylist()[0]
            origins[label[0]] = origin
    return names, origins
