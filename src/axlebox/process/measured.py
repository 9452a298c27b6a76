"""Measured contact forces of a ride: its strain bridges through the vehicle's axle geometry.

The physics (bending moments, the lever-arm equations) is :mod:`axlebox.process.forces`; this
module finds the signals in a ride table and adds the ``ws1_{left,right}.force.{z,y}`` columns.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from collections.abc import Mapping

import numpy as np

from axlebox.errors import AxleboxWarning, ConfigError
from axlebox.ingest import RideTable
from axlebox.process.forces import bending_moment, wheel_forces
from axlebox.process.tables import filled, ride_name, with_signals
from axlebox.signals import axlebox_of
from axlebox.vehicle import Vehicle, load_vehicle, vehicle_from_dict

__all__ = ["vehicle_of", "with_measured_forces"]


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
    for side in ("left", "right"):
        box = axlebox_of(f"ws1_{side}")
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
