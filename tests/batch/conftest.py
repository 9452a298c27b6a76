"""Fixtures for the batch tests: a few short simulated rides, a model, corrupt copies.

Everything is made by the project's own writers (``axlebox.sim``, ``fit_files``) once per
session; each test gets its own copy of the logs.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

RIDES = 4
DURATION_S = 5.0


@pytest.fixture(scope="session")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Good rides, a model file and a second model file with other bytes (so another hash)."""
    from axlebox.process.pipeline import fit_files
    from axlebox.sim import simulate_fleet

    base = tmp_path_factory.mktemp("fleet")
    rides = list(simulate_fleet(base / "rides", rides=RIDES, seed=3, duration_s=DURATION_S))
    model = base / "model.json"
    fit_files(rides, model, targets=["ws1_left.force.z", "ws1_left.force.y"])
    other = base / "model-b.json"
    other.write_text(json.dumps(json.loads(model.read_text()), separators=(",", ":")))
    return {"rides": base / "rides", "model": model, "model_b": other}


def corrupt_copies(src: Path, dest: Path) -> list[Path]:
    """A non-MCAP file and a copy with bytes overwritten mid-file (a corrupt record)."""
    dest.mkdir(parents=True, exist_ok=True)
    junk = dest / "junk.mcap"
    junk.write_bytes(b"this is not an MCAP file\n" * 10)
    over = dest / "overwritten.mcap"
    data = bytearray(src.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 4096] = b"\xff" * 4096
    over.write_bytes(bytes(data))
    return [junk, over]


@pytest.fixture
def logs(fleet: dict[str, Path], tmp_path: Path) -> Path:
    """A log directory: the good rides in ``day/`` and two corrupt ones in ``day/bad/``."""
    day = tmp_path / "logs" / "day"
    shutil.copytree(fleet["rides"], day)
    corrupt_copies(next(iter(sorted(day.glob("*.mcap")))), day / "bad")
    return tmp_path / "logs"


@pytest.fixture
def tree() -> Callable[[Path], dict[str, bytes]]:
    """Every output file under ``rides/``, ``datasets/``, ``viz/`` → its bytes."""

    def read(out: Path) -> dict[str, bytes]:
        files = {}
        for sub in ("rides", "datasets", "viz"):
            for p in sorted((out / sub).rglob("*")):
                if p.is_file():
                    files[p.relative_to(out).as_posix()] = p.read_bytes()
        return files

    return read


def recorded_ride_id(log: Path) -> str:
    """The ride id in a simulated log's ``axlebox.ride`` metadata."""
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        (md,) = [m for m in make_reader(f).iter_metadata() if m.name == "axlebox.ride"]
    return str(md.metadata["ride_id"])


def same_id_other_content(log: Path, dest: Path, *, days: int = 0) -> Path:
    """Another ride (other seed) under the ride id and file name of ``log``, ``days`` later.

    The simulator gives every other ride another id; a fleet's logger need not, so the batch
    must cope with a reused id.
    """
    import dataclasses

    from axlebox.sim import fleet_specs, load_vehicle, simulate_ride, write_ride

    (spec,) = fleet_specs(rides=1, seed=11, duration_s=3.0, speed_kmh=(30.0, 100.0))
    spec = dataclasses.replace(
        spec,
        ride_id=recorded_ride_id(log),
        start_time_ns=spec.start_time_ns + days * 86_400 * 10**9,
    )
    return write_ride(simulate_ride(spec, load_vehicle()), dest / log.name)
