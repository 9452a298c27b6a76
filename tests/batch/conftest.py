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
