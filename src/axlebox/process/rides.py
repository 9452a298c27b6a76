"""The process stage's view of ride tables: loading, gap filling, derived measured forces."""

from __future__ import annotations

import dataclasses
import json
import tomllib
import warnings
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxWarning, ConfigError, DataError, InputError
from axlebox.ingest import LOG_SUFFIXES, RideTable, read_ride, read_ride_table
from axlebox.process.forces import bending_moment, wheel_forces
from axlebox.vehicle import Vehicle, load_vehicle, vehicle_from_dict

__all__ = [
    "SPEED",
    "filled",
    "load_ride",
    "ride_name",
    "ride_speed",
    "vehicle_of",
    "with_measured_forces",
    "with_signals",
    "within_reach",
]

FloatArray = NDArray[np.float64]
SPEED = "vehicle.speed"
_BOX = {"left": "axlebox_fl", "right": "axlebox_fr"}


def load_ride(path: str | PathLike[str], **ingest_options: Any) -> RideTable:
    """A ride table from Parquet (``axlebox ingest`` output) or straight from a ride log: an
    MCAP file, a rosbag2 bag directory, a ``.db3`` or a ROS 1 ``.bag`` file
    (:func:`axlebox.ingest.read_ride`)."""
    p = Path(path)
    if p.suffix.lower() in LOG_SUFFIXES or p.is_dir():
        return read_ride(p, **ingest_options)
    if p.suffix.lower() == ".parquet":
        return read_ride_table(p)
    raise DataError(
        f"{p}: expected a ride table (.parquet) or a ride log (.mcap, .db3, .bag, or a rosbag2 "
        "bag directory)"
    )


def ride_name(table: RideTable) -> str:
    """The ride's id from its metadata, else its source file name (for messages and keys)."""
    return str(table.meta.get("ride_id") or table.meta.get("source", {}).get("name", "ride"))


def filled(table: RideTable, name: str) -> tuple[FloatArray, NDArray[np.bool_]]:
    """A signal with its gaps bridged linearly (ends held), and the validity mask.

    Filters need contiguous samples; scores use only the valid ones.
    """
    if name not in table.signals:
        raise InputError(f"ride {ride_name(table)} has no signal {name!r}")
    x = np.asarray(table.signals[name], dtype=np.float64)
    ok = np.asarray(table.valid[name], dtype=bool) & np.isfinite(x)
    if not ok.any():
        raise DataError(f"ride {ride_name(table)}: signal {name!r} has no valid sample")
    if ok.all():
        return x, ok
    idx = np.arange(x.size)
    return np.interp(idx, idx[ok], x[ok]), ok


def within_reach(ok: NDArray[np.bool_], reach: int) -> NDArray[np.bool_]:
    """Samples whose whole window ``[t − reach, t + reach]`` is valid and inside the ride.

    A two-sided filter of ±``reach`` samples is only as good as its inputs there: near a
    gap or a ride's end it weighs bridged or missing samples.
    """
    if reach <= 0:
        return ok.copy()
    bad = np.concatenate([np.ones(reach, bool), ~ok, np.ones(reach, bool)]).astype(np.int64)
    c = np.concatenate([[0], np.cumsum(bad)])
    window = c[2 * reach + 1 :] - c[: -(2 * reach + 1)]
    return np.asarray(window == 0)


def ride_speed(table: RideTable) -> FloatArray:
    """Speed per sample, m/s (gaps bridged)."""
    return filled(table, SPEED)[0]


def vehicle_of(table: RideTable) -> Vehicle:
    """The vehicle a ride was recorded on: the ``axlebox.vehicle`` MCAP metadata it carries
    (``json`` — what the simulator writes — or ``toml`` key), else the built-in wagon."""
    where = f"ride {ride_name(table)} metadata"
    config = table.meta.get("vehicle_config") or {}
    try:
        if isinstance(config, Mapping) and config.get("json"):
            return vehicle_from_dict(json.loads(str(config["json"])), source=where)
        if table.meta.get("vehicle_toml"):
            return vehicle_from_dict(tomllib.loads(str(table.meta["vehicle_toml"])), source=where)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{where}: unreadable vehicle parameters ({err})") from err
    warnings.warn(
        f"ride {ride_name(table)} names no vehicle (axlebox.vehicle metadata): measured forces "
        f"use the built-in Fals wagon's axle and lever arms; pass your vehicle file",
        AxleboxWarning,
        stacklevel=2,
    )
    return load_vehicle()


def with_signals(
    table: RideTable,
    extra: dict[str, tuple[FloatArray, NDArray[np.bool_], str]],
    *,
    meta: dict[str, Any] | None = None,
) -> RideTable:
    """A copy of the table with extra ``name → (values, valid, unit)`` signals (and metadata)."""
    signals = dict(table.signals)
    valid = dict(table.valid)
    units = dict(table.units)
    for name, (values, ok, unit) in extra.items():
        signals[name] = np.where(ok, values, np.nan)
        valid[name] = ok
        units[name] = unit
    order = sorted(signals)
    return dataclasses.replace(
        table,
        signals=MappingProxyType({k: signals[k] for k in order}),
        valid=MappingProxyType({k: valid[k] for k in order}),
        units=MappingProxyType({k: units[k] for k in order}),
        meta=MappingProxyType({**table.meta, **(meta or {})}),
    )


def with_measured_forces(
    table: RideTable, vehicle: Vehicle | None = None, *, lowpass_hz: float | None = None
) -> RideTable:
    """Add ``ws1_{left,right}.force.{z,y}`` computed from the axle strain bridges.

    Sides without the four strain signals and the axle-box vertical acceleration are skipped;
    a table that already has the force signals keeps them.
    """
    if vehicle is None:
        if not any(n.startswith("ws1_") and ".strain." in n for n in table.signals):
            return table
        vehicle = vehicle_of(table)
    e, w = vehicle.axle.youngs_modulus, vehicle.axle.section_modulus
    extra = {}
    for side, box in _BOX.items():
        needed = [f"ws1_{side}.strain.{k}" for k in ("a1", "b1", "a2", "b2")]
        needed.append(f"{box}.acc.z")
        if not all(n in table.signals for n in needed) or f"ws1_{side}.force.z" in table.signals:
            continue
        if not all(np.any(table.valid[n]) for n in needed):
            warnings.warn(
                f"ride {ride_name(table)}: a ws1_{side} strain bridge or axle-box "
                f"accelerometer has no valid sample; no measured ws1_{side} forces",
                AxleboxWarning,
                stacklevel=2,
            )
            continue
        arrays = [filled(table, n) for n in needed]
        ok = np.logical_and.reduce([a[1] for a in arrays])
        s = [a[0] for a in arrays]
        m1 = bending_moment(s[0], s[1], youngs_modulus=e, section_modulus=w)
        m2 = bending_moment(s[2], s[3], youngs_modulus=e, section_modulus=w)
        f = wheel_forces(
            m1, m2, s[4], vehicle=vehicle, side=side, lowpass_hz=lowpass_hz, fs=table.rate_hz
        )
        extra[f"ws1_{side}.force.z"] = (f.vertical, ok, "N")
        extra[f"ws1_{side}.force.y"] = (f.lateral, ok, "N")
    return with_signals(table, extra) if extra else table
