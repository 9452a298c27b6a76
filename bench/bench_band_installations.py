"""The ±1.96 σ band on many re-installations of the accelerometers, not one (issue 14, item 4).

``bench_generalise``'s "sensors re-installed" shift is one other installation (the vehicle id
``fals-y25-b``: the simulator draws a vehicle's accelerometer scale, cross-axis and mounting
errors from its id), so its coverage says how the band fares on that one draw. The band is
calibrated for the distribution of installations (``FitOptions.sensor_tolerance``, the same
2 %, 1 %, 0.01 rad as the simulator's ``SensorOptions`` here): this benchmark asks whether it
holds 93–97 % over many.

One default fit on the mismatch protocol's identification rides (six 20 s rides of
``fals-y25``), then for each of ``--installations`` vehicle ids (``fals-y25-b``, ``-c``, …)
three 30 s rides on the identification line 6 km further on (the protocol's "same line"
stretch and seeds), each scored against the simulator's truth: per installation and target the
band's coverage and the mean Pearson; then the coverage pooled over every installation and the
spread of the per-installation figures.

Run: ``.venv/bin/python -m bench.bench_band_installations [--installations 8]``
"""

from __future__ import annotations

import argparse
import string
import tempfile
import time
from pathlib import Path

import numpy as np

from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.pipeline import load_rides
from bench.bench_generalise import LABELS, TARGETS, _simulate, evaluate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--installations", type=int, default=8, help="vehicle ids to test (≤ 25)")
    args = ap.parse_args()
    ids = [f"fals-y25-{c}" for c in string.ascii_lowercase[1 : 1 + args.installations]]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        t0 = time.perf_counter()
        model = fit_targets(
            load_rides(_simulate(out, "fit", rides=6, duration_s=20.0)),
            TARGETS,
            options=FitOptions(),
        )
        print(f"fitted in {time.perf_counter() - t0:.0f} s: {[t.method for t in model.targets]}")
        per: dict[str, dict[str, dict]] = {}
        for vid in ids:
            rides = _simulate(
                out, vid, vehicle_id=vid, rides=3, duration_s=30.0, seed=33, track_seed=21,
                track_offset_m=6000.0,
            )  # fmt: skip
            per[vid] = evaluate(model, load_rides(rides))
    print("\n| installation | " + " | ".join(LABELS[t] for t in TARGETS) + " |")
    print("|---|" + "---:|" * len(TARGETS))
    for vid, got in per.items():
        cells = [
            f"{100 * g['cov'][0] / g['cov'][1]:.1f} % ({np.mean(g['pearson']):.3f})"
            for g in (got[t] for t in TARGETS)
        ]
        print(f"| {vid} | " + " | ".join(cells) + " |")
    pooled, spread = [], []
    for t in TARGETS:
        inside = sum(got[t]["cov"][0] for got in per.values())
        total = sum(got[t]["cov"][1] for got in per.values())
        covs = [100 * got[t]["cov"][0] / got[t]["cov"][1] for got in per.values()]
        pooled.append(f"**{100 * inside / total:.1f} %**")
        spread.append(f"{min(covs):.1f}–{max(covs):.1f} % (in 93–97: {_within(covs)})")
    print("| pooled | " + " | ".join(pooled) + " |")
    print("| per installation | " + " | ".join(spread) + " |")


def _within(covs: list[float]) -> str:
    return f"{sum(93.0 <= c <= 97.0 for c in covs)}/{len(covs)}"


if __name__ == "__main__":
    main()
