"""Fleets for the mismatch test bed: another line, another stretch of a line, and the linear
wagon's rides unchanged by the switched-off Y25 keys."""

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.sim import (
    RideSpec,
    fleet_rides,
    load_vehicle,
    simulate_ride,
    synthesise_track,
    write_ride,
)


def _front_wheel_track(ride):
    """Positions of wheelset 1 along the line, and the left rail's irregularity there."""
    start = float(ride.metadata["axlebox.ride"]["track_start_m"])
    x = start + ride.topic("/truth/distance").values[:, 0]
    return x, ride.topic("/truth/ws1_left/irregularity").values[:, 2]


def test_another_stretch_of_the_same_line():
    kwargs = {"rides": 1, "seed": 2, "duration_s": 2.0, "speed_kmh": (60.0, 60.0)}
    (ride,) = fleet_rides(**kwargs, route_length_m=1500.0, track_offset_m=900.0)
    x, irr = _front_wheel_track(ride)
    assert 900 < x[0] < 1100
    line = synthesise_track(1500.0, seed=2)
    want = np.interp(x, line.x, line.left)
    assert np.corrcoef(irr, want)[0, 1] > 0.995
    # the same stretch of another line (another track seed): same speeds, other geometry
    (other,) = fleet_rides(**kwargs, route_length_m=1500.0, track_offset_m=900.0, track_seed=7)
    x2, irr2 = _front_wheel_track(other)
    np.testing.assert_array_equal(x2, x)
    other_line = synthesise_track(1500.0, seed=7)
    assert np.corrcoef(irr2, np.interp(x, other_line.x, other_line.left))[0, 1] > 0.995
    assert np.abs(irr2 - irr).max() > irr.std()


def test_route_must_cover_the_rides():
    with pytest.raises(InputError, match="route_length_m is 100 m, the rides need"):
        next(fleet_rides(rides=1, duration_s=2.0, route_length_m=100.0))
    with pytest.raises(InputError, match="track_offset_m must be within"):
        next(fleet_rides(rides=1, duration_s=2.0, track_offset_m=-1.0))


def test_switched_off_structure_gives_the_linear_wagons_bytes(tmp_path):
    """μ = 0 and k₂ = 0 are the linear wagon, whatever the other Y25 keys say: same file."""
    linear = load_vehicle()
    off = linear.updated(
        {"suspension": {"friction_velocity": 0.002, "second_stage_deflection": 0.01}}
    )
    assert off.suspension.friction_velocity == 0.002
    spec = RideSpec("off", duration_s=2.0, speed_mps=25.0, seed=8)
    a = write_ride(simulate_ride(spec, linear), tmp_path / "a.mcap").read_bytes()
    b = write_ride(simulate_ride(spec, off), tmp_path / "b.mcap").read_bytes()
    assert a == b
