"""Fixtures: a small synthetic ride (fast) and the demo's real rides and models (once)."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from axlebox.ingest import RideTable

T0_NS = 1_767_279_600_000_000_000  # 2026-01-01 15:00 UTC


def make_ride(
    n: int = 3000, *, rate_hz: float = 150.0, ride_id: str | None = "syn-r001", gap=(100, 150)
) -> RideTable:
    """A ride with measured/reconstructed/truth vertical force, accelerations and speed."""
    rng = np.random.default_rng(7)
    t = np.arange(n) / rate_hz
    force = 30_000 + 2_000 * np.sin(2 * np.pi * 1.3 * t) + 300 * rng.standard_normal(n)
    signals = {
        "ws1_left.force.z": force + 100 * rng.standard_normal(n),
        "recon.ws1_left.force.z": force + 200 * rng.standard_normal(n),
        "truth.ws1_left.force.z": force,
        "axlebox_fl.acc.x": rng.standard_normal(n),
        "axlebox_fl.acc.y": rng.standard_normal(n),
        "axlebox_fl.acc.z": 5 * rng.standard_normal(n),
        "vehicle.speed": np.full(n, 20.0),
    }
    units = {k: ("N" if ".force." in k else "m/s^2") for k in signals}
    units["vehicle.speed"] = "m/s"
    valid = {k: np.ones(n, bool) for k in signals}
    if gap is not None:
        valid["ws1_left.force.z"][gap[0] : gap[1]] = False
        signals["ws1_left.force.z"][gap[0] : gap[1]] = np.nan
    order = sorted(signals)
    return RideTable(
        time=T0_NS + np.round(np.arange(n) * 1e9 / rate_hz).astype(np.int64),
        distance=20.0 * t,
        signals=MappingProxyType({k: signals[k] for k in order}),
        valid=MappingProxyType({k: valid[k] for k in order}),
        units=MappingProxyType({k: units[k] for k in order}),
        rate_hz=rate_hz,
        meta=MappingProxyType(
            {"ride_id": ride_id, "vehicle": "fals-01", "route_id": "line-1", "source": {}}
        ),
    )


@pytest.fixture
def ride() -> RideTable:
    return make_ride()


@pytest.fixture(scope="session")
def demo(demo_fleet):
    """The session's demo pipeline (tests/conftest.py): rides, tables, a multi-channel model,
    reconstructions."""
    return demo_fleet


@pytest.fixture(scope="session")
def siso_model(demo, tmp_path_factory) -> Path:
    """A SISO ARX model of the left vertical force (for the model diagnostics)."""
    from axlebox.process.fit import FitOptions
    from axlebox.process.pipeline import fit_files

    out = tmp_path_factory.mktemp("viz-siso") / "siso.json"
    fit_files(
        demo.tables[:6],
        out,
        targets=["truth.ws1_left.force.z"],
        options=FitOptions(methods=("siso",), structures=("arx",)),
    )
    return out
