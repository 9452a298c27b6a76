"""How well the ±1.96 σ band is calibrated on in-domain test rides, per target, and whether its
coverage depends on how long the rides are (issue 14, item 4).

One default fit on the mismatch protocol's identification rides (``bench_generalise``: six
20 s rides), test rides of the three in-domain shifts (same line, other line, sensors
re-installed: three 30 s rides each); per target and calibration, the share of true samples
inside ±1.96 σ — the truth as the model is trained and calibrated on it (irregularities
high-passed at the target's ``highpass_hz`` by :func:`~axlebox.process.targets.target_highpass`,
over the ride), on the samples where ``recon.<input>`` is valid:

- ``by vehicle (now)``: the ``recon.<input>.std`` column the default fit writes — on rides of
  another vehicle ("sensors re-installed") σ(v, d) = (a + b·v)·g(d) calibrated on held-out
  rides read through four re-installations of their accelerometers each
  (``FitOptions.sensor_tolerance``, 2 %, 1 %, 0.01 rad), on rides of the identification
  vehicle the band of its own sensors (``own_installation``);
- ``own sensors (before)``: the same fit with ``sensor_tolerance`` 0 — the band calibrated on
  the held-out rides as recorded (the edge-zone calibration of the previous section).

Each is counted on the whole test rides, per shift, on their first second (``< 1 s`` from an
end of the valid run) and inside (``> 3 s``), and on the same rides cut into 20 s and 10 s
pieces (each piece reconstructed and its truth high-passed on its own, as a shorter ride would
be).

Run: ``.venv/bin/python -m bench.bench_band_calibration [--fit-seed 21] [--test-seed 33]``
(the seeds of the identification and of the test rides: other draws of the same protocol)
``[--repeat-passes]`` (the "same line" and "sensors re-installed" rides over the
identification rides' own stretch of their line, as the cross-validation's held-out rides are;
by default, as in ``bench_generalise``, they run 6 km further on the line of the test seed —
another line than the identification rides', so every test ride is on track the fit never saw).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

import axlebox.process.fit as fit_module
from axlebox.ingest import RideTable
from axlebox.process.options import FitOptions
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.process.reinstall import SensorTolerance
from axlebox.process.tables import edge_distance, filled, table_rows
from axlebox.process.targets import Target, target_highpass
from axlebox.signals import is_irregularity, recon_name, std_name, truth_name
from bench.bench_generalise import LABELS, TARGETS, _simulate

#: calibration → the fit's sensor tolerance
CALIBRATIONS = {
    "own sensors (before)": SensorTolerance(0.0, 0.0, 0.0),
    "by vehicle (now)": SensorTolerance(),
}


def _pieces(table: RideTable, seconds: float | None) -> list[RideTable]:
    if seconds is None:
        return [table]
    n = round(seconds * table.rate_hz)
    return [table_rows(table, slice(i, i + n)) for i in range(0, len(table) - n + 1, n)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fit-seed", type=int, default=21, help="seed of the identification rides")
    ap.add_argument("--test-seed", type=int, default=33, help="seed of the test rides")
    ap.add_argument(
        "--repeat-passes",
        action="store_true",
        help="same line / sensors re-installed over the identification rides' stretch",
    )
    args = ap.parse_args()
    line: dict[str, Any] = (
        {"track_seed": args.fit_seed, "track_offset_m": 0.0}
        if args.repeat_passes
        else {"track_offset_m": 6000.0}
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        fit_rides = load_rides(_simulate(out, "fit", rides=6, duration_s=20.0, seed=args.fit_seed))
        common: dict[str, Any] = {"rides": 3, "duration_s": 30.0, "seed": args.test_seed}
        tests = {
            "same line": _simulate(out, "same", **line, **common),
            "other line": _simulate(out, "other", track_seed=77, **common),
            "sensors re-installed": _simulate(
                out,
                "sensors",
                vehicle_id="fals-y25-b",
                **line,
                **common,
            ),
        }
        models = {}
        for label, tolerance in CALIBRATIONS.items():
            t0 = time.perf_counter()
            opts = dataclasses.replace(FitOptions(), sensor_tolerance=tolerance)
            models[label] = fit_module.fit_targets(fit_rides, TARGETS, options=opts)
            print(f"{label}: fitted in {time.perf_counter() - t0:.0f} s")
            for t in models[label].targets:
                unc = t.uncertainty
                print(
                    f"  {LABELS[t.name]}: a {unc['a']:.3g}, b {unc['b']:.3g}, "
                    f"edge_factor {np.round(unc['edge_factor'], 2).tolist()}"
                )
        # (target, calibration, where) -> [inside, samples]; per ride shares for the whole rides
        inside: dict[tuple[str, str, str], list[int]] = defaultdict(lambda: [0, 0])
        per_ride: dict[tuple[str, str], list[float]] = defaultdict(list)
        tables = [(shift, t) for shift, paths in tests.items() for t in load_rides(paths)]
        for label, m in models.items():
            targets: dict[str, Target] = {t.name: t for t in m.targets}
            for length, where in (
                (None, "30 s rides"),
                (20.0, "20 s pieces"),
                (10.0, "10 s pieces"),
            ):
                for shift, table in ((s, p) for s, t in tables for p in _pieces(t, length)):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")  # short pieces: domain, observability
                        recon = reconstruct_ride(table, m)
                    for name in TARGETS:
                        u, ok = filled(recon, truth_name(name))
                        hp = targets[name].highpass_hz
                        if is_irregularity(name) and hp:
                            u = target_highpass(u, fs=recon.rate_hz, highpass_hz=hp)
                        column = recon_name(name)
                        ok = ok & recon.valid[column]
                        d = edge_distance(recon.valid[column]) / recon.rate_hz
                        hit = (
                            np.abs(u - recon.signals[column])
                            <= 1.96 * recon.signals[std_name(name)]
                        )
                        zones = {where: ok}
                        if length is None:
                            zones |= {
                                shift: ok,
                                "< 1 s from an end": ok & (d < 1.0),
                                "> 3 s": ok & (d > 3.0),
                            }
                            per_ride[name, label].append(float(hit[ok].mean()))
                        for z, mask in zones.items():
                            inside[name, label, z][0] += int(hit[mask].sum())
                            inside[name, label, z][1] += int(mask.sum())
    print()
    columns = (
        "30 s rides",
        *tests,
        "< 1 s from an end",
        "> 3 s",
        "20 s pieces",
        "10 s pieces",
    )
    print(
        "| target | calibration | 9 test rides (30 s) | per ride, min–max | same line | other line "
        "| sensors re-installed | < 1 s from an end | > 3 s from an end | cut into 20 s "
        "| cut into 10 s |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in TARGETS:
        for label in CALIBRATIONS:
            cells = []
            for z in columns:
                hit, n = inside[name, label, z]
                cells.append(f"{100 * hit / n:.1f} %" if n else "—")
            r = per_ride[name, label]
            cells.insert(1, f"{100 * min(r):.1f}–{100 * max(r):.1f} %")
            print(f"| {LABELS[name]} | {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
