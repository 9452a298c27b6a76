"""Like-for-like references: true irregularities in the band a ride makes observable.

A reconstructed irregularity holds only the wavelengths the accelerations carry
(``meta["reconstruction"]["observable"]``, e.g. 0.21–41.7 m at 12.5 m/s); the simulator's
true profile holds every wavelength, mostly long ones. Drawn side by side they look
unrelated. :func:`with_observable_truth` adds the true profile band-passed (zero phase) to
that band, as ``truth_band.<place>.irr.<axis>``, next to the reconstruction.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from axlebox.errors import AxleboxError
from axlebox.ingest import RideTable
from axlebox.process.invert import bandpass
from axlebox.process.tables import filled, with_signals
from axlebox.signals import (
    RECON_PREFIX,
    SPEED,
    STD_SUFFIX,
    is_irregularity,
    measured_name,
    recon_name,
    truth_name,
)

__all__ = ["BAND_PREFIX", "observable_hz", "with_observable_truth", "with_uncertainty_band"]

#: Prefix of the band-passed true signals.
BAND_PREFIX = "truth_band."


def observable_hz(table: RideTable) -> tuple[float, float] | None:
    """The ride's observable band in Hz, ``(v/λ_max, v/λ_min)`` at its mean speed, or None.

    ``None`` without the reconstruction's ``observable`` metadata or a valid speed.
    """
    obs = table.reconstruction.get("observable")
    if not isinstance(obs, Mapping) or SPEED not in table.signals:
        return None
    try:
        lam_min, lam_max = float(obs["lambda_min_m"]), float(obs["lambda_max_m"])
    except (KeyError, TypeError, ValueError):
        return None
    speed = table.signals[SPEED][table.valid[SPEED]]
    if speed.size == 0 or not (lam_max > lam_min > 0):
        return None
    v = float(np.mean(speed))
    if not v > 0:
        return None
    return v / lam_max, min(v / lam_min, 0.999 * table.rate_hz / 2.0)


def with_observable_truth(table: RideTable) -> RideTable:
    """The table with ``truth_band.*`` for every true irregularity that has a reconstruction.

    Returns the table itself when there is nothing to add (no observable band, no pairs).
    """
    band = observable_hz(table)
    if band is None:
        return table
    extra: dict[str, tuple[Any, Any, str]] = {}
    for name in table.signals:
        if name != truth_name(name) or not is_irregularity(name):
            continue
        base = measured_name(name)
        if recon_name(base) not in table.signals:
            continue
        try:
            x, ok = filled(table, name)
            y = bandpass(x, fs=table.rate_hz, band=band)
        except AxleboxError:
            continue
        extra[BAND_PREFIX + base] = (y, ok, table.units.get(name, "m"))
    if not extra:
        return table
    return with_signals(table, extra)


def with_uncertainty_band(table: RideTable) -> RideTable:
    """The table with every ``recon.<signal>.std`` drawn as its ±1.96 σ band: the columns
    ``recon_low.<signal>`` and ``recon_high.<signal>`` in its place (95 % of the true values lie
    inside, by the fit's calibration on held-out rides)."""
    stds = [n for n in table.signals if n.startswith(RECON_PREFIX) and n.endswith(STD_SUFFIX)]
    if not stds:
        return table
    extra: dict[str, tuple[Any, Any, str]] = {}
    for name in stds:
        base = name[len(RECON_PREFIX) : -len(STD_SUFFIX)]
        rec = RECON_PREFIX + base
        if rec not in table.signals:
            continue
        ok = table.valid[rec] & table.valid[name]
        half = 1.96 * table.signals[name]
        unit = table.units.get(rec, "")
        extra[f"recon_low.{base}"] = (table.signals[rec] - half, ok, unit)
        extra[f"recon_high.{base}"] = (table.signals[rec] + half, ok, unit)
    kept = [n for n in table.signals if n not in stds]
    plain = dataclasses.replace(
        table,
        signals=MappingProxyType({n: table.signals[n] for n in kept}),
        valid=MappingProxyType({n: table.valid[n] for n in kept}),
        units=MappingProxyType({n: table.units[n] for n in kept}),
    )
    return with_signals(plain, extra)
