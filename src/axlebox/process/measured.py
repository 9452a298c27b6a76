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
from axlebox.process.forces import forces_from_strain, strain_channels, strain_signals
from axlebox.process.tables import filled, ride_name, with_signals
from axlebox.signals import axlebox_of
from axlebox.vehicle import Vehicle, load_vehicle, vehicle_from_dict

__all__ = ["recorded_vehicle", "vehicle_of", "with_measured_forces"]


def recorded_vehicle(table: RideTable) -> Vehicle | None:
    """The vehicle parameters a ride carries in its ``axlebox.vehicle`` MCAP metadata
    (``json`` — what the simulator writes — or ``toml`` key); None when it carries none.

    Raises
    ------
    ConfigError
        The recorded parameters are unreadable or not a valid vehicle.
    """
    where = f"ride {ride_name(table)} metadata"
    config = table.meta.get("vehicle_config") or {}
    try:
        if isinstance(config, Mapping) and config.get("json"):
            return vehicle_from_dict(json.loads(str(config["json"])), source=where)
        if table.meta.get("vehicle_toml"):
            return vehicle_from_dict(tomllib.loads(str(table.meta["vehicle_toml"])), source=where)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"{where}: unreadable vehicle parameters ({err})") from err
    return None


def vehicle_of(table: RideTable) -> Vehicle:
    """The vehicle a ride was recorded on (:func:`recorded_vehicle`), else the built-in wagon
    (with a warning)."""
    vehicle = recorded_vehicle(table)
    if vehicle is not None:
        return vehicle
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
    """Add ``ws1_{left,right}.force.{z,y}`` computed from the axle strain.

    Strain comes as the rotating bridge pairs ``ws1_<side>.strain.{a1,b1,a2,b2}`` or as the
    signed section strains ``ws1_<side>.bend.{1,2}`` (:mod:`axlebox.process.forces`). Sides
    without strain signals or without the axle-box vertical acceleration are skipped; a side
    whose strain signals are not one complete set is a :class:`DataError`; a table that
    already has the force signals keeps them.
    """
    if vehicle is None:
        if not any(
            n.startswith("ws1_") and (".strain." in n or ".bend." in n) for n in table.signals
        ):
            return table
        vehicle = vehicle_of(table)
    extra = {}
    for side in ("left", "right"):
        box = axlebox_of(f"ws1_{side}")
        form = strain_channels(table.signals, side, where=f"ride {ride_name(table)}")
        if form is None or f"{box}.acc.z" not in table.signals:
            continue
        if f"ws1_{side}.force.z" in table.signals:
            continue
        needed = [*strain_signals(side, form), f"{box}.acc.z"]
        if not all(np.any(table.valid[n]) for n in needed):
            warnings.warn(
                f"ride {ride_name(table)}: a ws1_{side} strain channel or axle-box "
                f"accelerometer has no valid sample; no measured ws1_{side} forces",
                AxleboxWarning,
                stacklevel=2,
            )
            continue
        arrays = [filled(table, n) for n in needed]
        ok = np.logical_and.reduce([a[1] for a in arrays])
        s = [a[0] for a in arrays]
        f = forces_from_strain(
            s[:-1],
            s[-1],
            form=form,
            vehicle=vehicle,
            side=side,
            lowpass_hz=lowpass_hz,
            fs=table.rate_hz,
        )
        extra[f"ws1_{side}.force.z"] = (f.vertical, ok, "N")
        extra[f"ws1_{side}.force.y"] = (f.lateral, ok, "N")
    return with_signals(table, extra) if extra else table
