"""Reconstruction quality of every method side by side (issue 5), like the paper's Tables 2-3.

Eight 20 s identification/validation rides at 30-100 km/h on one line, four 60 s test rides on
another line at 35-95 km/h, speed varying ±10 % within every ride; sensor noise, drops and
jitter on; forces fitted on the strain-gauge (measured) forces, irregularities on the true
profile; every method scored on the test rides against the simulator's truth.

Run: ``.venv/bin/python -m bench.bench_reconstruct [--quick]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from axlebox.demo import DEMO_TARGETS
from axlebox.ingest import ingest_file
from axlebox.process.fit import FitOptions
from axlebox.process.pipeline import fit_files, reconstruct_files
from axlebox.process.reconstruct import results_table
from axlebox.sim import simulate_fleet

TARGETS = DEMO_TARGETS
METHODS = {
    "miso (default)": FitOptions(methods=("miso",)),
    "fir (naive floor)": FitOptions(methods=("fir",)),
    "siso arx": FitOptions(methods=("siso",), structures=("arx",)),
    "siso oe": FitOptions(methods=("siso",), structures=("oe",)),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer/shorter rides, no OE")
    ap.add_argument("--only", default="", help="run the methods whose label contains this")
    args = ap.parse_args()
    n_train, d_train, n_test, d_test = (6, 12.0, 2, 30.0) if args.quick else (8, 20.0, 4, 60.0)
    methods = dict(METHODS)
    if args.quick:
        methods.pop("siso oe")
    methods = {k: v for k, v in methods.items() if args.only in k}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        train = list(
            simulate_fleet(
                out / "rides",
                rides=n_train,
                seed=11,
                duration_s=d_train,
                speed_kmh=(30, 100),
                speed_variation=0.1,
            )
        )
        test = list(
            simulate_fleet(
                out / "rides",
                rides=n_test,
                seed=12,
                duration_s=d_test,
                speed_kmh=(35, 95),
                speed_variation=0.1,
                first_index=n_train,
            )
        )
        tables = [ingest_file(p, out / "tables").output for p in (*train, *test)]
        rows = []
        for label, opts in methods.items():
            t0 = time.perf_counter()
            model = fit_files(
                tables[:n_train], out / f"{label}.json", targets=TARGETS, options=opts
            )
            t_fit = time.perf_counter() - t0
            t0 = time.perf_counter()
            done = reconstruct_files(tables[n_train:], out / f"{label}.json", out / label)
            t_rec = time.perf_counter() - t0
            scores = [s for d in done for s in d.scores]
            per = {
                t: float(
                    np.mean([s.pearson for s in scores if s.target == t.removeprefix("truth.")])
                )
                for t in TARGETS
            }
            rows.append((label, per, t_fit, t_rec, model))
            print(results_table(scores, title=f"{label}: test rides, Pearson vs truth"))
            for t in model.targets:
                print(f"   {t.name}: {t.validation.get('structure', t.method)}")
            print(f"   fit {t_fit:.1f} s, reconstruct {t_rec:.2f} s\n", flush=True)
    print(
        "| method | vertical force L/R | lateral force L/R | vertical irregularity D1 L/R | fit s |"
    )
    print("|---|---|---|---|---:|")
    for label, per, t_fit, _, _ in rows:

        def pair(a: str, b: str, p: dict[str, float] = per) -> str:
            return f"{100 * p[a]:.1f} / {100 * p[b]:.1f}"

        print(
            f"| {label} | {pair('ws1_left.force.z', 'ws1_right.force.z')} | "
            f"{pair('ws1_left.force.y', 'ws1_right.force.y')} | "
            f"{pair('truth.ws1_left.irr.z', 'truth.ws1_right.irr.z')} | {t_fit:.0f} |"
        )


if __name__ == "__main__":
    main()
