"""Identify, select and invert: from identification rides to fitted :class:`Target` s.

Rides are kept whole: identification and validation rides are different rides (by default,
sorted by speed, every second one validates — so validation speeds lie between identification
speeds). Every candidate is scored by the Pearson correlation of the **reconstructed input** on
the validation rides (the paper's main criterion); the best one per target is kept.

Methods (``METHODS``):

``miso`` (default)
    :class:`~axlebox.process.miso.MisoInverse` over every accelerometer and the gyro, with
    integrated (velocity, displacement) and speed-scaled features; lags and ridge selected.
``fir``
    the naive two-sided FIR least-squares inverse over the same channels (accelerations only,
    long lags) — the floor.
``siso``
    the paper: a direct polynomial model from the input to the acceleration of the input's own
    axle box (``arx``, ``oe``, ``armax``, ``bj`` … searched over orders), inverted with the
    chosen stabilisation (``reflect`` by default).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxError, InputError
from axlebox.ingest import RideTable
from axlebox.process.invert import EN13848_BANDS, bandpass, filter_like, invert, pearson
from axlebox.process.invert import reconstruct as invert_reconstruct
from axlebox.process.miso import FeatureSpec, feature_matrix, normal_equations
from axlebox.process.rides import filled, ride_name, ride_speed
from axlebox.process.sysid import PolyModel, arx_search, pem_search
from axlebox.process.targets import Target, is_irregularity, speed_for, target_highpass

__all__ = ["METHODS", "FitOptions", "default_channels", "fit_targets", "siso_output", "split_rides"]

FloatArray = NDArray[np.float64]
METHODS = ("miso", "fir", "siso")
_BOXES = {
    "ws1_left": "axlebox_fl",
    "ws1_right": "axlebox_fr",
    "ws2_left": "axlebox_rl",
    "ws2_right": "axlebox_rr",
    "rail_left": "axlebox_fl",
    "rail_right": "axlebox_fr",
}


@dataclass(frozen=True)
class FitOptions:
    """Search space of :func:`fit_targets` (keyword-only everywhere)."""

    methods: tuple[str, ...] = ("miso",)
    lags: tuple[int, ...] = (5, 10)
    ridges: tuple[float, ...] = (1e-5, 1e-4, 1e-3)
    fir_lags: int = 40
    highpass_hz: float = 0.3
    structures: tuple[str, ...] = ("arx", "oe")
    max_order: int = 10
    max_delay: int = 2
    invert_method: str = "reflect"

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise InputError(
                f"methods must be among {', '.join(METHODS)}, got {list(self.methods)}"
            )


@dataclass(frozen=True)
class Candidate:
    """One evaluated candidate: what it was and its validation score."""

    target: str
    method: str
    description: str
    pearson: float


@dataclass(frozen=True)
class FitResult:
    targets: tuple[Target, ...]
    identification: tuple[str, ...]
    validation: tuple[str, ...]
    candidates: tuple[Candidate, ...] = field(default_factory=tuple)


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
            tables, key=lambda t: float(np.nanmean(t.signals.get("vehicle.speed", np.zeros(1))))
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


def siso_output(target: str) -> str:
    """The acceleration a SISO model of ``target`` explains: its own axle box, same axis."""
    parts = target.removeprefix("truth.").split(".")
    box = _BOXES.get(parts[0])
    if box is None or parts[-1] not in ("x", "y", "z"):
        raise InputError(f"no axle box for target {target!r}; name the output signal")
    return f"{box}.acc.{parts[-1]}"


def _reference(
    table: RideTable, name: str, highpass_hz: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    u, ok = filled(table, name)
    if is_irregularity(name):
        u = target_highpass(u, fs=table.rate_hz, highpass_hz=highpass_hz)
    return u, ok


def _fit_multichannel(
    names: Sequence[str],
    method: str,
    ident: Sequence[RideTable],
    valid: Sequence[RideTable],
    channels: tuple[str, ...],
    opts: FitOptions,
    log: list[Candidate],
) -> dict[str, tuple[float, Target]]:
    """Best multi-channel inverse of every target: one Gram matrix per feature spec."""
    fs = ident[0].rate_hz
    if method == "fir":
        specs = [
            FeatureSpec(channels, kinds=("acc",), lags=opts.fir_lags, highpass_hz=opts.highpass_hz)
        ]
    else:
        speeds = np.concatenate([np.abs(ride_speed(t)) for t in ident])
        speed_range = (max(float(np.min(speeds)), 1.0), float(np.max(speeds)))
        specs = [
            FeatureSpec(channels, lags=lag, highpass_hz=opts.highpass_hz, speed_range=speed_range)
            for lag in opts.lags
        ]

    def chans(t: RideTable) -> dict[str, FloatArray]:
        return {c: filled(t, c)[0] for c in channels}

    refs_id = {n: [_reference(t, n, opts.highpass_hz)[0] for t in ident] for n in names}
    refs_val = {n: [_reference(t, n, opts.highpass_hz) for t in valid] for n in names}
    best: dict[str, tuple[float, Target]] = {}
    for spec in specs:
        ne = normal_equations(
            (
                (
                    feature_matrix(chans(t), speed_for(t, spec), spec, fs=fs),
                    {n: refs_id[n][k] for n in names},
                )
                for k, t in enumerate(ident)
            ),
            spec,
        )
        val_feats = [feature_matrix(chans(t), speed_for(t, spec), spec, fs=fs) for t in valid]
        for ridge in opts.ridges:
            for name in names:
                inv = ne.solve(name, ridge)
                scores = []
                for f, (u, ok) in zip(val_feats, refs_val[name], strict=True):
                    keep = ok.copy()
                    keep[: spec.lags] = keep[len(keep) - spec.lags :] = False
                    scores.append(pearson(u[keep], inv.apply_features(f)[keep]))
                r = float(np.mean(scores))
                log.append(Candidate(name, method, f"lags={spec.lags} ridge={ridge:g}", r))
                if name not in best or r > best[name][0]:
                    best[name] = (
                        r,
                        Target(name=name, method=method, inverse=inv, highpass_hz=opts.highpass_hz),
                    )
    return best


def _fit_siso(
    name: str,
    ident: Sequence[RideTable],
    valid: Sequence[RideTable],
    output: str,
    opts: FitOptions,
    log: list[Candidate],
) -> tuple[float, Target]:
    """Best inverted SISO model and its validation Pearson (vs the band-limited truth)."""
    fs = ident[0].rate_hz
    # forces are identified raw; irregularities high-passed like the multi-channel target (their
    # long waves dominate the variance but barely move the axle box). Measured on
    # bench_reconstruct, ARX: D1 Pearson 87.0 / 78.9 % this way, 72.2 / 69.5 % on the raw profile.
    ys, us = [], []
    for t in ident:
        y, _ = filled(t, output)
        u, _ = _reference(t, name, opts.highpass_hz)
        ys.append(y - y.mean())
        us.append(u - u.mean())
    y_id, u_id = np.concatenate(ys), np.concatenate(us)
    val = []
    for t in valid:
        y, _ = filled(t, output)
        u, ok = filled(t, name)
        # irregularities are selected inside EN 13848 D1 (in Hz at the ride's mean speed), where
        # they are scored; long waves dominate a profile's variance but not its accelerations
        band = None
        if is_irregularity(name):
            v = float(np.mean(ride_speed(t)))
            lo_m, hi_m = EN13848_BANDS["D1"]
            band = (v / hi_m, min(v / lo_m, 0.45 * fs))
        val.append((y - y.mean(), u - u.mean(), ok, band))

    def invert_model(model: PolyModel) -> Any:
        b, a = model.to_ba()
        return invert(b, a, method=opts.invert_method, ts=1.0 / fs, highpass_hz=opts.highpass_hz)

    def criterion(model: PolyModel) -> float:
        try:
            inv = invert_model(model)
            # compared with the true input band-limited the way the inverse band-limits
            rs = []
            for y, u, ok, band in val:
                ref, rec = filter_like(inv, u), invert_reconstruct(inv, y)
                if band is not None:
                    ref, rec = bandpass(ref, fs=fs, band=band), bandpass(rec, fs=fs, band=band)
                rs.append(pearson(ref[ok], rec[ok]))
        except (AxleboxError, np.linalg.LinAlgError, FloatingPointError):
            return np.inf
        value = float(np.mean(rs))
        return -value if np.isfinite(value) else np.inf

    criterion.__name__ = "reconstructed_input_pearson"
    orders = range(1, opts.max_order + 1)
    delays = range(0, opts.max_delay + 1)
    best: tuple[float, PolyModel, str] | None = None
    for structure in opts.structures:
        try:
            if structure == "arx":
                res = arx_search(
                    y_id, u_id, na=orders, nb=orders, nk=delays, criterion=criterion, Ts=1.0 / fs
                )
            else:
                grid = _pem_grid(structure, opts)
                res = pem_search(
                    y_id, u_id, structure, grid, criterion=criterion, step=2, Ts=1.0 / fs
                )
        except AxleboxError as err:
            log.append(Candidate(name, "siso", f"{structure}: failed ({err})", float("nan")))
            continue
        score = -res.best.value
        desc = f"{structure}({', '.join(f'{k}={v}' for k, v in res.best.orders.items())})"
        log.append(Candidate(name, "siso", desc, score))
        if np.isfinite(score) and (best is None or score > best[0]):
            best = (score, res.model, desc)
    if best is None:
        raise InputError(f"no SISO model of {name!r} from {output!r} could be inverted")
    model = best[1]
    target = Target(
        name=name,
        method="siso",
        inverse=invert_model(model),
        model=model,
        output=output,
        highpass_hz=opts.highpass_hz,
        validation={"structure": best[2]},
        offset=float(np.mean([filled(t, name)[0].mean() for t in ident])),
    )
    return best[0], target


def _pem_grid(structure: str, opts: FitOptions) -> dict[str, range]:
    top = range(1, min(opts.max_order, 8) + 1)
    small = range(1, 4)
    grids = {
        "oe": {"nb": top, "nf": top, "nk": range(0, opts.max_delay + 1)},
        "armax": {"na": top, "nb": top, "nc": small, "nk": range(0, opts.max_delay + 1)},
        "bj": {"nb": top, "nc": small, "nd": small, "nf": top, "nk": range(0, opts.max_delay + 1)},
        "ararx": {"na": top, "nb": top, "nd": small, "nk": range(0, opts.max_delay + 1)},
    }
    if structure not in grids:
        raise InputError(f"structure must be one of arx, {', '.join(grids)}, got {structure!r}")
    return grids[structure]


def _reported_score(target: Target, valid: Sequence[RideTable], *, rate_hz: float) -> float:
    """Mean validation Pearson of a target as :func:`~.reconstruct.score_ride` reports it."""
    # imported here: reconstruct → modelfile → fit would otherwise be a cycle
    from axlebox.process.modelfile import ModelFile
    from axlebox.process.reconstruct import reconstruct_ride, score_ride

    model = ModelFile((target,), rate_hz, (), (), ())
    short = target.name.removeprefix("truth.")
    scores = [
        s.pearson
        for t in valid
        for s in score_ride(reconstruct_ride(t, model))
        if s.target == short
    ]
    return float(np.mean(scores)) if scores else -np.inf


def fit_targets(
    tables: Sequence[RideTable],
    targets: Sequence[str],
    *,
    channels: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    validation: Sequence[str] | None = None,
    options: FitOptions | None = None,
) -> FitResult:
    """Fit a reconstruction of every target signal; select by validation-ride Pearson.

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
        Ride ids to validate on (default: every second ride by speed).
    """
    opts = options or FitOptions()
    if not targets:
        raise InputError("name at least one input signal to reconstruct")
    columns = [t.removeprefix("truth.") for t in targets]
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
    chans = tuple(channels) if channels else default_channels(ident[0])
    if outputs is not None and len(outputs) != len(targets):
        raise InputError(f"{len(outputs)} outputs for {len(targets)} targets")
    log: list[Candidate] = []
    best: dict[str, tuple[float, Target]] = {}
    for method in opts.methods:
        if method == "siso":
            found = {}
            for i, name in enumerate(targets):
                out = outputs[i] if outputs is not None else siso_output(name)
                found[name] = _fit_siso(name, ident, valid, out, opts, log)
        else:
            found = _fit_multichannel(targets, method, ident, valid, chans, opts, log)
        for name, (r, cand) in found.items():
            if len(opts.methods) > 1:
                # each method selects its own candidates by its own score; across methods,
                # compare like `axlebox reconstruct` reports (raw reference, irregularities in D1)
                r = _reported_score(cand, valid, rate_hz=ident[0].rate_hz)
            if name not in best or r > best[name][0]:
                best[name] = (r, cand)
    fitted = []
    for name in targets:
        r, cand = best[name]
        fitted.append(
            dataclasses.replace(
                cand,
                validation={
                    **cand.validation,
                    "pearson": r,
                    "rides": [ride_name(t) for t in valid],
                },
            )
        )
    return FitResult(
        tuple(fitted),
        tuple(ride_name(t) for t in ident),
        tuple(ride_name(t) for t in valid),
        tuple(log),
    )
