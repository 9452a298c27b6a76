"""Fixtures for the sysid tests: simulated records and the DaISy dryer."""

from __future__ import annotations

import numpy as np
import pytest

from ._systems import DATA, Record, simulate_arx, simulate_oe_coloured


@pytest.fixture(scope="session")
def arx_data() -> Record:
    return simulate_arx(4000, seed=11)


@pytest.fixture(scope="session")
def coloured_data() -> Record:
    return simulate_oe_coloured(4000, seed=12, sigma=1.0)


@pytest.fixture(scope="session")
def dryer() -> tuple[np.ndarray, np.ndarray]:
    """DaISy hair dryer (MATLAB dryer2), detrended: (y, u), Ts = 0.08 s."""
    path = DATA / "daisy-farnn" / "dryer.dat"
    if not path.exists():
        pytest.skip(f"reference data not found: {path}")
    d = np.loadtxt(path)
    u, y = d[:, 0], d[:, 1]
    return y - y.mean(), u - u.mean()
