"""The paper's method (``siso``): a polynomial model from each input to its own axle box's
acceleration, structure and orders searched on the speed split, inverted with the chosen
stabilisation, then estimated again per fold and on every ride."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import AxleboxError, InputError, OrderError
from axlebox.ingest import RideTable
from axlebox.process.fitbase import Candidate, FitContext, Fitted, d1_band, reference
from axlebox.process.invert import Inverse, bandpass, filter_like, invert, pearson
from axlebox.process.invert import reconstruct as invert_reconstruct
from axlebox.process.siso import SisoInverse
from axlebox.process.sysid import ESTIMATORS, PolyModel, arx, arx_search, pem_search
from axlebox.process.tables import filled
from axlebox.process.targets import Target
from axlebox.signals import axlebox_of, is_irregularity, measured_name

if TYPE_CHECKING:
    from axlebox.process.options import FitOptions

__all__ = ["STRUCTURES", "fit_siso", "fit_siso_targets", "siso_output"]

FloatArray = NDArray[np.float64]
#: The polynomial structures ``siso`` searches (``arx`` by least squares, the rest by PEM)
STRUCTURES = ("arx", "oe", "armax", "bj", "ararx")


def siso_output(target: str) -> str:
    """The acceleration a SISO model of ``target`` explains: its own axle box, same axis."""
    parts = measured_name(target).split(".")
    box = axlebox_of(target)
    if box is None or parts[-1] not in ("x", "y", "z"):
        raise InputError(f"no axle box for target {target!r}; name the output signal")
    return f"{box}.acc.{parts[-1]}"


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
        u, _ = reference(t, name, opts.highpass_hz)
        ys.append(y - y.mean())
        us.append(u - u.mean())
    return np.concatenate(ys), np.concatenate(us)


def _siso_inverse(model: PolyModel, opts: FitOptions, fs: float) -> Inverse:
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
    inverse = SisoInverse(
        _siso_inverse(model, opts, rides[0].rate_hz),
        model,
        output,
        offset=float(np.mean([filled(t, name)[0].mean() for t in rides])),
        structure=structure,
    )
    return Target(
        name=name,
        method="siso",
        inverse=inverse,
        highpass_hz=opts.highpass_hz,
        validation={"structure": structure},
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


def fit_siso(
    name: str,
    tables: Sequence[RideTable],
    folds: Sequence[Sequence[int]],
    refit: bool,
    ident: Sequence[RideTable],
    valid: Sequence[RideTable],
    output: str,
    opts: FitOptions,
    log: list[Candidate],
    tick: Callable[[str], None] = lambda what: None,
) -> Fitted:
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
        band = d1_band(t) if is_irregularity(name) else None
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
        except OrderError as err:  # no candidate of this structure could be estimated
            # (input errors — a constant signal, too short a ride — are the user's: raised)
            log.append(Candidate(name, "siso", f"{structure}: failed ({err})", float("nan")))
            tick(f"siso {name} {structure} failed")
            continue
        score = -res.best.value
        desc = f"{structure}({', '.join(f'{k}={v}' for k, v in res.best.orders.items())})"
        log.append(Candidate(name, "siso", desc, score))
        tick(f"siso {name} {desc}")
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
    return Fitted(score, final, per_fold, {})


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


def fit_siso_targets(
    names: Sequence[str], method: str, ctx: FitContext, log: list[Candidate]
) -> dict[str, Fitted]:
    """:func:`fit_siso` for every target, each from its own output (``ctx.outputs``)."""
    return {
        name: fit_siso(
            name,
            ctx.tables,
            ctx.folds,
            ctx.refit,
            ctx.ident,
            ctx.valid,
            ctx.outputs.get(name) or siso_output(name),
            ctx.options,
            log,
            ctx.tick,
        )
        for name in names
    }


def count_siso_candidates(method: str, opts: FitOptions, targets: int) -> int:
    """How many candidates :func:`fit_siso_targets` scores: one per structure per target."""
    return targets * len(opts.structures)
