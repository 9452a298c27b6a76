"""Reconstruct forces and irregularities of rides from their accelerations, and score them.

A reconstruction table is the ride table plus one ``recon.<target>`` column per target of the
model file (same unit as the target), valid where every channel the target needs was valid,
and metadata ``reconstruction`` (model file hash, methods, the wavelength band the ride's speed
makes observable).

Scores follow the paper (Tables 2 and 3): Pearson correlation between the reference — the
simulator's ``truth.<signal>`` when the ride has it, else the measured signal — and the
reconstruction, both scaled to zero mean and unit variance. Forces are compared over the whole
band; irregularities are resampled to distance and compared inside EN 13848 D1 (3–25 m), since
long waves carry most of a profile's variance and almost no acceleration.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxWarning, DataError, InputError
from axlebox.ingest import RideTable
from axlebox.process.domain import check_domain
from axlebox.process.invert import EN13848_BANDS, bandpass, fit_percent, observable_band, pearson
from axlebox.process.measured import with_measured_forces
from axlebox.process.miso import share_products
from axlebox.process.modelfile import ModelFile
from axlebox.process.tables import (
    RideCache,
    bridged,
    ride_name,
    ride_speed,
    usable,
    with_signals,
    within_reach,
)
from axlebox.process.targets import Target
from axlebox.signals import (
    RECON_PREFIX,
    SPEED,
    STD_SUFFIX,
    is_irregularity,
    measured_name,
    recon_name,
    std_name,
    truth_name,
)
from axlebox.vehicle import Vehicle

__all__ = [
    "TargetScore",
    "choose_model",
    "reconstruct_ride",
    "reconstruct_targets",
    "results_table",
    "score_ride",
]


FloatArray = NDArray[np.float64]


#: Own rows of a window when a long ride is reconstructed in windows (about 15 min at 150 Hz):
#: the features of one window are held at a time, not those of the ride
WINDOW_ROWS = 1 << 17


def reconstruct_targets(
    table: RideTable, targets: Sequence[Target], *, window_rows: int = WINDOW_ROWS
) -> RideTable:
    """The ride table with one ``recon.<target>`` column per target (and ``….std`` where the
    target knows its uncertainty), valid where every channel it needs was valid in reach, and
    metadata ``reconstruction`` (methods, structures, the observable wavelength band).

    The numerical core of :func:`reconstruct_ride`, without the model file's bookkeeping
    (cross-validation reconstructs held-out rides with fold models through it). A ride longer
    than ``window_rows`` and the context its inverses need is reconstructed in windows
    (:func:`_reconstructions`): the same numbers, a window's features in memory at a time.
    """
    extra = {}
    cache = RideCache(table)  # the targets share their bridged channels and features
    live = []
    for target in targets:
        needs = target.needs
        missing = [n for n in needs if n not in table.signals]
        if missing:
            raise InputError(
                f"ride {ride_name(table)} lacks {', '.join(missing)} "
                f"needed to reconstruct {target.name}"
            )
        dead = [n for n in needs if not np.any(table.valid[n])]
        if dead:  # a sensor that never worked on this ride: the reconstruction is null
            unit = _unit(table, target.name)
            warnings.warn(
                f"ride {ride_name(table)}: {', '.join(dead)} has no valid sample; "
                f"{recon_name(target.name)} is null",
                AxleboxWarning,
                stacklevel=3,
            )
            columns = [recon_name(target.name)] + [std_name(target.name)] * bool(target.uncertainty)
            for column in columns:
                extra[column] = (np.full(len(table), np.nan), np.zeros(len(table), bool), unit)
            continue
        live.append(target)
    reconstructed = _reconstructions(cache, live, window_rows)
    for target in live:
        unit = _unit(table, target.name)
        ok = within_reach(
            np.logical_and.reduce([cache.usable(n) for n in target.needs]), target.reach
        )
        values = reconstructed[target.name]
        bad = ok & ~np.isfinite(values)
        if bad.any():  # never a NaN marked valid: an analyst would trust it
            raise DataError(
                f"ride {ride_name(table)}: the model's {target.name} reconstruction is not "
                f"finite at {int(bad.sum())} valid samples (an unstable inverse?)"
            )
        extra[recon_name(target.name)] = (values, ok, unit)
        std = target.std(table, cache, valid=ok)
        if std is not None:  # the ±σ band of the reconstruction, from cross-validation
            extra[std_name(target.name)] = (std, ok, unit)
    speed = float(np.nanmean(ride_speed(table))) if SPEED in table.signals else None
    # the wavelengths the irregularities' corner lets through (forces may be fitted lower)
    corners = [c for t in targets if (c := t.highpass_hz) and is_irregularity(t.name)]
    corners = corners or [c for t in targets if (c := t.highpass_hz)]
    hp = max(corners) if corners else None
    band = observable_band(speed, table.rate_hz, highpass_hz=hp) if speed and hp else None
    meta = {
        "reconstruction": {
            "targets": {t.name: t.method for t in targets},
            "structures": {t.name: t.describe() for t in targets},
            "observable": None
            if band is None
            else {
                "lambda_min_m": band.lambda_min,
                "lambda_max_m": band.lambda_max,
                "coverage": band.coverage,
                "text": band.describe(),
            },
        }
    }
    return with_signals(table, extra, meta=meta, owned=True)  # every array made here


def _unit(table: RideTable, name: str) -> str:
    """The unit of a reconstruction: its input's, else m for an irregularity, N for a force."""
    return table.units.get(name, "m" if is_irregularity(name) else "N")


