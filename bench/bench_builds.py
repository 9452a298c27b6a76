"""One model per load state, or one for both (issue 14: the "loaded" shift).

``bench_generalise``'s protocol: six 20 s identification rides of the empty Y25 wagon (its
seeds), six of the same wagon loaded (seed 22), and its test rides of the "same line" (empty)
and "loaded" shifts (three 30 s rides each). Default fits on the empty rides, on the loaded
rides and on both; per model and test shift, every target: Pearson, the ±1.96 σ band's
coverage and the rides the domain check calls inside.

Run: ``.venv/bin/python -m bench.bench_builds``
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np

from axlebox.process.fit import FitOptions, fit_targets
from axlebox.process.pipeline import load_rides
from axlebox.vehicle import builtin_vehicle
from bench.bench_generalise import LABELS, TARGETS, _simulate, evaluate, shifts


def main() -> None:
    warnings.simplefilter("ignore")  # the domain warnings: counted in the table
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        empty = load_rides(_simulate(out, "fit", rides=6, duration_s=20.0))
        loaded = load_rides(
            _simulate(
                out,
                "fit-loaded",
                vehicle=builtin_vehicle("y25-loaded"),
                rides=6,
                duration_s=20.0,
                seed=22,
            )
        )
        tests = shifts(out, rides=3, duration_s=30.0)
        tests = {k: load_rides(tests[k]) for k in ("same line", "loaded")}
        print("| model fitted on | test rides | target | Pearson | ±1.96σ coverage | inside |")
        print("|---|---|---|---:|---:|---:|")
        for name, fit in (("empty", empty), ("loaded", loaded), ("both", empty + loaded)):
            model = fit_targets(fit, TARGETS, options=FitOptions())
            for shift, tables in tests.items():
                got = evaluate(model, tables)
                for t in TARGETS:
                    g = got[t]
                    cov = 100 * g["cov"][0] / g["cov"][1] if g["cov"][1] else float("nan")
                    r = float(np.mean(g["pearson"]))
                    print(
                        f"| {name} | {shift} | {LABELS[t]} | {r:.3f} | {cov:.1f} % | "
                        f"{g['inside']}/{g['inside'] + g['outside']} |"
                    )


if __name__ == "__main__":
    main()
