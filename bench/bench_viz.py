"""Viz benchmark (issue 7): a 1-hour ride with all its series written as one Rerun recording.

Usage::

    .venv/bin/python -m bench.bench_viz [--hours 1] [--repeat 2] [--out DIR]

A synthetic ride table at 150 Hz (540 000 rows for one hour) with the signals of a
reconstruction table: 12 axle-box and 6 frame channels, speed, measured / reconstructed /
true forces and irregularities and 4 strain bridges (41 signals, 2 % of samples in gaps).
Timed: :func:`axlebox.viz.write_recording` with the time series only (``spectra=False``,
the target: under 5 s) and with the spectra as well, best of ``--repeat``: wall time and the
process's CPU time (every thread, Rerun's encoder included: the wall time a free core pair
would give, roughly, on a machine shared with other jobs); file sizes.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path
from types import MappingProxyType

import numpy as np

from axlebox.ingest import RideTable
from axlebox.viz import plan_plots, write_recording

FS = 150.0
T0_NS = 1_767_279_600_000_000_000


def signal_names() -> list[str]:
    names = [f"axlebox_{b}.acc.{a}" for b in ("fl", "fr", "rl", "rr") for a in "xyz"]
    names += [f"frame.acc.{a}" for a in "xyz"] + [f"frame.gyro.{a}" for a in "xyz"]
    names.append("vehicle.speed")
    for side in ("left", "right"):
        for a in "yz":
            names += [f"ws1_{side}.force.{a}", f"recon.ws1_{side}.force.{a}"]
            names += [f"truth.ws1_{side}.force.{a}", f"truth.ws1_{side}.irr.{a}"]
        names.append(f"recon.ws1_{side}.irr.z")
        names += [f"ws1_{side}.strain.a1", f"ws1_{side}.strain.a2"]
    return sorted(names)


def synthetic_ride(hours: float, *, seed: int = 0) -> RideTable:
    """A ride table of ``hours`` at 150 Hz with the signals of :func:`signal_names`."""
    n = round(hours * 3600 * FS)
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    names = signal_names()
    signals, valid, units = {}, {}, {}
    for i, name in enumerate(names):
        x = np.sin(2 * np.pi * (0.5 + 0.1 * i) * t) + 0.3 * rng.standard_normal(n)
        ok = np.ones(n, dtype=bool)
        for start in rng.integers(0, n - 300, size=max(1, n // 15_000)):
            ok[start : start + int(rng.integers(1, 300))] = False
        x[~ok] = np.nan
        signals[name], valid[name] = x, ok
        units[name] = "N" if ".force." in name else "m" if ".irr." in name else "m/s^2"
    return RideTable(
        time=T0_NS + np.round(np.arange(n) * 1e9 / FS).astype(np.int64),
        distance=20.0 * t,
        signals=MappingProxyType(signals),
        valid=MappingProxyType(valid),
        units=MappingProxyType(units),
        rate_hz=FS,
        meta=MappingProxyType({"ride_id": "bench-1h", "vehicle": "fals-01", "source": {}}),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="directory for the .rrd (default tmp)")
    args = ap.parse_args()
    table = synthetic_ride(args.hours)
    plots = plan_plots(table)
    print(
        f"{platform.platform()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs; ride {len(table)} rows x {len(table.signals)} signals "
        f"in {len(plots)} plots ({len(table) * len(table.signals) / 1e6:.1f} M samples)"
    )
    with tempfile.TemporaryDirectory(dir=args.out) as tmp:
        print(f"load average before: {os.getloadavg()[0]:.1f}")
        print("| case | best wall s | its CPU s | M samples/s (wall) | file MB |")
        print("|---|---:|---:|---:|---:|")
        for label, spectra in (
            ("time series, validity, blueprint", False),
            ("… and spectra", True),
        ):
            best, cpu = float("inf"), float("nan")
            size = 0
            for k in range(args.repeat):
                out = Path(tmp) / f"ride-{spectra}-{k}.rrd"
                t0, c0 = time.perf_counter(), time.process_time()
                write_recording(table, out, spectra=spectra)
                wall, used = time.perf_counter() - t0, time.process_time() - c0
                if wall < best:
                    best, cpu = wall, used
                size = out.stat().st_size
                out.unlink()
            rate = len(table) * len(table.signals) / best / 1e6
            print(f"| {label} | {best:.2f} | {cpu:.2f} | {rate:.1f} | {size / 1e6:.0f} |")


if __name__ == "__main__":
    main()