def _reconstructions(
    cache: RideCache, targets: Sequence[Target], window_rows: int
) -> dict[str, FloatArray]:
    """Each target's reconstruction over the cached ride, by name.

    Where the ride is longer than ``window_rows`` and the widest context its inverses need
    (:meth:`~axlebox.process.targets.Reconstructor.margin`), those that run on windows go
    window by window, every target of a window sharing its features; the others, and every
    target of a shorter ride, over the whole ride. Multi-channel inverses of one feature spec
    (the members of several targets' blends) go through their features in one pass
    (:func:`~axlebox.process.miso.share_products`).
    """
    table = cache.table
    margins = {t.name: t.inverse.margin(table.rate_hz) for t in targets}
    windowed = [t for t in targets if margins[t.name] is not None]
    margin = max((m for m in margins.values() if m is not None), default=0)
    if len(table) <= window_rows + 2 * margin:
        windowed = []
    whole = {t.name for t in targets} - {t.name for t in windowed}
    share_products(cache, [t.inverse for t in targets if t.name in whole])
    out = {t.name: t.reconstruct(table, cache) for t in targets if t.name in whole}
    if windowed:
        parts = {t.name: np.empty(len(table)) for t in windowed}
        for w in cache.windows(window_rows, margin):
            share_products(w, [t.inverse for t in windowed])
            rows = slice(w.rows.start + w.own.start, w.rows.start + w.own.stop)
            for t in windowed:
                parts[t.name][rows] = t.reconstruct(w.table, w)[w.own]
        out |= parts
    return out


def reconstruct_ride(
    table: RideTable, model: ModelFile, *, vehicle: Vehicle | None = None
) -> RideTable:
    """The per-ride chain after ingest, the one every verb, the batch and the demo run.

    Measured contact forces are derived from the axle strain bridges where the ride has them
    (:func:`~axlebox.process.measured.with_measured_forces`, with ``vehicle``'s geometry,
    default the vehicle the ride names); then every target of the model is reconstructed
    (:func:`reconstruct_targets`), the ride checked against the model's identification domain
    (a warning when outside) and the metadata ``reconstruction`` added (model hash, methods,
    structures, domain, the wavelength band the ride's speed makes observable).

    Parameters
    ----------
    table
        The ride (from :func:`~axlebox.ingest.load_ride`), at the model's rate.
    model
        From :func:`~axlebox.process.fit.fit_targets` or
        :func:`~axlebox.process.modelfile.load_model`.
    vehicle
        The vehicle whose axle geometry turns strain into forces (default: the one the ride
        names in its metadata).

    Returns
    -------
    RideTable
        The ride with ``recon.<input>`` (and ``recon.<input>.std``) columns and the
        ``reconstruction`` metadata; the input table is not changed.

    Raises
    ------
    InputError
        The ride's rate differs from the model's, or it lacks a channel a target needs.
    DataError
        A reconstruction is not finite where it would be marked valid.
    """
    if abs(table.rate_hz - model.rate_hz) > 1e-9:
        raise InputError(f"ride is sampled at {table.rate_hz} Hz, the model at {model.rate_hz} Hz")
    table = reconstruct_targets(with_measured_forces(table, vehicle), model.targets)
    domain = (
        check_domain(table, model.domain, {t.name: t.needs for t in model.targets})
        if model.domain
        else {}
    )
    outside = {name: d["reasons"] for name, d in domain.items() if not d["inside"]}
    if outside:
        first = next(iter(outside.values()))[0]
        warnings.warn(
            f"ride {ride_name(table)} lies outside the model's identification domain for "
            f"{', '.join(outside)} ({first}); its reconstruction is an extrapolation",
            AxleboxWarning,
            stacklevel=2,
        )
    rec = table.reconstruction
    meta = {
        "reconstruction": {
            "model_sha256": model.sha256,
            "targets": rec["targets"],
            "structures": rec["structures"],
            "domain": domain,
            "observable": rec["observable"],
        }
    }
    return with_signals(table, {}, meta=meta)


