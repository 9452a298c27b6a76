"""The fixtures every test package shares."""

import pytest

from tests.fast_fit import FAST


@pytest.fixture(scope="session")
def demo_fleet(tmp_path_factory):
    """The demo pipeline once per test session (per xdist worker): six 12 s identification
    rides, one 30 s test ride on another line, fitted with the small search
    (:data:`tests.fast_fit.FAST`), reconstructed. Tests read it and never write into it."""
    from axlebox.demo import run_demo

    return run_demo(
        tmp_path_factory.mktemp("demo-fleet"),
        seed=0,
        train_rides=6,
        train_duration_s=12.0,
        test_rides=1,
        test_duration_s=30.0,
        options=FAST,
    )
