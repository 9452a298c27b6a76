"""Identification across the speeds a ride runs at (issue 14: the "faster" shift).

``bench_generalise`` fits on six 20 s rides at 40–80 km/h and tests, among others, on rides at
90–120 km/h, outside the fitted band. This fits the same six rides with and without ``--fast``
more 20 s identification rides at 90–120 km/h (the identification line, another stretch and
seed), and scores both models on ``bench_generalise``'s "faster" and "same line" test rides:
Pearson against truth, the ±1.96 σ band's coverage, rides the domain check calls inside.

Run: ``PYTHONPATH=src .venv/bin/python -m bench.bench_speed_range [--fast 3] [--fast-seed 45]``
(~1 min).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

from axlebox.process.fit import fit_targets
from axlebox.process.pipeline import load_rides
from bench.bench_generalise import TARGETS, _simulate, print_table, table_rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", type=int, default=3, help="identification rides at 90-120 km/h")
    ap.add_argument("--fast-seed", type=int, default=45, help="their simulation seed")
    args = ap.parse_args()
    warnings.simplefilter("ignore")  # the domain warnings: counted in the table
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        base = _simulate(out, "fit", rides=6, duration_s=20.0)
        fast = _simulate(
            out,
            "fit-fast",
            rides=args.fast,
            duration_s=20.0,
            seed=args.fast_seed,
            speed_kmh=(90.0, 120.0),
            track_seed=21,
            track_offset_m=3000.0,
        )
        common = {"rides": 3, "duration_s": 30.0, "seed": 33, "track_seed": 21}
        tests = {
            "faster": _simulate(
                out, "faster", speed_kmh=(90.0, 120.0), track_offset_m=6000.0, **common
            ),
            "same line": _simulate(out, "same", track_offset_m=6000.0, **common),
        }
        test_tables = {k: load_rides(v) for k, v in tests.items()}
        for label, paths in (("40–80 km/h", base), (f"+ {args.fast} at 90–120 km/h", base + fast)):
            t0 = time.perf_counter()
            model = fit_targets(load_rides(paths), TARGETS)
            kept = {t.name: t.method for t in model.targets}
            print(f"{label}: fitted in {time.perf_counter() - t0:.0f} s, kept {kept}")
            rows += table_rows(label, model, test_tables)
    print_table(("identification", "test rides", "inside/outside"), rows)


if __name__ == "__main__":
    main()
