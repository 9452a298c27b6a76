"""How well the ±1.96 σ band is calibrated on in-domain test rides, for several calibrations
of the same cross-validated errors (issue 14).

One default fit on the mismatch protocol's identification rides (``bench_generalise``), test
rides of the three in-domain shifts (same line, other line, sensors re-installed); per target
and calibration, the share of true samples inside ±1.96 σ:

- ``pooled (now)``: what ``fit`` does — the 95 % quantile of |error| / σ(v) over every
  held-out sample of every fold;
- ``median of rides`` / ``mean of rides``: the median / mean over held-out rides of each
  ride's own 95 % quantile;
- ``pooled 0.93``: the pooled 93 % quantile (a narrower band, for comparison).

The calibrations are computed from the same held-out errors (``fit._uncertainty`` is wrapped
to see them), so the comparison costs one fit.

Run: ``.venv/bin/python -m bench.bench_band_calibration``
"""

from __future__ import annotations

import tempfile
import time
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

import axlebox.process.fit as fit_module
from axlebox.process.pipeline import load_rides
from axlebox.process.reconstruct import reconstruct_ride
from axlebox.process.tables import filled
from axlebox.process.targets import target_highpass
from axlebox.signals import SPEED, is_irregularity, recon_name, truth_name
from bench.bench_generalise import LABELS, TARGETS, _simulate

_calibrate = fit_module._uncertainty


def variants(report: Any) -> dict[str, tuple[float, float, list[float]]]:
    """``name → (a, b, speed range)`` of σ(v) = a + b·v for each calibration."""
    base = _calibrate(report)
    if not base:
        return {}
    a0, b0 = base["a"] / base["calibration"], base["b"] / base["calibration"]
    ratios = [np.abs(e) / (a0 + b0 * v) for e, v in zip(report.errors, report.speeds, strict=True)]
    per_ride = np.array([np.quantile(r, 0.95) for r in ratios])
    scales = {
        "pooled (now)": base["calibration"],
        "median of rides": float(np.median(per_ride)) / 1.96,
        "mean of rides": float(np.mean(per_ride)) / 1.96,
        "pooled 0.93": float(np.quantile(np.concatenate(ratios), 0.93)) / 1.96,
    }
    return {k: (a0 * c, b0 * c, base["speed_range_mps"]) for k, c in scales.items()}


def main() -> None:
    seen: list[Any] = []

    def spy(report: Any) -> dict[str, Any]:
        seen.append(report)
        return _calibrate(report)

    fit_module._uncertainty = spy
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        fit_rides = load_rides(_simulate(out, "fit", rides=6, duration_s=20.0))
        common: dict[str, Any] = {"rides": 3, "duration_s": 30.0, "seed": 33}
        tests = {
            "same line": _simulate(out, "same", track_offset_m=6000.0, **common),
            "other line": _simulate(out, "other", track_seed=77, **common),
            "sensors re-installed": _simulate(
                out, "sensors", vehicle_id="fals-y25-b", track_offset_m=6000.0, **common
            ),
        }
        model = fit_module.fit_targets(fit_rides, TARGETS)
        print(f"fitted in {time.perf_counter() - t0:.0f} s")
        reports = dict(zip(TARGETS, seen[-len(TARGETS) :], strict=True))
        inside: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
        per_ride: dict[tuple[str, str], list[float]] = defaultdict(list)
        for paths in tests.values():
            for table in load_rides(paths):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    recon = reconstruct_ride(table, model)
                v = np.abs(filled(recon, SPEED)[0])
                for name in TARGETS:
                    u, ok = filled(recon, truth_name(name))
                    if is_irregularity(name):
                        u = target_highpass(u, fs=recon.rate_hz, highpass_hz=0.3)
                    ok = ok & recon.valid[recon_name(name)]
                    err = np.abs(u - recon.signals[recon_name(name)])[ok]
                    for label, (a, b, (lo, hi)) in variants(reports[name]).items():
                        hit = err <= 1.96 * (a + b * np.clip(v[ok], lo, hi))
                        inside[name, label][0] += int(hit.sum())
                        inside[name, label][1] += int(hit.size)
                        per_ride[name, label].append(float(hit.mean()))
    print()
    print("| target | calibration | ±1.96σ coverage (9 test rides) | per ride, min–max |")
    print("|---|---|---:|---:|")
    for (name, label), (hit, n) in inside.items():
        r = per_ride[name, label]
        print(
            f"| {LABELS[name]} | {label} | {100 * hit / n:.1f} % | "
            f"{100 * min(r):.1f}–{100 * max(r):.1f} % |"
        )


if __name__ == "__main__":
    main()
