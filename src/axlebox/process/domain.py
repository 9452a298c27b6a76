"""The identification domain of a model, and whether a ride lies inside it.

An inverse fitted on one wagon, load and speed band is an extrapolation anywhere else: its
numbers may look as good as ever and mean little. The model file records what it was fitted
on — the speeds (2nd to 98th percentile of the identification samples), the static wheel load
and every parameter of the vehicle (from the rides' vehicle metadata, when they carry it) and
the vibration level (RMS) of every channel — and each reconstruction says, per target, whether
the ride is inside, and why not. Identification rides of several builds or load states (an
empty and a loaded wagon) record each one (``builds``); a ride is inside when it matches any.

Limits: a ride is outside when its mean speed, or more than a fifth of its samples, lies more
than 10 % beyond the fitted speeds; when its static wheel load differs by more than 10 %; when
a vehicle parameter its metadata records differs by more than 1 % (another damper friction,
another spring); or when a channel the target uses vibrates at less than half or more than
twice (RMS) what the identification rides showed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from axlebox.errors import AxleboxError
from axlebox.ingest import RideTable
from axlebox.process.measured import recorded_vehicle
from axlebox.process.tables import filled
from axlebox.signals import SPEED
from axlebox.vehicle import Vehicle

__all__ = ["check_domain", "fitted_domain"]

SPEED_MARGIN = 1.1
LOAD_TOLERANCE = 0.1
RMS_FACTOR = 2.0
SPEED_SHARE = 0.2
PARAMETER_TOLERANCE = 0.01


def _vehicle(table: RideTable) -> Vehicle | None:
    """The ride's vehicle, when its metadata carries the parameters (quietly None otherwise)."""
    try:
        return recorded_vehicle(table)
    except (AxleboxError, ValueError, TypeError):
        return None


def _parameters(v: Vehicle) -> dict[str, float]:
    """The vehicle's numeric parameters, flat (``suspension.friction_coefficient`` …); the
    switched-off structures are 0."""
    flat = {}
    for section, values in dataclasses.asdict(v).items():
        if isinstance(values, dict):
            for key, value in values.items():
                if isinstance(value, int | float) and not isinstance(value, bool):
                    flat[f"{section}.{key}"] = float(value)
    return flat


def _rms(table: RideTable, channel: str) -> float:
    x = table.signals[channel][table.valid[channel]]
    return float(np.std(x)) if x.size > 1 else float("nan")


def fitted_domain(tables: Sequence[RideTable], channels: Sequence[str]) -> dict[str, Any]:
    """The domain of identification rides: speeds, static wheel load, RMS per channel."""
    speeds = np.concatenate(
        [np.abs(filled(t, SPEED)[0]) for t in tables if SPEED in t.signals] or [np.zeros(0)]
    )
    vehicles = [_vehicle(t) for t in tables]
    loads = [None if v is None else float(v.static_wheel_load) for v in vehicles]
    known = [q for q in loads if q is not None]
    rms: dict[str, list[float]] = {}
    for c in channels:
        values = [_rms(t, c) for t in tables if c in t.signals]
        values = [v for v in values if np.isfinite(v)]
        if values:
            rms[c] = [min(values), max(values)]
    params = [None if v is None else _parameters(v) for v in vehicles]
    builds: list[dict[str, Any]] = []
    if known and len(known) == len(loads):  # every ride names its vehicle
        for q, p in zip(known, params, strict=True):
            build = {"wheel_load_n": q, "vehicle": p}
            if build not in builds:
                builds.append(build)
    single = builds[0] if len(builds) == 1 else {"wheel_load_n": None, "vehicle": None}
    return {
        "speed_mps": None
        if speeds.size == 0
        else [float(np.percentile(speeds, 2)), float(np.percentile(speeds, 98))],
        # one build: as model files before `builds` wrote it; several: each in `builds` (a
        # mean of their loads would call every ride of each of them outside)
        **single,
        "builds": builds,
        "rms": rms,
    }


def check_domain(
    table: RideTable, domain: Mapping[str, Any], targets: Mapping[str, Sequence[str]]
) -> dict[str, dict[str, Any]]:
    """Per target (name → the channels it uses): ``{"inside": bool, "reasons": [...]}``.

    The ride's speed, load and vehicle are checked once; the vibration level per channel.
    """
    reasons: list[str] = []
    fitted = domain.get("speed_mps")
    if fitted is not None and SPEED in table.signals:
        lo, hi = fitted[0] / SPEED_MARGIN, fitted[1] * SPEED_MARGIN
        v = np.abs(filled(table, SPEED)[0])
        outside = float(np.mean((v < lo) | (v > hi)))
        mean = float(np.mean(v))
        if not lo <= mean <= hi or outside > SPEED_SHARE:
            reasons.append(
                f"speed {mean:.1f} m/s on average, {100 * outside:.0f} % of the ride outside "
                f"the fitted {fitted[0]:.1f}–{fitted[1]:.1f} m/s"
            )
    vehicle = _vehicle(table)
    if vehicle is not None:
        # the nearest build's reasons: none when the ride is of one of them
        builds = domain.get("builds") or [domain]
        found: list[list[str]] = [_vehicle_reasons(vehicle, b) for b in builds]
        nearest = min(found, key=len)
        reasons.extend(nearest)
    used = {c for channels in targets.values() for c in channels if c in table.signals}
    rms = {c: _rms(table, c) for c in used}
    out = {}
    for name, channels in targets.items():
        own = list(reasons)
        for c in channels:
            band = domain.get("rms", {}).get(c)
            value = rms.get(c, float("nan"))
            if band is None or not np.isfinite(value):
                continue
            if not band[0] / RMS_FACTOR <= value <= band[1] * RMS_FACTOR:
                own.append(f"{c} vibrates at {value:.3g} RMS, fitted {band[0]:.3g}–{band[1]:.3g}")
        out[name] = {"inside": not own, "reasons": own}
    return out


def _vehicle_reasons(vehicle: Vehicle, domain: Mapping[str, Any]) -> list[str]:
    """Another static wheel load, or other recorded vehicle parameters, than the fitted build's
    (``domain``: ``wheel_load_n`` and ``vehicle``)."""
    reasons = []
    load, fitted_load = float(vehicle.static_wheel_load), domain.get("wheel_load_n")
    if fitted_load and abs(load / fitted_load - 1) > LOAD_TOLERANCE:
        reasons.append(
            f"static wheel load {load / 1e3:.1f} kN, fitted on {fitted_load / 1e3:.1f} kN"
        )
    fitted_params, params = domain.get("vehicle"), _parameters(vehicle)
    if fitted_params:
        changed = [
            f"{k} {params.get(k, 0.0):g} (fitted {v:g})"
            for k, v in sorted(fitted_params.items())
            if abs(params.get(k, 0.0) - v) > PARAMETER_TOLERANCE * max(abs(v), 1e-12)
        ]
        changed += [
            f"{k} {v:g} (fitted 0)"
            for k, v in sorted(params.items())
            if k not in fitted_params and v
        ]
        if changed:
            more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
            reasons.append(f"another vehicle: {', '.join(changed[:3])}{more}")
    return reasons