def choose_model(table: RideTable, models: Sequence[ModelFile]) -> ModelFile:
    """The first of ``models`` whose identification domain holds the ride for every target
    (:func:`~axlebox.process.domain.check_domain`: speeds, build and load, vibration levels);
    else the first, whose reconstruction then says it is outside.

    One model per build or load state (an empty and a loaded wagon, fitted each on its own
    rides) and every ride reconstructed by the one it was identified for: a model holds on its
    own build, not on another's (``bench/bench_force_share.py``).
    """
    if not models:
        raise InputError("choose_model needs at least one model")
    for model in models:
        if not model.domain:
            continue  # a model file without a domain says nothing about the ride
        targets = {t.name: t.needs for t in model.targets}
        if all(d["inside"] for d in check_domain(table, model.domain, targets).values()):
            return model
    return models[0]


@dataclass(frozen=True)
class TargetScore:
    """One target on one ride."""

    ride: str
    target: str
    reference: str
    pearson: float
    fit: float
    band: str
    n: int


def _to_distance(x: FloatArray, distance: FloatArray, dx: float) -> FloatArray:
    grid = np.arange(distance[0], distance[-1], dx)
    return np.interp(grid, distance, x)


def score_ride(
    table: RideTable, *, irregularity_band_m: tuple[float, float] = EN13848_BANDS["D1"]
) -> list[TargetScore]:
    """Scores of every ``recon.*`` column of a reconstruction table against its reference."""
    out = []
    ride = ride_name(table)
    for name in table.names:
        if not name.startswith(RECON_PREFIX) or name.endswith(STD_SUFFIX):
            continue
        target = name[len(RECON_PREFIX) :]
        truth = truth_name(target)
        reference = truth if truth in table.signals else target
        if reference not in table.signals:
            continue
        if not (np.any(table.valid[name]) and np.any(table.valid[reference])):
            continue  # nothing to compare
        u, ok_u = usable(table, reference)  # bridged only where a filter needs it
        r, ok_r = usable(table, name)
        ok = ok_u & ok_r
        if not ok.any():
            continue
        if is_irregularity(target):
            (u, _), (r, _) = bridged(u, ok_u), bridged(r, ok_r)
            dist = table.distance
            coverage = (table.reconstruction.get("observable") or {}).get("coverage", {})
            if not np.isfinite(dist).all() or coverage.get("D1", 0.0) < 0.95:
                continue  # no distance, or D1 not observable at this speed: no number
            lo, hi = irregularity_band_m
            dx = lo / 8
            ud = _to_distance(u, dist, dx)
            rd = _to_distance(r, dist, dx)
            trim = int(hi / dx)
            if ud.size < 4 * trim:  # shorter than two longest waves each side: no number
                continue
            band = (1.0 / hi, 1.0 / lo)
            ud, rd = bandpass(ud, fs=1 / dx, band=band), bandpass(rd, fs=1 / dx, band=band)
            ud, rd = ud[trim:-trim], rd[trim:-trim]
            out.append(
                TargetScore(
                    ride,
                    target,
                    reference,
                    pearson(ud, rd),
                    fit_percent(ud, rd),
                    f"{lo:g}-{hi:g} m",
                    ud.size,
                )
            )
            continue
        out.append(
            TargetScore(
                ride,
                target,
                reference,
                pearson(u[ok], r[ok]),
                fit_percent(u[ok] - u[ok].mean(), r[ok] - r[ok].mean()),
                "full",
                int(ok.sum()),
            )
        )
    return out


def _row_col(target: str) -> tuple[str, str] | None:
    parts = measured_name(target).split(".")
    side = "left" if parts[0].endswith("left") else "right" if parts[0].endswith("right") else None
    axis = {"z": "Vertical", "y": "Lateral"}.get(parts[-1])
    if side is None or axis is None:
        return None
    kind = "irregularity" if is_irregularity(target) else "force"
    return f"{axis} {kind}", side


def results_table(scores: list[TargetScore], *, title: str) -> str:
    """Mean Pearson per target over rides, shaped like the paper's Tables 2 and 3."""
    cells: dict[tuple[str, str], list[float]] = {}
    bands: dict[str, str] = {}
    for s in scores:
        rc = _row_col(s.target)
        if rc is None:
            continue
        cells.setdefault(rc, []).append(s.pearson)
        bands[rc[0]] = s.band
    rows = sorted({r for r, _ in cells}, key=lambda r: (not r.startswith("Lateral"), r))
    lines = [title, f"{'':26s} {'right side':>11s} {'left side':>11s}  band"]
    for r in rows:
        vals = []
        for side in ("right", "left"):
            v = cells.get((r, side))
            vals.append(f"{100 * np.mean(v):10.1f}%" if v else f"{'-':>11s}")
        lines.append(f"{r:26s} {vals[0]} {vals[1]}  {bands[r]}")
    return "\n".join(lines)
