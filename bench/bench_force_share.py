"""How much of a wheel's vertical force depends on the suspension it hangs from (issue 14).

The wheel end obeys Q_i = m_u·a_z,i + F_s,i (its inertia plus its primary suspension's force,
F_s,i). The car body is rigid: its bounce, pitch and roll fix three combinations of the four
suspension forces (Newton on the body, seen by the frame IMU, the same for any suspension), but
not the fourth, the warp W = (F_fl − F_fr − F_rl + F_rr)/4, which the track's twist drives
through the springs and dampers — it is what changes when the suspension does. Per shift of
``bench_generalise``'s protocol (its rides, its seeds), on ``ws1_left``:

- ``σ(W)/σ(Q)``: the warp's share of the force's standard deviation;
- ``Pearson(Q − W, Q)``: the ceiling of any estimate blind to the warp — every other term
  exact;
- ``physics, true parameters``: Q from the suspension law of the ride's own vehicle file (coil
  stages, viscous and Lenoir friction damper, :class:`axlebox.vehicle.Suspension`) applied to
  the relative motion measured by the accelerometers and the gyro (the ``narx`` integrators,
  0.3 Hz), without any fit.

F_s,i is taken as Q_i − m_u·a_z,i with the recorded (miscalibrated, noisy) accelerations.

Run: ``.venv/bin/python -m bench.bench_force_share``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from axlebox.ingest import RideTable
from axlebox.process.measured import recorded_vehicle
from axlebox.process.miso import FRAME_CHANNELS, corner_motion, corner_spec
from axlebox.process.pipeline import load_rides
from axlebox.process.tables import filled
from axlebox.signals import AXLEBOXES
from axlebox.vehicle import G, Vehicle
from bench.bench_generalise import _simulate, shifts

WHEELS = ("ws1_left", "ws1_right", "ws2_left", "ws2_right")  # above AXLEBOXES fl, fr, rl, rr
CHANNELS = (*(f"{c}.acc.z" for c in AXLEBOXES), *FRAME_CHANNELS)
WARP = np.array([1.0, -1.0, -1.0, 1.0]) / 4


def _physics(table: RideTable, vehicle: Vehicle) -> np.ndarray:
    """Q of ws1_left from the suspension law with the vehicle's own parameters."""
    spec = corner_spec(CHANNELS, vehicle, kinds=("rel_vel",), lags=0, highpass_hz=0.3)
    x = np.column_stack([filled(table, c)[0] for c in CHANNELS])
    dv, dd = corner_motion(x - x.mean(axis=0), spec, fs=table.rate_hz)
    s = vehicle.suspension
    d = s.spring_deflection(vehicle.car_body.mass * G / 4) + dd[:, 0]
    f_k = s.vertical_stiffness * d + s.second_stage_stiffness * np.maximum(
        d - s.second_stage_deflection, 0.0
    )
    f_s = f_k + s.vertical_damping * dv[:, 0]
    f_s += s.friction_coefficient * np.abs(f_k) * np.tanh(dv[:, 0] / s.friction_velocity)
    a_z = filled(table, "axlebox_fl.acc.z")[0]
    return np.asarray(vehicle.wheel_end_mass * a_z + f_s)


def shares(tables: list[RideTable]) -> tuple[float, float, float]:
    """Mean over the rides: σ(W)/σ(Q), Pearson(Q − W, Q), Pearson(physics, Q)."""
    out = []
    for t in tables:
        vehicle = recorded_vehicle(t)
        assert vehicle is not None, "the simulator records its vehicle"
        q = np.array([filled(t, f"truth.{w}.force.z")[0] for w in WHEELS])
        a = np.array([filled(t, f"{c}.acc.z")[0] for c in AXLEBOXES])
        ok = np.logical_and.reduce(
            [filled(t, c)[1] for c in (*CHANNELS, *(f"truth.{w}.force.z" for w in WHEELS))]
        )
        warp = WARP @ (q - vehicle.wheel_end_mass * a)
        phys = _physics(t, vehicle)
        out.append(
            (
                np.std(warp[ok]) / np.std(q[0, ok]),
                np.corrcoef(q[0, ok] - warp[ok], q[0, ok])[0, 1],
                np.corrcoef(phys[ok], q[0, ok])[0, 1],
            )
        )
    m = np.mean(out, axis=0)
    return float(m[0]), float(m[1]), float(m[2])


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        rides = {"identification rides": _simulate(out, "fit", rides=6, duration_s=20.0)}
        rides |= shifts(out, rides=3, duration_s=30.0)
        print("| rides | σ(W)/σ(Q) | Pearson(Q − W, Q) | physics, true parameters |")
        print("|---|---:|---:|---:|")
        for name, paths in rides.items():
            w, blind, phys = shares(load_rides(paths))
            print(f"| {name} | {w:.2f} | {blind:.3f} | {phys:.3f} |")


if __name__ == "__main__":
    main()
