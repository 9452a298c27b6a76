"""Fixtures of the export tests: synthetic reconstruction tables with known profiles, and one
small simulated fleet through the whole pipeline (session-scoped: ~20 s)."""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable

import numpy as np
import pytest

from axlebox.ingest import RideTable, read_ride_table
from axlebox.process.demo import run_demo
from axlebox.process.measured import with_measured_forces
from axlebox.process.modelfile import load_model
from axlebox.process.reconstruct import reconstruct_ride
from tests.fast_fit import FAST

RATE = 150.0
T0 = 1_767_258_000_000_000_000  # 2026-01-01T09:00:00Z


def random_profile(seed: int = 0, *, amplitude: float = 1e-3) -> Callable[[np.ndarray], np.ndarray]:
    """A band-limited rail profile z(x), m: sinusoids of 3-150 m wavelength, fixed phases."""
    rng = np.random.default_rng(seed)
    lam = np.exp(rng.uniform(np.log(3.0), np.log(150.0), 60))
    amp = amplitude * (lam / 25.0) ** 0.75 * rng.uniform(0.5, 1.0, lam.size)
    phase = rng.uniform(0, 2 * np.pi, lam.size)

    def z(x: np.ndarray) -> np.ndarray:
        return (amp * np.sin(2 * np.pi * x[:, None] / lam + phase)).sum(axis=1)

    return z


def make_ride(
    profile: Callable[[np.ndarray], np.ndarray],
    *,
    ride_id: str = "veh-1-r000",
    vehicle: str = "veh-1",
    route_id: str | None = "route-a",
    true_start_m: float = 0.0,
    start_error_m: float = 0.0,
    odometry_scale: float = 1.0,
    speed_mps: float = 20.0,
    duration_s: float = 60.0,
    start_ns: int = T0,
    coverage: dict[str, float] | None = None,
    right: Callable[[np.ndarray], np.ndarray] | None = None,
    gaps: slice | None = None,
) -> RideTable:
    """A reconstruction table whose ``recon.ws1_*.irr.z`` are ``profile`` at the true position.

    The recorded ``track_start_m`` is off by ``start_error_m`` and the odometry (``distance``)
    runs ``odometry_scale`` times the true distance.
    """
    n = round(duration_s * RATE)
    t_s = np.arange(n) / RATE
    true_d = speed_mps * t_s
    x = true_start_m + true_d
    left = profile(x)
    rz = (right or profile)(x)
    valid = np.ones(n, bool)
    if gaps is not None:
        valid[gaps] = False
    cov = coverage if coverage is not None else {"D1": 1.0, "D2": 1.0, "D3": 1.0}
    meta = {
        "schema": "axlebox.ride_table",
        "schema_version": 1,
        "rate_hz": RATE,
        "vehicle": vehicle,
        "ride_id": ride_id,
        "route_id": route_id,
        "ride": {
            "ride_id": ride_id,
            "track_start_m": repr(true_start_m + start_error_m),
            "speed_mps": repr(speed_mps),
        },
        "source": {"name": f"{ride_id}.mcap", "sha256": "0" * 64},
        "ingest_report": {
            "problems": [{"kind": "Gap", "message": "2 s without IMU"}] if gaps else [],
            "channels": {"/imu": {"dropped": 3}},
            "truncated": False,
            "chunks_skipped": 0,
            "bytes_lost": 0,
        },
        "reconstruction": {
            "model_sha256": "f" * 64,
            "targets": {"truth.ws1_left.irr.z": "miso", "truth.ws1_right.irr.z": "miso"},
            "observable": {
                "lambda_min_m": 0.3,
                "lambda_max_m": 200.0,
                "coverage": cov,
                "text": "synthetic",
            },
        },
    }
    signals = {
        "recon.ws1_left.irr.z": np.where(valid, left, np.nan),
        "recon.ws1_right.irr.z": np.where(valid, rz, np.nan),
        "vehicle.speed": np.full(n, speed_mps),
    }
    return RideTable(
        time=T0 + (start_ns - T0) + np.round(t_s * 1e9).astype(np.int64),
        distance=true_d * odometry_scale,
        signals=types.MappingProxyType(signals),
        valid=types.MappingProxyType(
            {
                "recon.ws1_left.irr.z": valid,
                "recon.ws1_right.irr.z": valid,
                "vehicle.speed": np.ones(n, bool),
            }
        ),
        units=types.MappingProxyType({k: "m/s" if k == "vehicle.speed" else "m" for k in signals}),
        rate_hz=RATE,
        meta=types.MappingProxyType(meta),
    )


@dataclasses.dataclass(frozen=True)
class Fleet:
    """The simulated fleet: reconstruction tables of every ride (test ride and training rides)."""

    demo: object
    recon: tuple[RideTable, ...]

    def ride(self, index: int) -> RideTable:
        """The reconstruction of ride ``index`` (ids are ``fals-01-<tag>-r<index>``)."""
        (table,) = [t for t in self.recon if str(t.ride_id).endswith(f"-r{index:03d}")]
        return table

    def ride_id(self, index: int) -> str:
        return str(self.ride(index).ride_id)

    def route_id(self, index: int) -> str:
        """The route of ride ``index``: 0-5 ran over one line, the test ride 6 another."""
        return str(self.ride(index).meta["route_id"])


@pytest.fixture(scope="session")
def fleet(tmp_path_factory) -> Fleet:
    out = tmp_path_factory.mktemp("fleet")
    demo = run_demo(
        out,
        seed=0,
        train_rides=6,
        train_duration_s=12.0,
        test_rides=1,
        test_duration_s=30.0,
        options=FAST,
    )
    model = load_model(demo.model)
    tables = [read_ride_table(p) for p in demo.reconstructions]
    tables += [
        reconstruct_ride(with_measured_forces(read_ride_table(p)), model) for p in demo.tables[:-1]
    ]
    return Fleet(demo, tuple(tables))
