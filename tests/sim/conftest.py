import pytest

from axlebox.sim import RideSpec, SensorOptions, load_vehicle, simulate_ride


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="session")
def short_ride(vehicle):
    """A 4 s ride at 80 km/h with the default sensor chain."""
    spec = RideSpec("test-r000", duration_s=4.0, speed_mps=80 / 3.6, seed=3)
    return simulate_ride(spec, vehicle, sensors=SensorOptions(drop_rate=0.01))
