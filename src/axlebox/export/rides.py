"""The ``rides`` dataset: one row per ride — identity, extent, speed, model, scores, quality."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pyarrow as pa

from axlebox.errors import DataError
from axlebox.export.samples import track_start
from axlebox.export.schema import RIDES_COLUMNS, arrow_schema
from axlebox.ingest import RideTable
from axlebox.process.reconstruct import score_ride
from axlebox.signals import RECON_PREFIX, SPEED

__all__ = ["observability", "ride_row"]


def observability(table: RideTable) -> Mapping[str, Any] | None:
    """The reconstruction's observable band (``meta["reconstruction"]["observable"]``), if any."""
    rec = table.reconstruction
    obs = rec.get("observable") if isinstance(rec, Mapping) else None
    return obs if isinstance(obs, Mapping) else None


def _speed_stats(table: RideTable) -> tuple[float | None, float | None, float | None]:
    if SPEED not in table.signals:
        return None, None, None
    v = np.asarray(table.signals[SPEED], np.float64)[np.asarray(table.valid[SPEED], bool)]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None, None, None
    return float(v.mean()), float(v.min()), float(v.max())


def _scores(table: RideTable) -> list[dict[str, Any]] | None:
    if not any(n.startswith(RECON_PREFIX) for n in table.signals):
        return None
    try:
        scores = score_ride(table)
    except DataError:  # a reconstruction without one valid sample has no score
        return None
    return [
        {
            "target": s.target,
            "reference": s.reference,
            "pearson": float(s.pearson),
            "fit_percent": float(s.fit),
            "band": s.band,
            "samples": int(s.n),
        }
        for s in scores
    ]


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def ride_row(table: RideTable) -> pa.Table:
    """The one-row ``rides`` table of a ride or reconstruction table."""
    t = np.asarray(table.time, np.int64)
    n = len(table)
    rep: Mapping[str, Any] = table.report or {}
    problems = [
        {"kind": str(p.get("kind", "")), "message": str(p.get("message", ""))}
        for p in rep.get("problems", [])
    ]
    channels = rep.get("channels", {}) or {}
    dropped = sum(int(c.get("dropped", 0) or 0) for c in channels.values())
    truncated = bool(rep.get("truncated", False))
    skipped = int(rep.get("chunks_skipped", 0) or 0)
    lost = int(rep.get("bytes_lost", 0) or 0)
    dist = np.asarray(table.distance, np.float64)
    distance = _finite(float(dist[-1] - dist[0])) if n else None
    start = track_start(table)
    vmean, vmin, vmax = _speed_stats(table)
    rec = table.reconstruction
    obs = observability(table) or {}
    cov = obs.get("coverage") or {}
    fractions = [float(np.mean(v)) for v in table.valid.values()] if n else []
    domain = rec.get("domain") or {}
    source = table.source
    row: dict[str, Any] = {
        "ride_id": (table.ride_id or ""),
        "vehicle_id": table.vehicle,
        "route_id": table.route_id,
        "start_time": int(t[0]) if n else None,
        "end_time": int(t[-1]) if n else None,
        "duration_s": float(t[-1] - t[0]) / 1e9 if n else None,
        "samples": n,
        "rate_hz": float(table.rate_hz),
        "distance_m": distance,
        "track_start_m": start,
        "track_end_m": start + distance if start is not None and distance is not None else None,
        "speed_mean_mps": vmean,
        "speed_min_mps": vmin,
        "speed_max_mps": vmax,
        "signals": len(table.signals),
        "valid_fraction_min": min(fractions) if fractions else None,
        "reconstructed": any(k.startswith(RECON_PREFIX) for k in table.signals),
        "model_sha256": rec.get("model_sha256"),
        "methods": [
            {"target": k, "method": v, "structure": (rec.get("structures") or {}).get(k)}
            for k, v in (rec.get("targets") or {}).items()
        ]
        or None,
        "lambda_min_m": obs.get("lambda_min_m"),
        "lambda_max_m": obs.get("lambda_max_m"),
        "coverage_d1": cov.get("D1"),
        "coverage_d2": cov.get("D2"),
        "coverage_d3": cov.get("D3"),
        "observable": obs.get("text"),
        "domain_inside": all(d["inside"] for d in domain.values()) if domain else None,
        "domain_reasons": [f"{k}: {r}" for k, d in domain.items() for r in d["reasons"]],
        "scores": _scores(table),
        "problems": problems,
        "problem_count": len(problems),
        "truncated": truncated,
        "chunks_skipped": skipped,
        "bytes_lost": lost,
        "dropped_messages": dropped,
        "quality_ok": not (problems or truncated or skipped or lost),
        "source_file": source.get("name"),
        "source_sha256": source.get("sha256"),
    }
    schema = arrow_schema(
        "rides",
        RIDES_COLUMNS,
        about={
            "ride_id": row["ride_id"],
            "vehicle": row["vehicle_id"],
            "route_id": row["route_id"],
        },
    )
    return pa.Table.from_pylist([row], schema=schema)
