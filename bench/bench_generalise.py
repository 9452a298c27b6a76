"""Reconstructions on rides the fit never saw, of wagons built otherwise (issue 14).

Protocol: identify on one configuration — the empty Fals on its Y25-like suspension (Lenoir
friction dampers μ = 0.08, two-stage coil nests), one line, 40–80 km/h, speed varying ±10 %
within each ride, accelerometer scale/cross-axis/misalignment errors of one installation and a
2 % strain-gauge gain error on the measured forces the fit learns from — then test on shifted
rides, each scored against the simulator's truth:

========================  ===============================================================
shift                     what differs from the identification rides
========================  ===============================================================
same line                 another stretch of the identification line, same speeds (control)
other line                another line (another track seed), same speeds
faster                    the identification line at 90–120 km/h (outside the fitted band)
friction 0.12             the Lenoir dampers' friction coefficient 0.12 instead of 0.08
linear suspension         no friction damper, one-stage springs (the paper's 7-body wagon)
loaded                    the Y25 wagon loaded to 22.5 t per axle (second spring stage on)
sensors re-installed      another installation's accelerometer errors (another draw)
========================  ===============================================================

Per method (the default, and each method alone) × shift × target: Pearson (forces full band,
irregularities in EN 13848 D1 over distance), the share of true samples inside the ±1.96 σ band
of ``recon.<input>.std``, and whether the domain check called the rides inside.

Run: ``.venv/bin/python -m bench.bench_generalise [--quick]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.modelfile import ModelFile
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride, score_ride
from axlebox.process.tables import filled
from axlebox.process.targets import target_highpass
from axlebox.signals import recon_name, std_name
from axlebox.sim import SensorOptions, simulate_fleet
from axlebox.vehicle import builtin_vehicle

TARGETS = ("ws1_left.force.z", "ws1_left.force.y", "truth.ws1_left.irr.z", "truth.ws1_left.irr.y")
LABELS = {
    "ws1_left.force.z": "vertical force",
    "ws1_left.force.y": "lateral force",
    "truth.ws1_left.irr.z": "vertical irregularity (D1)",
    "truth.ws1_left.irr.y": "alignment (D1)",
}
METHODS = {
    "default (miso, fir, narx by CV)": FitOptions(),
    "miso, fir by CV": FitOptions(methods=("miso", "fir")),
    "miso": FitOptions(methods=("miso",)),
    "fir": FitOptions(methods=("fir",)),
    "narx": FitOptions(methods=("narx",)),
}
ROUTE_M = 12_000.0
SENSORS = SensorOptions(
    acc_scale_error=0.02, acc_cross_axis=0.01, acc_misalignment=0.01, strain_gain_error=0.02
)


def _simulate(out: Path, name: str, **kw: Any) -> list[Path]:
    opts: dict[str, Any] = {
        "vehicle": builtin_vehicle("y25"),
        "rides": 3,
        "seed": 21,
        "duration_s": 20.0,
        "speed_kmh": (40.0, 80.0),
        "speed_variation": 0.1,
        "sensors": SENSORS,
        "vehicle_id": "fals-y25",
        "route_length_m": ROUTE_M,
    }
    opts.update(kw)
    return list(simulate_fleet(out / name, **opts))


def shifts(out: Path, *, rides: int, duration_s: float) -> dict[str, list[Path]]:
    """The shifted test rides (module docstring), ``rides`` of each."""
    y25 = builtin_vehicle("y25")
    # the identification line (its track is drawn from seed 21), other noise and speeds (33)
    common: dict[str, Any] = {
        "rides": rides,
        "duration_s": duration_s,
        "seed": 33,
        "track_seed": 21,
    }
    return {
        "same line": _simulate(out, "same", track_offset_m=6000.0, **common),
        "other line": _simulate(out, "other", **{**common, "track_seed": 77}),
        "faster": _simulate(
            out, "faster", speed_kmh=(90.0, 120.0), track_offset_m=6000.0, **common
        ),
        "friction 0.12": _simulate(
            out,
            "friction",
            vehicle=y25.updated({"suspension": {"friction_coefficient": 0.12}}),
            track_offset_m=6000.0,
            **common,
        ),
        "linear suspension": _simulate(
            out, "linear", vehicle=builtin_vehicle("fals"), track_offset_m=6000.0, **common
        ),
        "loaded": _simulate(
            out,
            "loaded",
            vehicle=builtin_vehicle("y25-loaded"),
            track_offset_m=6000.0,
            **common,
        ),
        "sensors re-installed": _simulate(
            out, "sensors", vehicle_id="fals-y25-b", track_offset_m=6000.0, **common
        ),
    }


def _coverage(table: Any, target: str) -> tuple[int, int]:
    """(true samples inside ±1.96 σ, samples) of one reconstruction."""
    rec, std = recon_name(target), std_name(target)
    if std not in table.signals:
        return 0, 0
    truth = target if target.startswith("truth.") else f"truth.{target}"
    u, ok = filled(table, truth)
    if ".irr." in target:
        u = target_highpass(u, fs=table.rate_hz, highpass_hz=0.3)
    ok = ok & table.valid[rec]
    inside = np.abs(u - table.signals[rec]) <= 1.96 * table.signals[std]
    return int(np.sum(inside & ok)), int(np.sum(ok))


def evaluate(model: ModelFile, tables: Iterable[Any]) -> dict[str, dict[str, Any]]:
    """Per target: mean Pearson, coverage of the ±1.96 σ band, rides called inside."""
    out: dict[str, dict[str, Any]] = {
        t: {"pearson": [], "inside": 0, "outside": 0, "cov": [0, 0]} for t in TARGETS
    }
    import warnings

    for table in tables:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the domain warning: counted below
            recon = reconstruct_ride(table, model)
        scores = {s.target: s.pearson for s in score_ride(recon)}
        domain = recon.meta["reconstruction"]["domain"]
        for t in TARGETS:
            short = t.removeprefix("truth.")
            if short in scores:
                out[t]["pearson"].append(scores[short])
            out[t]["inside" if domain[t]["inside"] else "outside"] += 1
            a, b = _coverage(recon, t)
            out[t]["cov"][0] += a
            out[t]["cov"][1] += b
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer, shorter rides")
    args = ap.parse_args()
    n_fit, d_fit, n_test, d_test = (4, 12.0, 2, 15.0) if args.quick else (6, 20.0, 3, 30.0)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        fit_paths = _simulate(out, "fit", rides=n_fit, duration_s=d_fit)
        test_paths = shifts(out, rides=n_test, duration_s=d_test)
        print(f"simulated in {time.perf_counter() - t0:.0f} s")
        fit_tables = load_rides(fit_paths)
        test_tables = {k: load_rides(v) for k, v in test_paths.items()}
        rows = []
        for label, opts in METHODS.items():
            t0 = time.perf_counter()
            res = fit_targets(fit_tables, TARGETS, options=opts)
            model = res
            chosen = {t.name: t.method for t in model.targets}
            print(f"{label}: fitted in {time.perf_counter() - t0:.0f} s, kept {chosen}")
            rows += table_rows(label, model, test_tables)
    print_table(("method", "shift", "domain inside/outside"), rows)


def table_rows(
    label: str, model: ModelFile, test_tables: dict[str, list[Any]]
) -> list[tuple[Any, ...]]:
    """One row per test shift and target: the label, the shift, the target, the mean Pearson,
    the band's coverage and the rides the domain check calls inside and outside."""
    rows = []
    for shift, tables in test_tables.items():
        got = evaluate(model, tables)
        for t in TARGETS:
            g = got[t]
            cov = g["cov"][0] / g["cov"][1] if g["cov"][1] else float("nan")
            r = float(np.mean(g["pearson"])) if g["pearson"] else float("nan")
            rows.append((label, shift, LABELS[t], r, cov, g["inside"], g["outside"]))
    return rows


def print_table(heads: tuple[str, str, str], rows: list[tuple[Any, ...]]) -> None:
    """The rows of :func:`table_rows` as a Markdown table (``heads``: the first two columns'
    and the domain column's titles)."""
    print()
    print(f"| {heads[0]} | {heads[1]} | target | Pearson | ±1.96σ coverage | {heads[2]} |")
    print("|---|---|---|---:|---:|---:|")
    for label, shift, target, r, cov, inside, outside in rows:
        print(
            f"| {label} | {shift} | {target} | {r:.3f} | {100 * cov:.1f} % | {inside}/{outside} |"
        )


if __name__ == "__main__":
    main()
