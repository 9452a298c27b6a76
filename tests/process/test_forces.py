import math

import numpy as np
import pytest

from axlebox.errors import InputError
from axlebox.process.forces import bending_moment, calibration_matrix, wheel_forces
from axlebox.sim import RideSpec, SensorOptions, simulate_ride
from axlebox.vehicle import G, load_vehicle

V = load_vehicle()
EW = V.axle.youngs_modulus * V.axle.section_modulus


def test_moment_magnitude_removes_rotation_and_bias():
    theta = np.linspace(0, 40 * np.pi, 4001)[:-1]  # 20 whole revolutions
    m_v = 7500.0 + 300 * np.sin(0.37 * theta)
    a = m_v * np.cos(theta) / EW + 3e-6  # bridge offsets
    b = -m_v * np.sin(theta) / EW - 1e-6
    m = bending_moment(
        a, b, youngs_modulus=V.axle.youngs_modulus, section_modulus=V.axle.section_modulus
    )
    np.testing.assert_allclose(m, m_v, rtol=5e-3)


def test_hand_computed_wheel_forces():
    # P = 30 kN, Y_out = 5 kN: M1 = P·u1, M2 = P·d_w − r0·Y_out
    u1, d_w, r0 = 0.125, 0.25, 0.46
    assert V.axle.section_outboard == u1 and V.geometry.wheel_radius == r0
    m1 = np.array([30e3 * u1])
    m2 = np.array([30e3 * d_w - r0 * 5e3])
    az = np.array([G + 2.0])
    left = wheel_forces(m1, m2, az, vehicle=V, side="left")
    right = wheel_forces(m1, m2, az, vehicle=V, side="right")
    assert left.journal[0] == pytest.approx(30e3)
    assert left.lateral[0] == pytest.approx(5e3)
    assert right.lateral[0] == pytest.approx(-5e3)
    assert left.vertical[0] == pytest.approx(30e3 + 550.0 * (G + 2.0))
    np.testing.assert_allclose(calibration_matrix(V) @ [[u1, 0], [d_w, -r0]], np.eye(2), atol=1e-12)


def test_section_modulus_hollow_axle():
    import dataclasses

    hollow = dataclasses.replace(V.axle, bore=0.065)
    assert hollow.section_modulus == pytest.approx(math.pi * (0.16**4 - 0.065**4) / (32 * 0.16))


@pytest.fixture(scope="module", params=[True, False], ids=["noisy", "noise-free"])
def ride(request):
    spec = RideSpec("forces", duration_s=6.0, speed_mps=60 / 3.6, seed=7)
    sensors = SensorOptions(drop_rate=0.0, noise=request.param)
    return simulate_ride(spec, V, sensors=sensors), request.param


@pytest.mark.parametrize("side", ["left", "right"])
def test_forces_from_simulated_strain_match_the_true_contact_forces(ride, side):
    # noise-free, what is left is the lumped-inertia statics and the 150 Hz sampling; the
    # sensor noise (0.5 µε on the bridges, 0.03 m/s² on the accelerometer) costs ~0.02
    ride, noisy = ride
    floor = 0.95 if noisy else 0.985
    s = ride.topic(f"/ws1_{side}/strain").values
    box = "axlebox_fl" if side == "left" else "axlebox_fr"
    az = ride.topic(f"/{box}/imu").values[:, 5]
    kw = {"youngs_modulus": V.axle.youngs_modulus, "section_modulus": V.axle.section_modulus}
    m1 = bending_moment(s[:, 0], s[:, 1], **kw)
    m2 = bending_moment(s[:, 2], s[:, 3], **kw)
    f = wheel_forces(m1, m2, az, vehicle=V, side=side)
    truth = ride.topic(f"/truth/ws1_{side}/contact").values
    assert f.vertical.mean() == pytest.approx(truth[:, 2].mean(), rel=0.01)
    assert np.corrcoef(f.vertical, truth[:, 2])[0, 1] > floor
    assert np.corrcoef(f.lateral, truth[:, 1])[0, 1] > floor
    lp = wheel_forces(m1, m2, az, vehicle=V, side=side, lowpass_hz=20.0, fs=150.0)
    assert lp.vertical.std() < f.vertical.std()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda: bending_moment([1.0, 2.0], [1.0], youngs_modulus=1, section_modulus=1),
            "same shape",
        ),
        (
            lambda: bending_moment(
                np.zeros((2, 2)), np.zeros((2, 2)), youngs_modulus=1, section_modulus=1
            ),
            r"shape \(n_samples,\), got \(2, 2\)",
        ),
        (lambda: bending_moment([np.nan], [0.0], youngs_modulus=1, section_modulus=1), "NaN"),
        (lambda: wheel_forces([1.0], [1.0], [1.0], vehicle=V, side="middle"), "side must be"),
        (lambda: wheel_forces([1.0], [1.0], [1.0, 2.0], vehicle=V, side="left"), "same shape"),
        (
            lambda: wheel_forces(
                [1.0], [1.0], [1.0], vehicle=V, side="left", lowpass_hz=90.0, fs=150.0
            ),
            "lowpass_hz must lie in",
        ),
        (
            lambda: wheel_forces(
                [1.0], [1.0], [1.0], vehicle=V, side="left", calibration=np.eye(3)
            ),
            r"calibration must have shape \(2, 2\)",
        ),
    ],
)
def test_bad_inputs(call, match):
    with pytest.raises(InputError, match=match):
        call()


def test_the_ride_carries_its_vehicle(tmp_path):
    """A wagon with another axle: the forces use the vehicle the ride's metadata names."""
    import dataclasses

    from axlebox.ingest import read_ride
    from axlebox.process.measured import vehicle_of
    from axlebox.sim import write_ride

    heavy = dataclasses.replace(V, axle=dataclasses.replace(V.axle, diameter=0.18))
    ride = simulate_ride(RideSpec("veh", duration_s=2.0), heavy)
    table = read_ride(write_ride(ride, tmp_path / "veh.mcap"))
    assert vehicle_of(table).axle.diameter == 0.18
    assert vehicle_of(table).to_dict() == heavy.to_dict()
