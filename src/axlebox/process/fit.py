"""Identify, select and invert: from identification rides to a fitted model file.

Rides are kept whole. By default every candidate of every method is cross-validated by whole
rides (leave-one-ride-out, or k folds of rides when there are many), scored the way ``axlebox
reconstruct`` scores (Pearson of the **reconstructed input** against the truth where a ride
has one, irregularities in EN 13848 D1), the best kept per target and refitted on every ride;
``validation`` fixes a split instead. The methods are the registry's
(:data:`axlebox.process.methods.METHODS`):

``miso``
    :class:`~axlebox.process.miso.MisoInverse` over every accelerometer and the gyro, with
    integrated (velocity, displacement) and speed-scaled features; lags and ridge selected.
``fir``
    the naive two-sided FIR least-squares inverse over the same channels (accelerations only,
    long lags) — the floor.
``narx``
    the ``miso`` features plus physics-informed nonlinear regressors per axle box (relative
    axle-box–car-body motion from the frame IMU and the vehicle's lever arms, friction-damper
    ``tanh`` terms, second-stage spring hinges, load-scaled creep; see
    :mod:`axlebox.process.miso`), linear in the parameters: the same ridge path and CV.
``siso``
    the paper: a direct polynomial model from the input to the acceleration of the input's own
    axle box (``arx``, ``oe``, ``armax``, ``bj`` … searched over orders), inverted with the
    chosen stabilisation (``reflect`` by default).
``blend``
    not a fitter: every two of the methods above, weighted 0.75/0.25 and 0.5/0.5 (the better
    by its reported score first; :mod:`axlebox.process.blend`), scored on the same held-out
    rides and kept where one beats every single method (``FitOptions.blend``).

The ±1.96 σ band is calibrated on the kept candidate's held-out errors, each held-out ride
read through re-installations of its accelerometers (``FitOptions.sensor_tolerance``,
:mod:`axlebox.process.reinstall`).

Each method lives in its own module (:mod:`.fit_multichannel`, :mod:`.fit_siso`); this one
holds the selection across methods, the held-out reports and the uncertainty calibration.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxError, InputError
from axlebox.ingest import RideTable
from axlebox.process.blend import BLEND_WEIGHTS, BlendInverse
from axlebox.process.crossval import ride_folds
from axlebox.process.domain import fitted_domain
from axlebox.process.fitbase import (
    Candidate,
    FitContext,
    Fitted,
    mean_speed,
    reference,
    scored_name,
)
from axlebox.process.methods import BLEND, METHODS
from axlebox.process.modelfile import ModelFile
from axlebox.process.options import FitOptions
from axlebox.process.reconstruct import reconstruct_targets, score_ride
from axlebox.process.reinstall import SensorTolerance, reinstalled
from axlebox.process.tables import edge_distance, filled, ride_name
from axlebox.process.targets import Target, edge_factor
from axlebox.signals import SPEED, is_irregularity, measured_name, recon_name

__all__ = ["FitOptions", "candidate_count", "default_channels", "fit_targets", "split_rides"]

FloatArray = NDArray[np.float64]


def split_rides(
    tables: Sequence[RideTable],
    *,
    validation: Sequence[str] | None = None,
) -> tuple[list[RideTable], list[RideTable]]:
    """Identification and validation rides (whole rides, never shuffled samples).

    ``validation``: ride ids to validate on; default every second ride by mean speed.
    """
    if len(tables) < 2:
        raise InputError(
            f"fitting needs at least 2 rides (identification + validation), got {len(tables)}"
        )
    if validation:
        wanted = set(validation)
        valid = [t for t in tables if ride_name(t) in wanted]
        unknown = wanted - {ride_name(t) for t in valid}
        if unknown:
            raise InputError(f"validation rides not among the inputs: {', '.join(sorted(unknown))}")
        ident = [t for t in tables if ride_name(t) not in wanted]
    else:
        by_speed = sorted(
            tables, key=lambda t: float(np.nanmean(t.signals.get(SPEED, np.zeros(1))))
        )
        ident, valid = by_speed[0::2], by_speed[1::2]
    if not ident or not valid:
        raise InputError("both identification and validation need at least one ride")
    return ident, valid


def default_channels(table: RideTable) -> tuple[str, ...]:
    """Every accelerometer axis and the gyro the ride has."""
    return tuple(
        n
        for n in table.names
        if (n.startswith("axlebox_") and ".acc." in n)
        or n.startswith(("frame.acc.", "frame.gyro."))
    )


@dataclass(frozen=True)
class _Report:
    """Held-out scores as ``axlebox reconstruct`` reports them, per fold (mean over its
    rides), and per held-out ride its mean speed, the reconstruction error and, per error
    sample, its distance in seconds to the end of its valid run (:func:`edge_distance`)."""

    folds: tuple[float, ...]
    speeds: tuple[float, ...]
    errors: tuple[FloatArray, ...]  # reconstruction − reference on the valid samples
    edges: tuple[FloatArray, ...] = ()  # seconds from the valid run's end; () not known

    @property
    def rms(self) -> tuple[float, ...]:
        return tuple(float(np.sqrt(np.mean(e**2))) for e in self.errors)

    @property
    def score(self) -> float:
        return float(np.mean(self.folds)) if self.folds else -np.inf


def _cv_report(
    fitted: Mapping[str, Fitted],
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    *,
    highpass_hz: float,
    tolerance: SensorTolerance | None = None,
) -> dict[str, _Report]:
    """Reconstruct every held-out ride with its fold's targets and score it like ``reconstruct``.

    With ``tolerance``, each held-out ride is read instead through ``tolerance.draws``
    re-installations of its sensors (:func:`~axlebox.process.reinstall.reinstalled`, seeded by
    fold, ride and draw) and its errors are those of all of them, for the band; no scores.
    """
    per_fold: dict[str, list[float]] = {n: [] for n in fitted}
    speeds: dict[str, list[float]] = {n: [] for n in fitted}
    errors: dict[str, list[FloatArray]] = {n: [] for n in fitted}
    edges: dict[str, list[FloatArray]] = {n: [] for n in fitted}
    for f, held in enumerate(folds):
        for name, fit in fitted.items():
            if fit.folds[f] is None:  # the fold's refit failed (SISO): its worst score
                per_fold[name].append(-1.0)
        targets = tuple(t for fit in fitted.values() if (t := fit.folds[f]) is not None)
        if not targets:
            continue
        scores: dict[str, list[float]] = {}
        for r in held:
            if tolerance is None:
                reads = [tables[r]]
            else:
                reads = [
                    reinstalled(tables[r], tolerance, np.random.default_rng([f, r, k]))
                    for k in range(tolerance.draws)
                ]
            err: dict[str, list[FloatArray]] = {}
            edge: dict[str, list[FloatArray]] = {}
            # the reference is the ride's, whichever sensors read it: once per target
            refs: dict[str, tuple[FloatArray, NDArray[np.bool_]]] = {}
            for read in reads:
                table = reconstruct_targets(read, targets)
                if tolerance is None:
                    try:
                        for sc in score_ride(table):
                            scores.setdefault(sc.target, []).append(sc.pearson)
                    except AxleboxError:  # e.g. a constant reference: this ride gives no score
                        pass
                for t in targets:
                    column = recon_name(t.name)
                    if not table.valid[column].any():
                        continue
                    if t.name not in refs:
                        refs[t.name] = reference(
                            tables[r], scored_name(tables[r], t.name), highpass_hz
                        )
                    ref, ok_ref = refs[t.name]
                    rec, ok_rec = filled(table, column)
                    ok = ok_ref & ok_rec
                    if ok.sum() > 1:
                        err.setdefault(t.name, []).append(rec[ok] - ref[ok])
                        # counted from the column's validity, as reconstruct_targets counts it
                        d = edge_distance(table.valid[column]) / table.rate_hz
                        edge.setdefault(t.name, []).append(d[ok])
            for name, e in err.items():
                speeds[name].append(mean_speed(tables[r]))
                errors[name].append(np.concatenate(e))
                edges[name].append(np.concatenate(edge[name]))
        for t in targets:
            got = scores.get(measured_name(t.name))
            if got:
                per_fold[t.name].append(float(np.mean(got)))
    return {
        n: _Report(tuple(per_fold[n]), tuple(speeds[n]), tuple(errors[n]), tuple(edges[n]))
        for n in fitted
    }


#: The zones towards a valid run's end where the band may widen, as multiples of the decay time
#: τ = √2 / (2π f) of the integrators' and the irregularity reference's zero-phase high-pass
#: at ``highpass_hz`` = f (0.75 s at 0.3 Hz): the start-up transients of both die out there.
EDGE_ZONES_TAU = (0.5, 1.0, 2.0, 4.0)
#: Held-out error samples a zone needs for a quantile of its own.
_ZONE_SAMPLES = 50


def _edge_zones(highpass_hz: float) -> list[float]:
    """Upper bounds in seconds of the edge zones (:data:`EDGE_ZONES_TAU`)."""
    tau = np.sqrt(2.0) / (2.0 * np.pi * highpass_hz)
    return [float(k * tau) for k in EDGE_ZONES_TAU]


def _edge_factors(ratios: FloatArray, edges: FloatArray, zones: Sequence[float]) -> FloatArray:
    """Per edge zone (and the interior last, factor 1), how much wider the band must be there:
    the zone's 95 % quantile of ``ratios`` over the interior's, never below 1 and never
    narrower towards the end than further in. A zone with too few samples borrows from the
    next one inward; with no interior, the innermost zone that has samples is the reference."""
    zone = np.searchsorted(np.asarray(zones), edges, side="right")
    q = np.full(len(zones) + 1, np.nan)
    for i in range(q.size):
        r = ratios[zone == i]
        if r.size >= _ZONE_SAMPLES:
            q[i] = np.quantile(r, 0.95)
    known = np.flatnonzero(np.isfinite(q) & (q > 0))
    if known.size == 0:
        return np.ones(q.size)
    g = np.ones(q.size)
    g[: known[-1] + 1] = q[: known[-1] + 1] / q[known[-1]]
    for i in range(known[-1] - 1, -1, -1):  # borrow inward, then widen monotonically outward
        if not np.isfinite(g[i]):
            g[i] = g[i + 1]
        g[i] = max(g[i], g[i + 1], 1.0)
    return g


def _uncertainty(report: _Report, *, highpass_hz: float | None = None) -> dict[str, Any]:
    """The standard deviation of a reconstruction as a function of speed and of the distance
    to the end of the valid run, σ(v, d) = (a + b·v)·g(d).

    ``a + b·v`` is fitted to the held-out rides' error RMS away from their ends (all of each
    ride where a ride has no such interior) against their mean speeds (constant when the speeds
    do not spread). ``g`` widens the band in the edge zones (:data:`EDGE_ZONES_TAU`, from
    ``highpass_hz``; none without it or without the errors' ``edges``): near a ride's end or a
    gap the integrators' zero-phase high-pass, and for an irregularity the high-passed
    reference, start up and the errors are several times the interior's, so a band of one
    width would be too narrow there and too wide inside — and its coverage would depend on
    how long the rides are. Last, everything is scaled so that ±1.96 σ holds 95 % of the
    held-out errors (a split-conformal calibration: the errors are neither Gaussian nor
    stationary within a ride).
    """
    v, e = np.asarray(report.speeds), np.asarray(report.rms)
    if e.size == 0 or not e.max() > 0:
        return {}
    errors = list(report.errors)
    if not np.isfinite(v).all():  # rides without speed: a constant σ
        v = np.zeros_like(e)
    zones = _edge_zones(highpass_hz) if highpass_hz and len(report.edges) == len(errors) else []
    interior = False
    if zones:
        inner = [err[d >= zones[-1]] for err, d in zip(errors, report.edges, strict=True)]
        if all(x.size >= _ZONE_SAMPLES for x in inner):
            e_fit = np.array([np.sqrt(np.mean(x**2)) for x in inner])
            if e_fit.max() > 0:
                e, interior = e_fit, True
    lo, hi = float(v.min()), float(v.max())
    if e.size >= 3 and hi - lo > 0.1 * max(hi, 1.0):
        b, a = np.polyfit(v, e, 1)
    else:
        a, b = float(np.sqrt(np.mean(e**2))), 0.0
    # σ never below a quarter of the smallest error seen, at any clamped speed
    floor = 0.25 * float(e.min())
    if a + b * lo < floor or a + b * hi < floor:
        a, b = float(np.sqrt(np.mean(e**2))), 0.0
    ratios = np.concatenate(
        [np.abs(err) / (a + b * speed) for err, speed in zip(errors, v, strict=True)]
    )
    factors = np.ones(1)
    if zones:
        edges = np.concatenate(report.edges)
        factors = _edge_factors(ratios, edges, zones)
        ratios = ratios / edge_factor(edges, zones, factors[:-1])
    scale = float(np.quantile(ratios, 0.95)) / 1.96 if ratios.size else 1.0
    if not (np.isfinite(scale) and scale > 0 and np.isfinite([a, b]).all()):
        return {}
    out: dict[str, Any] = {
        "model": "(a + b*speed) * edge_factor" if zones else "a + b*speed",
        "a": float(a * scale),
        "b": float(b * scale),
        "speed_range_mps": [lo, hi],
        "calibration": scale,
        "rides_rms": [float(x) for x in report.rms],
        "rides_speed_mps": [float(x) for x in v],
    }
    if zones:
        out["edge_s"] = zones
        out["edge_factor"] = [float(x) for x in factors[:-1]]
    if interior:
        out["rides_rms_interior"] = [float(x) for x in e]
    return out


def _band(
    best: Mapping[str, tuple[_Report, Fitted]],
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    opts: FitOptions,
    vehicles: Sequence[str],
) -> dict[str, dict[str, Any]]:
    """Per target its ``uncertainty`` entry (:func:`_uncertainty`), from the kept candidates'
    held-out errors read through re-installed sensors (``opts.sensor_tolerance``), with the
    band of the rides as recorded under ``own_installation`` for the identification rides'
    ``vehicles`` (their sensors are the fitted ones); the latter alone when the tolerance is
    off."""
    tol = opts.sensor_tolerance
    corner = {name: fit.target.highpass_hz or opts.highpass_hz for name, (_, fit) in best.items()}
    own = {name: _uncertainty(rep, highpass_hz=corner[name]) for name, (rep, _) in best.items()}
    if tol.off:
        return {
            name: u | {"sensor_tolerance": tol.to_dict()} if u else u for name, u in own.items()
        }
    fits = {name: fit for name, (_, fit) in best.items()}
    reports = _cv_report(fits, tables, folds, highpass_hz=opts.highpass_hz, tolerance=tol)
    out = {}
    for name, rep in reports.items():
        unc = _uncertainty(rep, highpass_hz=corner[name])
        if unc:
            unc["sensor_tolerance"] = tol.to_dict()
            if own[name] and vehicles:
                unc["own_installation"] = own[name] | {"vehicles": list(vehicles)}
        out[name] = unc
    return out


def _blend_target(a: Target, b: Target, weight: float) -> Target:
    """``weight·a + (1 − weight)·b`` as one target (at the lower of their high-pass corners:
    the longer transients)."""
    inverse = BlendInverse((a.method, b.method), (a.inverse, b.inverse), (weight, 1.0 - weight))
    corners = [c for c in (a.highpass_hz, b.highpass_hz) if c]
    return Target(a.name, BLEND, inverse, highpass_hz=min(corners) if corners else None)


def _blend_fit(a: Fitted, b: Fitted, weight: float) -> Fitted:
    """The blend of two methods' fits: its final target and one per fold (None where either
    member's fold failed)."""
    folds = tuple(
        None if fa is None or fb is None else _blend_target(fa, fb, weight)
        for fa, fb in zip(a.folds, b.folds, strict=True)
    )
    members = [a.target.describe(), b.target.describe()]
    return Fitted(np.nan, _blend_target(a.target, b.target, weight), folds, {"members": members})


def _blends(
    per_method: Mapping[str, Mapping[str, tuple[_Report, Fitted]]],
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    opts: FitOptions,
    log: list[Candidate],
) -> dict[str, tuple[_Report, Fitted]]:
    """Per target, the best-scoring blend of two of its methods: every pair, the better one by
    its reported score weighted :data:`~axlebox.process.blend.BLEND_WEIGHTS`; each blend
    scored on the same held-out rides with the fold models' blends, and logged."""
    tried: dict[str, list[tuple[Fitted, Fitted, float]]] = {}
    for name, found in per_method.items():
        ranked = sorted(
            (pair for pair in found.values() if np.isfinite(pair[0].score)),
            key=lambda pair: pair[0].score,
            reverse=True,
        )
        tried[name] = [
            (ranked[i][1], ranked[j][1], w)
            for i, j in itertools.combinations(range(len(ranked)), 2)
            for w in BLEND_WEIGHTS
        ]
    out: dict[str, tuple[_Report, Fitted]] = {}
    for k in range(max((len(c) for c in tried.values()), default=0)):
        fits = {name: _blend_fit(*c[k]) for name, c in tried.items() if k < len(c)}
        reports = _cv_report(fits, tables, folds, highpass_hz=opts.highpass_hz)
        for name, fit in fits.items():
            rep = reports[name]
            log.append(Candidate(name, BLEND, f"selected: {fit.target.describe()}", rep.score))
            if name not in out or rep.score > out[name][0].score:
                out[name] = (rep, fit)
    return out


def _rank(report: _Report, fit: Fitted) -> tuple[bool, float]:
    """Order of candidates across methods: the reported score where there is one, else (never
    above one that has it) the internal cross-validated score."""
    if np.isfinite(report.score):
        return True, report.score
    return False, fit.score if np.isfinite(fit.score) else -np.inf


def _corners(
    targets: Sequence[str], opts: FitOptions, method: str
) -> list[tuple[float, list[str]]]:
    """(high-pass corner, the targets ``method`` fits at it), ``opts.highpass_hz`` first:
    irregularities at ``highpass_hz``, forces at each of ``force_highpass_hz`` (at
    ``highpass_hz`` too where the method's features do not depend on the corner: once)."""
    forces = opts.force_highpass_hz if METHODS[method].filtered else (opts.highpass_hz,)
    groups: dict[float, list[str]] = {opts.highpass_hz: []}
    for name in targets:
        for corner in (opts.highpass_hz,) if is_irregularity(name) else forces:
            groups.setdefault(corner, []).append(name)
    return [(corner, names) for corner, names in groups.items() if names]


def _at(corner: float) -> str:
    """What a candidate's description or progress line adds to name its corner."""
    return f", high-pass {corner:g} Hz"


def _at_corner(ctx: FitContext, corner: float) -> FitContext:
    """``ctx`` with its options' high-pass at ``corner`` (its progress lines saying so)."""
    return dataclasses.replace(
        ctx,
        options=dataclasses.replace(ctx.options, highpass_hz=corner),
        tick=lambda what: ctx.tick(what + _at(corner)),
    )


def _count(method: str, options: FitOptions, corners: list[tuple[float, list[str]]]) -> int:
    """The candidates ``method`` scores over its ``corners`` (:func:`_corners`)."""
    return sum(METHODS[method].candidates(method, options, len(names)) for _, names in corners)


def candidate_count(options: FitOptions, targets: Sequence[str]) -> int:
    """How many candidates :func:`fit_targets` scores for ``targets`` (each method's
    ``candidates`` in :data:`~axlebox.process.methods.METHODS` per high-pass corner: per
    multi-channel method one per feature set, the corner's targets at once; per SISO target
    one per structure searched)."""
    return sum(_count(m, options, _corners(targets, options, m)) for m in options.methods)


def _ticker(progress: Callable[[int, int, str], None] | None, total: int) -> Callable[[str], None]:
    """``tick(what)``: one more candidate scored, reported to ``progress``."""
    done = 0

    def tick(what: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, what)

    return tick


def fit_targets(
    tables: Sequence[RideTable],
    targets: Sequence[str],
    *,
    channels: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    validation: Sequence[str] | None = None,
    options: FitOptions | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> ModelFile:
    """Fit a reconstruction of every target signal; select by cross-validated Pearson.

    Selection is by whole rides: leave-one-ride-out (or ``options.folds`` folds of rides),
    every candidate of every method scored on rides it was not trained on; across methods by
    the score ``axlebox reconstruct`` reports (raw reference, irregularities in EN 13848 D1).
    The final model of each target is refitted on every ride. With ``validation`` the split
    is fixed instead: trained on the other rides, scored on those.

    Parameters
    ----------
    tables
        Ride tables with the target signals (measured or true) and the accelerations.
    targets
        Input signals to reconstruct, e.g. ``ws1_left.force.z`` or ``truth.ws1_left.irr.z``.
    channels
        Acceleration/gyro channels of the multi-channel methods (default: all of them).
    outputs
        Output signal of the SISO method per target (default: the target's own axle box).
    validation
        Ride ids to validate on (a fixed split instead of cross-validation).
    options
        The search space (:class:`FitOptions`; default: ``miso``, ``fir`` and ``narx`` over
        their default lags, feature sets and ridge path).
    progress
        ``progress(done, total, what)``, called after each candidate of the search is scored
        (``what`` names it); ``total`` is the number of candidates the options make
        (:func:`candidate_count`).

    Returns
    -------
    ModelFile
        One fitted target per input, with its cross-validated scores, uncertainty and the
        identification domain; every candidate tried with its score. Not yet saved
        (:func:`~axlebox.process.modelfile.save_model`).

    Raises
    ------
    InputError
        Fewer than two rides, rides at different rates, an unknown validation ride, a target
        named twice, a SISO target without an axle box, or options out of range.
    """
    opts = options or FitOptions()
    if not targets:
        raise InputError("name at least one input signal to reconstruct")
    columns = [measured_name(t) for t in targets]
    clash = sorted({c for c in columns if columns.count(c) > 1})
    if clash:
        raise InputError(
            f"targets would share the reconstruction column recon.{clash[0]}: give "
            f"either the measured or the true signal, not both"
        )
    ident, valid = split_rides(tables, validation=validation)
    rates = {t.rate_hz for t in tables}
    if len(rates) != 1:
        raise InputError(f"rides must share one sample rate, got {sorted(rates)}")
    top = max(opts.highpass_hz, *opts.force_highpass_hz)
    if not top < 0.5 * tables[0].rate_hz:
        raise InputError(
            f"high-pass corner {top:g} Hz is not below the rides' Nyquist frequency "
            f"({0.5 * tables[0].rate_hz:g} Hz)"
        )
    if validation:
        names = {ride_name(t) for t in valid}
        folds: tuple[tuple[int, ...], ...] = (
            tuple(i for i, t in enumerate(tables) if ride_name(t) in names),
        )
        scheme = "fixed split"
    else:
        speeds = [np.nan_to_num(mean_speed(t)) for t in tables]
        folds = ride_folds(speeds, max_folds=opts.folds)
        scheme = (
            "leave-one-ride-out"
            if all(len(f) == 1 for f in folds)
            else f"{len(folds)}-fold by ride"
        )
    refit = not validation
    chans = tuple(channels) if channels else default_channels(ident[0])
    if outputs is not None and len(outputs) != len(targets):
        raise InputError(f"{len(outputs)} outputs for {len(targets)} targets")
    ctx = FitContext(
        tables,
        folds,
        refit,
        chans,
        {} if outputs is None else dict(zip(targets, outputs, strict=True)),
        ident,
        valid,
        opts,
        _ticker(progress, candidate_count(opts, targets)),
    )
    log: list[Candidate] = []
    best: dict[str, tuple[_Report, Fitted]] = {}
    per_method: dict[str, dict[str, tuple[_Report, Fitted]]] = {name: {} for name in targets}
    for method in opts.methods:
        entry = METHODS[method]
        corners = _corners(targets, opts, method)
        lacks = entry.lacks(chans, opts) if entry.lacks else []
        if lacks and len(opts.methods) > 1:
            # a default method: left out where the channels cannot carry it
            for name in targets:
                log.append(Candidate(name, method, f"skipped: no {', '.join(lacks)}", np.nan))
            for _ in range(_count(method, opts, corners)):
                ctx.tick(f"{method} skipped")
            continue
        for corner, group in corners:
            if corner == opts.highpass_hz:
                found = entry.fit(group, method, ctx, log)
            else:  # its candidates logged with their corner
                tried: list[Candidate] = []
                found = entry.fit(group, method, _at_corner(ctx, corner), tried)
                log += [
                    dataclasses.replace(c, description=c.description + _at(corner)) for c in tried
                ]
            reports = _cv_report(found, tables, folds, highpass_hz=corner)
            for name, fit in found.items():
                rep = reports[name]
                what = f"selected: {fit.target.describe()}{_at(corner)} (as reported)"
                log.append(Candidate(name, method, what, rep.score))
                # per method its best corner (the blends pair methods), then the best overall
                mine = per_method[name].get(method)
                if mine is None or _rank(rep, fit) > _rank(*mine):
                    per_method[name][method] = (rep, fit)
                if name not in best or _rank(rep, fit) > _rank(*best[name]):
                    best[name] = (rep, fit)
    if opts.blend:
        for name, (rep, fit) in _blends(per_method, tables, folds, opts, log).items():
            if _rank(rep, fit) > _rank(*best[name]):
                best[name] = (rep, fit)
    trained = ident if validation else tables
    vehicles = {v for t in trained if (v := t.vehicle) is not None}
    uncertainty = _band(best, tables, folds, opts, sorted(vehicles))
    fitted = []
    for name in targets:
        rep, fit = best[name]
        fitted.append(
            dataclasses.replace(
                fit.target,
                validation={
                    **fit.target.validation,
                    **fit.info,
                    "pearson": rep.score,
                    "pearson_folds": list(rep.folds),
                    "pearson_std": float(np.std(rep.folds)) if rep.folds else None,
                    "scheme": scheme,
                    "folds": [[ride_name(tables[i]) for i in f] for f in folds],
                    "refit_on_all_rides": refit,
                    "rides": [ride_name(t) for t in (valid if validation else tables)],
                },
                uncertainty=uncertainty[name],
            )
        )
    return ModelFile(
        tuple(fitted),
        tables[0].rate_hz,
        tuple(ride_name(t) for t in trained),
        tuple(ride_name(t) for t in (valid if validation else ())),
        tuple(log),
        domain=fitted_domain(trained, default_channels(trained[0])),
    )
