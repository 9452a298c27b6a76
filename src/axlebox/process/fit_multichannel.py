"""The multi-channel methods (``miso``, ``fir``, ``narx``): every candidate feature set and lag
count cross-validated by whole rides along the ridge path (:mod:`axlebox.process.crossval`),
the best refitted on every ride."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import linalg

from axlebox.process.crossval import FoldFit, RowSource, column_scale, ride_stats, ridge_cv
from axlebox.process.fitbase import (
    BandedLagged,
    Candidate,
    FitContext,
    Fitted,
    banded_lagged,
    bandpass_rows,
    d1_band,
    mean_speed,
    reference,
    scored_name,
)
from axlebox.process.measured import vehicle_of
from axlebox.process.miso import (
    ALL_FEATURES,
    FEATURES,
    FRAME_CHANNELS,
    SPEED_MAX,
    FeatureSpec,
    MisoInverse,
    corner_spec,
    lagged_features,
    speed_for,
)
from axlebox.process.tables import filled, ride_speed, within_reach
from axlebox.process.targets import Target
from axlebox.signals import AXLEBOXES, is_irregularity

if TYPE_CHECKING:
    from axlebox.process.options import FitOptions

__all__ = ["fit_multichannel", "narx_lacks"]

FloatArray = NDArray[np.float64]


def count_candidates(method: str, opts: FitOptions, targets: int) -> int:
    """How many candidates :func:`fit_multichannel` scores (as :func:`_candidates` makes
    them; each scores every target at once)."""
    if method == "fir":
        return len({max(opts.fir_lags // 2, 1), opts.fir_lags})
    if method == "narx":
        return len(opts.narx_lags) * len(opts.narx_kinds)
    return len(opts.lags) * len(opts.kinds)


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
            corners=AXLEBOXES,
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


def narx_lacks(channels: Sequence[str], opts: FitOptions) -> list[str]:
    """The channels ``narx``'s corner kinds need that ``channels`` lacks."""
    needed = [*FRAME_CHANNELS, *(f"{c}.acc.z" for c in AXLEBOXES)]
    if any("creep" in ks for ks in opts.narx_kinds):
        needed += [f"{c}.acc.y" for c in AXLEBOXES]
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


def fit_multichannel(
    names: Sequence[str], method: str, ctx: FitContext, log: list[Candidate]
) -> dict[str, Fitted]:
    """Best multi-channel inverse of every target by cross-validation (:mod:`.crossval`)."""
    tables, folds, refit, channels, opts = (
        ctx.tables,
        ctx.folds,
        ctx.refit,
        ctx.channels,
        ctx.options,
    )
    fs = tables[0].rate_hz
    moving = [np.abs(ride_speed(t)) for t in tables if np.isfinite(mean_speed(t))]
    speeds = np.concatenate(moving) if moving else np.array([1.0, SPEED_MAX])
    # the 1/V scaling is held at the slowest fitted speed (a stop does not extrapolate it), not
    # at the fastest: Kalker's law holds on, and clamping there lost the faster rides' creep
    speed_range = (max(float(np.min(speeds)), 1.0), max(float(np.max(speeds)), SPEED_MAX))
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
        # the lagged matrix is never made: its rows are summed window by window
        feats = lagged_features(chans, speed_for(t, widest), widest, fs=fs)
        refs: dict[str, tuple[FloatArray, NDArray[np.bool_]]] = {}
        scored_refs: dict[str, tuple[RowSource, FloatArray]] = {}
        band = d1_band(t) if any(is_irregularity(n) for n in names) else None
        banded: BandedLagged | None = None
        for n in names:
            u, ok = reference(t, n, opts.highpass_hz)
            # scored as `reconstruct` scores: against the truth where the ride has it
            scored = scored_name(t, n)
            ref, ok_ref = (u, ok) if scored == n else reference(t, scored, opts.highpass_hz)
            keep = ok & ok_ref & covered
            edge = 0
            if is_irregularity(n) and band is None:
                keep[:] = False  # no D1 at this speed: reconstruct reports no score either
            elif is_irregularity(n) and band is not None:
                # in D1, as reported: the long waves dominate a profile's variance
                banded = banded_lagged(feats, fs, band) if banded is None else banded
                scored_refs[n] = (banded, bandpass_rows(ref, fs, band))
                edge += int(fs / band[0])  # the band-pass's own ends
            elif scored != n:
                scored_refs[n] = (feats, ref)
            keep[:edge] = keep[max(len(keep) - edge, 0) :] = False
            refs[n] = (u, keep)
        stats.append(ride_stats(feats, refs, scored_refs))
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
        ctx.tick(f"{method} lags={spec.lags} features={'+'.join(spec.kinds)}")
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
        out[name] = Fitted(fit.score, final, per_fold, info)
    return out
