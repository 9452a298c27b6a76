"""A simulated fleet day: several rides of one vehicle over one route, written as MCAP files."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from axlebox.errors import InputError
from axlebox.paths import output_path, safe_name
from axlebox.sim.mcap_out import ENCODINGS, write_ride
from axlebox.sim.ride import RideSpec, SimulatedRide, simulate_ride, track_length_needed
from axlebox.sim.sensors import SensorOptions
from axlebox.sim.track import TRACK_CLASSES, route_id_of, synthesise_track
from axlebox.vehicle import Vehicle, load_vehicle

__all__ = ["fleet_rides", "fleet_specs", "simulate_fleet"]

DAY0_NS = 1_767_258_000_000_000_000  # 2026-01-01T09:00:00Z


def _digest(values: dict[str, Any]) -> str:
    """Six hex digits of the SHA-256 of ``values`` as canonical JSON (the ride ids' tag)."""
    text = json.dumps(values, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:6]


def fleet_specs(
    *,
    rides: int,
    seed: int,
    duration_s: float,
    speed_kmh: tuple[float, float],
    speed_variation: float = 0.0,
    vehicle_id: str = "fals-01",
    route_id: str | None = None,
    first_index: int = 0,
    track_offset_m: float = 0.0,
    tag: str | None = None,
) -> list[RideSpec]:
    """Ride specifications: speeds spread evenly over the range, in a seeded random order.

    All rides run over the same route (one track, seeded by ``seed``) from seeded start
    positions within 200 m after ``track_offset_m``, so they overlap like repeated passes.
    Ride ids are ``<vehicle_id>-<tag>-r<first_index + k>``: ``tag`` None is six hex digits of
    a hash of these arguments, so another seed, speed range, stretch or route gives other ids
    (:func:`fleet_rides` passes one that also covers the vehicle, the sensors and the track).
    ``route_id`` None: named after the track (:func:`axlebox.sim.track.route_id_of`). The
    noise of ride ``k`` is drawn from ``seed`` and its place in the fleet, not from its id.
    """
    if rides < 1:
        raise InputError(f"rides must be at least 1, got {rides}")
    lo, hi = speed_kmh
    if not 5 <= lo <= hi <= 300:
        raise InputError(f"speed range must satisfy 5 <= low <= high <= 300 km/h, got {lo}..{hi}")
    if not 0 <= track_offset_m <= 1e6:
        raise InputError(f"track_offset_m must be within 0..1e6 m, got {track_offset_m}")
    if tag is None:
        tag = _digest(
            {
                "rides": rides,
                "seed": seed,
                "duration_s": float(duration_s),
                "speed_kmh": [float(lo), float(hi)],
                "speed_variation": float(speed_variation),
                "route_id": route_id,
                "track_offset_m": float(track_offset_m),
            }
        )
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xF1EE7]))
    speeds = np.linspace(lo, hi, rides)[rng.permutation(rides)] / 3.6
    starts = rng.uniform(0.0, 200.0, size=rides)
    return [
        RideSpec(
            ride_id=f"{vehicle_id}-{tag}-r{first_index + k:03d}",
            vehicle_id=vehicle_id,
            route_id=route_id,
            start_time_ns=DAY0_NS + (first_index + k) * 3_600_000_000_000,
            duration_s=duration_s,
            speed_mps=float(speeds[k]),
            speed_variation=speed_variation,
            track_start_m=float(starts[k] + track_offset_m),
            seed=seed,
            noise_key=f"{vehicle_id}-r{first_index + k:03d}",
        )
        for k in range(rides)
    ]


def simulate_fleet(
    out_dir: Path | str,
    *,
    vehicle: Vehicle | None = None,
    rides: int = 8,
    seed: int = 0,
    duration_s: float = 20.0,
    speed_kmh: tuple[float, float] = (30.0, 100.0),
    speed_variation: float = 0.0,
    encoding: str = "ros2",
    track_class: str = "ore-high",
    sensors: SensorOptions | None = None,
    vehicle_id: str = "fals-01",
    route_id: str | None = None,
    first_index: int = 0,
    track_seed: int | None = None,
    track_offset_m: float = 0.0,
    route_length_m: float | None = None,
) -> Iterator[Path]:
    """Simulate rides (:func:`fleet_rides`, whose parameters these are) and write
    ``<out_dir>/<ride_id>.mcap`` in ``encoding``; yields each path.

    The file name is the ride id made safe by :func:`axlebox.paths.safe_name` (a vehicle id
    like ``../x`` cannot climb out of ``out_dir``); the MCAP metadata keeps the ids as given.
    The same arguments give byte-identical files.
    """
    if encoding not in ENCODINGS:
        raise InputError(f"encoding must be one of {', '.join(ENCODINGS)}, got {encoding!r}")
    out = Path(out_dir)
    for ride in fleet_rides(
        vehicle=vehicle,
        rides=rides,
        seed=seed,
        duration_s=duration_s,
        speed_kmh=speed_kmh,
        speed_variation=speed_variation,
        track_class=track_class,
        sensors=sensors,
        vehicle_id=vehicle_id,
        route_id=route_id,
        first_index=first_index,
        track_seed=track_seed,
        track_offset_m=track_offset_m,
        route_length_m=route_length_m,
    ):
        name = f"{safe_name(ride.spec.ride_id, what='ride id')}.mcap"
        yield write_ride(ride, output_path(out, name), encoding=encoding)


