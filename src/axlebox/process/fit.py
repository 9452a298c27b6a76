"""Identify, select and invert: from identification rides to fitted :class:`Target` s.

Rides are kept whole: identification and validation rides are different rides (by default,
sorted by speed, every second one validates — so validation speeds lie between identification
speeds). Every candidate is scored by the Pearson correlation of the **reconstructed input** on
the validation rides (the paper's main criterion); the best one per target is kept.

Methods (``METHODS``; ``miso``, ``fir`` and ``narx`` compared by default, the best kept per
target):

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
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, signal

from axlebox.errors import AxleboxError, InputError
from axlebox.ingest import RideTable
from axlebox.process.crossval import (
    RIDGE_PATH,
    FoldFit,
    column_scale,
    ride_folds,
    ride_stats,
    ridge_cv,
)
from axlebox.process.domain import fitted_domain
from axlebox.process.invert import (
    EN13848_BANDS,
    bandpass,
    filter_like,
    invert,
    pearson,
)
from axlebox.process.invert import METHODS as INVERT_METHODS
from axlebox.process.invert import reconstruct as invert_reconstruct
from axlebox.process.miso import (
    ALL_FEATURES,
    CORNER_FEATURES,
    FEATURES,
    FRAME_CHANNELS,
    FeatureSpec,
    MisoInverse,
    corner_spec,
    feature_matrix,
)
from axlebox.process.rides import (
    SPEED,
    filled,
    ride_name,
    ride_speed,
    vehicle_of,
    within_reach,
)
from axlebox.process.sysid import ESTIMATORS, PolyModel, arx, arx_search, pem_search
from axlebox.process.targets import Target, is_irregularity, speed_for, target_highpass

__all__ = ["METHODS", "FitOptions", "default_channels", "fit_targets", "siso_output", "split_rides"]

FloatArray = NDArray[np.float64]
METHODS = ("miso", "fir", "narx", "siso")
#: The ``narx`` candidates' feature sets: the ``miso`` kinds with the corner kinds
NARX_KINDS = (
    (*FEATURES, "rel_vel", "rel_disp", "friction", "friction_disp"),
    (*FEATURES, *CORNER_FEATURES),
)
_BOXES = {
    "ws1_left": "axlebox_fl",
    "ws1_right": "axlebox_fr",
    "ws2_left": "axlebox_rl",
    "ws2_right": "axlebox_rr",
    "rail_left": "axlebox_fl",
    "rail_right": "axlebox_fr",
}


_STRUCTURES = ("arx", "oe", "armax", "bj", "ararx")
_CORNERS = ("axlebox_fl", "axlebox_fr", "axlebox_rl", "axlebox_rr")


@dataclass(frozen=True)
class FitOptions:
    """Search space of :func:`fit_targets` (keyword-only everywhere); checked on creation.

    ``lags`` × ``kinds`` are the ``miso`` candidates, ``fir_lags`` the longest ``fir`` one
    (half of it is tried too), ``narx_lags`` × ``narx_kinds`` the ``narx`` ones (with
    ``friction_widths`` and ``stages`` of :class:`~axlebox.process.miso.FeatureSpec`, the lever
    arms from ``vehicle``, default the vehicle the first ride names); ``ridges`` is the
    regularisation path every
    candidate is cross-validated along; ``folds`` the most folds (leave-one-ride-out up to
    that many rides).
    """

    methods: tuple[str, ...] = ("miso", "fir", "narx")
    lags: tuple[int, ...] = (5, 10)
    kinds: tuple[tuple[str, ...], ...] = (("acc", "vel", "disp", "vel_v"),)
    ridges: tuple[float, ...] = RIDGE_PATH
    fir_lags: int = 40
    narx_lags: tuple[int, ...] = (3, 5)
    narx_kinds: tuple[tuple[str, ...], ...] = NARX_KINDS
    friction_widths: tuple[float, ...] = (0.001, 0.003, 0.01)
    stages: tuple[float, ...] = (0.005, 0.01, 0.015)
    vehicle: Any = field(default=None, compare=False)
    highpass_hz: float = 0.3
    structures: tuple[str, ...] = ("arx", "oe")
    max_order: int = 10
    max_delay: int = 2
    invert_method: str = "reflect"
    folds: int = 5

    def __post_init__(self) -> None:
        def among(name: str, values: Sequence[str], valid: Sequence[str]) -> None:
            bad = [v for v in values if v not in valid]
            if bad or not values:
                raise InputError(
                    f"{name} must be among {', '.join(valid)}, got {list(values) or 'none'}"
                )

        among("methods", self.methods, METHODS)
        among("structures", self.structures, _STRUCTURES)
        among("invert_method", (self.invert_method,), sorted(INVERT_METHODS))
        for kinds in self.kinds:
            among("feature kinds", kinds, FEATURES)
        for kinds in self.narx_kinds:
            among("narx feature kinds", kinds, ALL_FEATURES)
        if not self.kinds or not self.narx_kinds:
            raise InputError("kinds and narx_kinds must name at least one feature set each")
        for name, lags in (("lags", self.lags), ("narx_lags", self.narx_lags)):
            if not lags or any(not 0 <= lag <= 200 for lag in lags):
                raise InputError(f"{name} must be 0 to 200, got {list(lags)}")
        for name, values, low in (
            ("friction_widths", self.friction_widths, 1e-6),
            ("stages", self.stages, 0.0),
        ):
            if not values or any(not low <= v <= 1.0 for v in values):
                raise InputError(f"{name} must be numbers in [{low:g}, 1], got {list(values)}")
        if not 1 <= self.fir_lags <= 400:
            raise InputError(f"fir_lags must be 1 to 400, got {self.fir_lags}")
        if not self.ridges or any(not (0 < r < np.inf) for r in self.ridges):
            raise InputError(f"ridges must be positive and finite, got {list(self.ridges)}")
        if not 0 < self.highpass_hz < np.inf:
            raise InputError(f"highpass_hz must be positive, got {self.highpass_hz}")
        if not 1 <= self.max_order <= 50 or not 0 <= self.max_delay <= 50:
            raise InputError(
                f"max_order must be 1 to 50 and max_delay 0 to 50, got {self.max_order} "
                f"and {self.max_delay}"
            )
        if self.folds < 2:
            raise InputError(f"folds must be >= 2, got {self.folds}")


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
    domain: Mapping[str, Any] = field(default_factory=dict)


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


def _scored_name(table: RideTable, name: str) -> str:
    """What a reconstruction of ``name`` is scored against, as ``reconstruct`` scores it: the
    true signal where the ride has one (a simulation), else the (measured) signal itself."""
    truth = name if name.startswith("truth.") else f"truth.{name}"
    return truth if truth in table.signals else name


@dataclass(frozen=True)
class _Fitted:
    """One method's best candidate for one target: its cross-validated internal score, the
    final target (refitted on every ride, or trained on the fixed split) and one target per
    fold (trained without that fold's rides) for the scores ``reconstruct`` reports."""

    score: float
    target: Target
    folds: tuple[Target | None, ...]  # None: the fold's refit failed (SISO: not invertible)
    info: dict[str, Any] = field(default_factory=dict)


def _mean_speed(table: RideTable) -> float:
    """The ride's mean |speed| in m/s; NaN without a speed signal."""
    if SPEED not in table.signals or not table.valid[SPEED].any():
        return float("nan")
    return float(np.mean(np.abs(ride_speed(table))))


def _d1_band(table: RideTable) -> tuple[float, float] | None:
    """EN 13848 D1 in Hz at the ride's mean speed (None: no speed, or none of it visible)."""
    v = _mean_speed(table)
    if not v > 0:
        return None
    lo_m, hi_m = EN13848_BANDS["D1"]
    band = (v / hi_m, min(v / lo_m, 0.45 * table.rate_hz))
    return band if band[0] < band[1] else None


def _bandpass_rows(x: FloatArray, fs: float, band: tuple[float, float]) -> FloatArray:
    """:func:`~axlebox.process.invert.bandpass` along the first axis (every column at once)."""
    sos = signal.butter(4, band, btype="bandpass", fs=fs, output="sos")
    return np.asarray(signal.sosfiltfilt(sos, x, axis=0))


def _candidates(
    method: str,
    channels: tuple[str, ...],
    opts: FitOptions,
    speed_range: tuple[float, float],
    vehicle: Any = None,
) -> tuple[FeatureSpec, list[FeatureSpec]]:
    """The widest feature spec of a method and its candidates (column subsets of it)."""
    if method == "fir":
        lags = sorted({max(opts.fir_lags // 2, 1), opts.fir_lags})
        widest = FeatureSpec(
            channels, kinds=("acc",), lags=opts.fir_lags, highpass_hz=opts.highpass_hz
        )
        return widest, [dataclasses.replace(widest, lags=lag) for lag in lags]
    sets, lag_set = (
        (opts.narx_kinds, opts.narx_lags) if method == "narx" else (opts.kinds, opts.lags)
    )
    order = ALL_FEATURES if method == "narx" else FEATURES
    union = tuple(k for k in order if any(k in ks for ks in sets))
    common: dict[str, Any] = {
        "kinds": union,
        "lags": max(lag_set),
        "highpass_hz": opts.highpass_hz,
        "speed_range": speed_range,
    }
    if method == "narx":
        widest = corner_spec(
            channels,
            vehicle,
            corners=_CORNERS,
            widths=opts.friction_widths,
            stages=opts.stages,
            **common,
        )
    else:
        widest = FeatureSpec(channels, **common)
    cands = [
        dataclasses.replace(widest, kinds=tuple(k for k in union if k in ks), lags=lag)
        for lag in lag_set
        for ks in sets
    ]
    return widest, cands


def _columns(widest: FeatureSpec, spec: FeatureSpec) -> NDArray[np.intp]:
    """Where the columns of ``spec``'s feature matrix sit in ``widest``'s (same channels,
    corners, widths and stages; a subset of its kinds, as many lags or fewer)."""
    k_all, offset = widest.base_width, widest.offsets()
    return np.array(
        [
            (lag + widest.lags) * k_all + offset[k] + j
            for lag in range(-spec.lags, spec.lags + 1)
            for k in spec.kinds
            for j in range(widest.width(k))
        ],
        dtype=np.intp,
    )


def _narx_lacks(channels: Sequence[str], opts: FitOptions) -> list[str]:
    """The channels ``narx``'s corner kinds need that ``channels`` lacks."""
    needed = [*FRAME_CHANNELS, *(f"{c}.acc.z" for c in _CORNERS)]
    if any("creep" in ks for ks in opts.narx_kinds):
        needed += [f"{c}.acc.y" for c in _CORNERS]
    return [c for c in needed if c not in channels]


def _miso_target(
    name: str,
    method: str,
    spec: FeatureSpec,
    coef: FloatArray,
    scale: FloatArray,
    offset: float,
    ridge: float,
    highpass_hz: float,
) -> Target:
    inv = MisoInverse(spec, coef, scale, offset, ridge, name)
    return Target(name=name, method=method, inverse=inv, highpass_hz=highpass_hz)


def _fit_multichannel(
    names: Sequence[str],
    method: str,
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    refit: bool,
    channels: tuple[str, ...],
    opts: FitOptions,
    log: list[Candidate],
) -> dict[str, _Fitted]:
    """Best multi-channel inverse of every target by cross-validation (:mod:`.crossval`)."""
    fs = tables[0].rate_hz
    moving = [np.abs(ride_speed(t)) for t in tables if np.isfinite(_mean_speed(t))]
    speeds = np.concatenate(moving) if moving else np.array([1.0, 100.0])
    speed_range = (max(float(np.min(speeds)), 1.0), max(float(np.max(speeds)), 1.0))
    vehicle = None
    if method == "narx":
        vehicle = opts.vehicle if opts.vehicle is not None else vehicle_of(tables[0])
    widest, cands = _candidates(method, channels, opts, speed_range, vehicle)
    stats = []
    for t in tables:
        chans = {c: filled(t, c)[0] for c in channels}
        # scored where reconstruct gives a value: every channel valid over the whole window
        covered = within_reach(
            np.logical_and.reduce([filled(t, c)[1] for c in channels]), widest.lags
        )
        feats = feature_matrix(chans, speed_for(t, widest), widest, fs=fs)
        refs, scored = {}, {}
        band = _d1_band(t) if any(is_irregularity(n) for n in names) else None
        banded = None
        for n in names:
            u, ok = _reference(t, n, opts.highpass_hz)
            # scored as `reconstruct` scores: against the truth where the ride has it
            scored_name = _scored_name(t, n)
            ref, ok_ref = (
                (u, ok) if scored_name == n else _reference(t, scored_name, opts.highpass_hz)
            )
            keep = ok & ok_ref & covered
            edge = 0
            if is_irregularity(n) and band is None:
                keep[:] = False  # no D1 at this speed: reconstruct reports no score either
            elif is_irregularity(n) and band is not None:
                # in D1, as reported: the long waves dominate a profile's variance
                banded = _bandpass_rows(feats, fs, band) if banded is None else banded
                scored[n] = (banded, _bandpass_rows(ref, fs, band))
                edge += int(fs / band[0])  # the band-pass's own ends
            elif scored_name != n:
                scored[n] = (feats, ref)
            keep[:edge] = keep[max(len(keep) - edge, 0) :] = False
            refs[n] = (u, keep)
        stats.append(ride_stats(feats, refs, scored))
        del feats, banded
    n_all = sum(s.n for s in stats)
    best: dict[str, tuple[FoldFit, FeatureSpec, NDArray[np.intp]]] = {}
    ranks: dict[str, float] = {}
    for spec in cands:
        cols = _columns(widest, spec)
        for name, fit in ridge_cv(stats, folds, names, columns=cols, lambdas=opts.ridges).items():
            lam = fit.lambdas[fit.best]
            desc = f"lags={spec.lags} features={'+'.join(spec.kinds)} ridge={lam:.3g}"
            log.append(Candidate(name, method, desc, fit.score))
            score = fit.score if np.isfinite(fit.score) else -np.inf  # NaN: no fold scored
            if name not in ranks or score > ranks[name]:
                best[name], ranks[name] = (fit, spec, cols), score
    out = {}
    for name in names:
        fit, spec, cols = best[name]
        lam = fit.lambdas[fit.best]

        per_fold = tuple(
            _miso_target(name, method, spec, w, d, o, lam, opts.highpass_hz)
            for w, d, o in zip(fit.weights, fit.scales, fit.offsets, strict=True)
        )
        if refit:  # the final model sees every ride
            d = column_scale(stats, cols)
            ix = np.ix_(cols, cols)
            g = sum(s.gram[ix] for s in stats) / np.outer(d, d)
            g[np.diag_indices_from(g)] += lam * n_all
            b = sum(s.rhs[name][cols] for s in stats) / d
            coef = np.asarray(linalg.solve(g, b, assume_a="pos"), dtype=np.float64)
            offset = sum(s.usum[name] for s in stats) / n_all
            final = _miso_target(name, method, spec, coef, d, offset, lam, opts.highpass_hz)
        else:
            final = per_fold[0]
        info = {"ridge": lam, "ridge_at_path_end": fit.at_edge, "lags": spec.lags}
        out[name] = _Fitted(fit.score, final, per_fold, info)
    return out


def _siso_data(
    name: str, rides: Sequence[RideTable], output: str, opts: FitOptions
) -> tuple[FloatArray, FloatArray]:
    """Output and input of the SISO identification, rides concatenated, each mean-free."""
    # forces are identified raw; irregularities high-passed like the multi-channel target (their
    # long waves dominate the variance but barely move the axle box). Measured on
    # bench_reconstruct, ARX: D1 Pearson 87.0 / 78.9 % this way, 72.2 / 69.5 % on the raw profile.
    ys, us = [], []
    for t in rides:
        y, _ = filled(t, output)
        u, _ = _reference(t, name, opts.highpass_hz)
        ys.append(y - y.mean())
        us.append(u - u.mean())
    return np.concatenate(ys), np.concatenate(us)


def _siso_inverse(model: PolyModel, opts: FitOptions, fs: float) -> Any:
    b, a = model.to_ba()
    return invert(b, a, method=opts.invert_method, ts=1.0 / fs, highpass_hz=opts.highpass_hz)


def _siso_target(
    name: str,
    rides: Sequence[RideTable],
    output: str,
    opts: FitOptions,
    model: PolyModel,
    structure: str,
) -> Target:
    return Target(
        name=name,
        method="siso",
        inverse=_siso_inverse(model, opts, rides[0].rate_hz),
        model=model,
        output=output,
        highpass_hz=opts.highpass_hz,
        validation={"structure": structure},
        offset=float(np.mean([filled(t, name)[0].mean() for t in rides])),
    )


def _siso_refit(
    name: str,
    rides: Sequence[RideTable],
    output: str,
    opts: FitOptions,
    structure: str,
    orders: dict[str, int],
) -> Target | None:
    """The chosen structure and orders estimated again on other rides (None: not invertible)."""
    y, u = _siso_data(name, rides, output, opts)
    estimator: Any = {"arx": arx, **ESTIMATORS}[structure]
    desc = f"{structure}({', '.join(f'{k}={v}' for k, v in orders.items())})"
    try:
        model = estimator(y, u, **orders, Ts=1.0 / rides[0].rate_hz)
        return _siso_target(name, rides, output, opts, model, desc)
    except (AxleboxError, np.linalg.LinAlgError, FloatingPointError):
        return None


def _fit_siso(
    name: str,
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    refit: bool,
    ident: Sequence[RideTable],
    valid: Sequence[RideTable],
    output: str,
    opts: FitOptions,
    log: list[Candidate],
) -> _Fitted:
    """Best inverted SISO model: structure and orders chosen on the speed split (the paper's
    setting) by the validation Pearson vs the band-limited truth, then estimated per fold
    (for the cross-validated score) and on every ride (the final model)."""
    fs = ident[0].rate_hz
    y_id, u_id = _siso_data(name, ident, output, opts)
    val = []
    for t in valid:
        y, _ = filled(t, output)
        u, ok = filled(t, name)
        # irregularities are selected inside EN 13848 D1 (in Hz at the ride's mean speed), where
        # they are scored; long waves dominate a profile's variance but not its accelerations
        band = _d1_band(t) if is_irregularity(name) else None
        val.append((y - y.mean(), u - u.mean(), ok, band))

    def criterion(model: PolyModel) -> float:
        try:
            inv = _siso_inverse(model, opts, fs)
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
    best: tuple[float, PolyModel, str, str, dict[str, int]] | None = None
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
            best = (score, res.model, desc, structure, dict(res.best.orders))
    if best is None:
        raise InputError(f"no SISO model of {name!r} from {output!r} could be inverted")
    score, model, desc, structure, chosen = best
    per_fold = tuple(
        _siso_refit(
            name,
            [t for i, t in enumerate(tables) if i not in held],
            output,
            opts,
            structure,
            chosen,
        )
        for held in folds
    )
    final = _siso_refit(name, tables, output, opts, structure, chosen) if refit else None
    if final is None:
        final = _siso_target(name, ident, output, opts, model, desc)
    return _Fitted(score, final, per_fold, {})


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


@dataclass(frozen=True)
class _Report:
    """Held-out scores as ``axlebox reconstruct`` reports them, per fold (mean over its
    rides), and per held-out ride its mean speed and the RMS of the reconstruction error."""

    folds: tuple[float, ...]
    speeds: tuple[float, ...]
    errors: tuple[FloatArray, ...]  # reconstruction − reference on the valid samples

    @property
    def rms(self) -> tuple[float, ...]:
        return tuple(float(np.sqrt(np.mean(e**2))) for e in self.errors)

    @property
    def score(self) -> float:
        return float(np.mean(self.folds)) if self.folds else -np.inf


def _cv_report(
    fitted: Mapping[str, _Fitted],
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    *,
    highpass_hz: float,
) -> dict[str, _Report]:
    """Reconstruct every held-out ride with its fold's targets and score it like ``reconstruct``."""
    # imported here: reconstruct → modelfile → fit would otherwise be a cycle
    from axlebox.process.modelfile import ModelFile
    from axlebox.process.reconstruct import recon_name, reconstruct_ride, score_ride

    rate = tables[0].rate_hz
    per_fold: dict[str, list[float]] = {n: [] for n in fitted}
    speeds: dict[str, list[float]] = {n: [] for n in fitted}
    errors: dict[str, list[FloatArray]] = {n: [] for n in fitted}
    for f, held in enumerate(folds):
        for name, fit in fitted.items():
            if fit.folds[f] is None:  # the fold's refit failed (SISO): its worst score
                per_fold[name].append(-1.0)
        targets = tuple(t for fit in fitted.values() if (t := fit.folds[f]) is not None)
        if not targets:
            continue
        model = ModelFile(targets, rate, (), (), ())
        scores: dict[str, list[float]] = {}
        for r in held:
            table = reconstruct_ride(tables[r], model)
            try:
                for sc in score_ride(table):
                    scores.setdefault(sc.target, []).append(sc.pearson)
            except AxleboxError:  # e.g. a constant reference: this ride gives no score
                pass
            for t in targets:
                column = recon_name(t.name)
                if not table.valid[column].any():
                    continue
                ref, ok_ref = _reference(tables[r], _scored_name(tables[r], t.name), highpass_hz)
                rec, ok_rec = filled(table, column)
                ok = ok_ref & ok_rec
                if ok.sum() > 1:
                    speeds[t.name].append(_mean_speed(tables[r]))
                    errors[t.name].append(rec[ok] - ref[ok])
        for t in targets:
            got = scores.get(t.name.removeprefix("truth."))
            if got:
                per_fold[t.name].append(float(np.mean(got)))
    return {n: _Report(tuple(per_fold[n]), tuple(speeds[n]), tuple(errors[n])) for n in fitted}


def _uncertainty(report: _Report) -> dict[str, Any]:
    """The standard deviation of a reconstruction as a function of speed, σ(v) = a + b·v.

    Fitted to the held-out rides' error RMS against their mean speeds (constant when the
    speeds do not spread), then scaled so that ±1.96 σ holds 95 % of the held-out errors (a
    split-conformal calibration: the errors are neither Gaussian nor stationary within a ride).
    """
    v, e = np.asarray(report.speeds), np.asarray(report.rms)
    if e.size == 0 or not e.max() > 0:
        return {}
    errors = list(report.errors)
    if not np.isfinite(v).all():  # rides without speed: a constant σ
        v = np.zeros_like(e)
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
    scale = float(np.quantile(ratios, 0.95)) / 1.96 if ratios.size else 1.0
    if not (np.isfinite(scale) and scale > 0 and np.isfinite([a, b]).all()):
        return {}
    return {
        "model": "a + b*speed",
        "a": float(a * scale),
        "b": float(b * scale),
        "speed_range_mps": [lo, hi],
        "calibration": scale,
        "rides_rms": [float(x) for x in e],
        "rides_speed_mps": [float(x) for x in v],
    }


def _rank(report: _Report, fit: _Fitted) -> tuple[bool, float]:
    """Order of candidates across methods: the reported score where there is one, else (never
    above one that has it) the internal cross-validated score."""
    if np.isfinite(report.score):
        return True, report.score
    return False, fit.score if np.isfinite(fit.score) else -np.inf


def fit_targets(
    tables: Sequence[RideTable],
    targets: Sequence[str],
    *,
    channels: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
    validation: Sequence[str] | None = None,
    options: FitOptions | None = None,
) -> FitResult:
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
    if validation:
        names = {ride_name(t) for t in valid}
        folds: tuple[tuple[int, ...], ...] = (
            tuple(i for i, t in enumerate(tables) if ride_name(t) in names),
        )
        scheme = "fixed split"
    else:
        speeds = [np.nan_to_num(_mean_speed(t)) for t in tables]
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
    log: list[Candidate] = []
    best: dict[str, tuple[_Report, _Fitted]] = {}
    for method in opts.methods:
        if method == "siso":
            found = {}
            for i, name in enumerate(targets):
                out = outputs[i] if outputs is not None else siso_output(name)
                found[name] = _fit_siso(name, tables, folds, refit, ident, valid, out, opts, log)
        elif method == "narx" and len(opts.methods) > 1 and (lacks := _narx_lacks(chans, opts)):
            # a default method: left out where the channels cannot carry it
            for name in targets:
                log.append(Candidate(name, method, f"skipped: no {', '.join(lacks)}", np.nan))
            continue
        else:
            found = _fit_multichannel(targets, method, tables, folds, refit, chans, opts, log)
        reports = _cv_report(found, tables, folds, highpass_hz=opts.highpass_hz)
        for name, fit in found.items():
            rep = reports[name]
            log.append(
                Candidate(
                    name, method, f"selected: {fit.target.describe()} (as reported)", rep.score
                )
            )
            if name not in best or _rank(rep, fit) > _rank(*best[name]):
                best[name] = (rep, fit)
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
                uncertainty=_uncertainty(rep),
            )
        )
    trained = ident if validation else tables
    return FitResult(
        tuple(fitted),
        tuple(ride_name(t) for t in trained),
        tuple(ride_name(t) for t in (valid if validation else ())),
        tuple(log),
        fitted_domain(trained, default_channels(trained[0])),
    )
