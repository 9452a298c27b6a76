"""Simulator speed: simulated seconds per wall-clock second, dynamics alone and with the write.

Run: ``.venv/bin/python -m bench.bench_sim`` (one process; pin a core with ``taskset -c 0``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from axlebox.sim import RideSpec, load_vehicle, simulate_ride, write_ride
from axlebox.sim.dynamics import integrate, pack_params, static_state


def main() -> None:
    vehicle = load_vehicle()
    # warm the compiled kernels (numba caches to disk; the first call of a process loads them)
    simulate_ride(RideSpec("warm", duration_s=1.0), vehicle)
    print(f"{'case':34s} {'sim s':>7s} {'wall s':>7s} {'x real time':>11s}")
    for speed_kmh in (30.0, 100.0):
        spec = RideSpec("bench", duration_s=20.0, speed_mps=speed_kmh / 3.6, seed=1)
        t0 = time.perf_counter()
        ride = simulate_ride(spec, vehicle)
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            for encoding in ("ros2", "protobuf", "json"):
                t2 = time.perf_counter()
                write_ride(ride, Path(tmp) / f"r-{encoding}.mcap", encoding=encoding)
                t3 = time.perf_counter()
                total = (t1 - t0) + (t3 - t2)
                print(
                    f"{f'20 s at {speed_kmh:.0f} km/h, sim + {encoding} write':34s} "
                    f"{20.0:7.1f} {total:7.2f} {20.0 / total:11.1f}"
                )
        print(
            f"{f'20 s at {speed_kmh:.0f} km/h, simulate_ride only':34s} {20.0:7.1f} "
            f"{t1 - t0:7.2f} {20.0 / (t1 - t0):11.1f}"
        )
    # the RK4 kernel alone (6 kHz, 34 states)
    import numpy as np

    n = 6000 * 20
    zeros = np.zeros((2 * n + 1, 4))
    p, x0 = pack_params(vehicle), static_state(vehicle)
    t0 = time.perf_counter()
    integrate(x0, p, 1 / 6000, zeros, zeros.copy(), np.full(2 * n + 1, 20.0))
    dt = time.perf_counter() - t0
    print(f"{'RK4 kernel, 20 s at 6 kHz':34s} {20.0:7.1f} {dt:7.2f} {20.0 / dt:11.1f}")


if __name__ == "__main__":
    main()