def fleet_rides(
    *,
    vehicle: Vehicle | None = None,
    rides: int = 8,
    seed: int = 0,
    duration_s: float = 20.0,
    speed_kmh: tuple[float, float] = (30.0, 100.0),
    speed_variation: float = 0.0,
    track_class: str = "ore-high",
    sensors: SensorOptions | None = None,
    vehicle_id: str = "fals-01",
    route_id: str | None = None,
    first_index: int = 0,
    track_seed: int | None = None,
    track_offset_m: float = 0.0,
    route_length_m: float | None = None,
) -> Iterator[SimulatedRide]:
    """Simulate ``rides`` rides of one vehicle over one line, in memory; yields each ride.

    Ride ids are ``<vehicle_id>-<tag>-r<index>``, the tag six hex digits of a hash of every
    argument that shapes the rides (seed, speeds, durations, stretch, line, vehicle, sensors):
    the same call gives the same ids (and bytes), any other call other ids.

    Parameters
    ----------
    vehicle
        The wagon (default the built-in empty Fals; ``axlebox.vehicle.builtin_vehicle("y25")``
        or ``"y25-loaded"`` for the Y25-like suspension, ``Vehicle.updated`` to vary it).
    rides, duration_s, speed_variation, vehicle_id, first_index
        As in :func:`fleet_specs`.
    route_id
        The line's route id (None: ``line-<8 hex digits>`` of its geometry,
        :func:`axlebox.sim.track.route_id_of`: the same for every stretch of one line, another
        for another line). A route id given here is a promise that it names this line only.
    seed
        Seeds the speeds' order, start positions, noise and (unless ``track_seed``) the track.
    speed_kmh
        Speeds spread evenly over this range (5..300 km/h).
    track_class
        Track quality (:data:`axlebox.sim.TRACK_CLASSES` or ``smooth``).
    sensors
        Sampling, calibration errors, noise, drops (:class:`SensorOptions`).
    track_seed
        Seed of the line's geometry (None: ``seed``); another value is another line.
    track_offset_m
        Rides start within 200 m after this position: another stretch of the same line when
        ``route_length_m`` is fixed.
    route_length_m
        Length of the synthesised line (None: just what the rides need). The geometry of a
        line depends on its seed, class and length, so calls that should run over the same
        line (different stretches of it) must give the same length.
    """
    if track_class not in TRACK_CLASSES and track_class != "smooth":
        raise InputError(
            f"unknown track class {track_class!r}; expected one of "
            f"{', '.join([*TRACK_CLASSES, 'smooth'])}"
        )
    vehicle = vehicle or load_vehicle()
    sensors = sensors or SensorOptions()
    args: dict[str, Any] = {
        "rides": rides,
        "seed": seed,
        "duration_s": duration_s,
        "speed_kmh": speed_kmh,
        "speed_variation": speed_variation,
        "vehicle_id": vehicle_id,
        "first_index": first_index,
        "track_offset_m": track_offset_m,
    }
    specs = fleet_specs(**args, route_id=route_id)
    length = max(track_length_needed(s, vehicle) for s in specs)
    if route_length_m is not None:
        if route_length_m < length:
            raise InputError(
                f"route_length_m is {route_length_m:.0f} m, the rides need {length:.0f} m"
            )
        length = route_length_m
    track = synthesise_track(
        length, track_class=track_class, seed=seed if track_seed is None else track_seed
    )
    line = route_id_of(track)
    tag = _digest(
        {
            "rides": rides,
            "seed": seed,
            "duration_s": float(duration_s),
            "speed_kmh": [float(v) for v in speed_kmh],
            "speed_variation": float(speed_variation),
            "track_offset_m": float(track_offset_m),
            "route_id": route_id,
            "line": line,
            "vehicle": vehicle.to_dict(),
            "sensors": dataclasses.asdict(sensors),
        }
    )
    for spec in fleet_specs(**args, route_id=line if route_id is None else route_id, tag=tag):
        yield simulate_ride(spec, vehicle, track=track, sensors=sensors)
