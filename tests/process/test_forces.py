import math

import numpy as np
import pytest

from axlebox.errors import DataError, InputError
from axlebox.process.forces import (
    bending_moment,
    calibration_matrix,
    forces_from_strain,
    section_moment,
    strain_channels,
    wheel_forces,
)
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


# --- the two strain forms: signed section strain ("bend") and rotating bridge pairs ----------

#: journals close to the wheels (d_w = 2 cm): the inboard moment P·d_w − r₀·Y_out crosses zero
#: at ordinary lateral forces (on the built-in Fals, d_w = 25 cm, it never does here)
CLOSE = V.updated({"geometry": {"journal_half_spacing": 0.77}, "axle": {"section_outboard": 0.01}})
QUIET = {"noise": False, "drop_rate": 0.0, "jitter_s": 0.0}


def _both_forms(vehicle):
    spec = RideSpec("forms", duration_s=6.0, speed_mps=80 / 3.6, seed=7)
    return {
        form: simulate_ride(spec, vehicle, sensors=SensorOptions(strain_form=form, **QUIET))
        for form in ("bridge", "bend")
    }


def _forces(ride, vehicle, side, form):
    topic = f"/ws1_{side}/strain" if form == "bridge" else f"/ws1_{side}/bending"
    strain = list(ride.topic(topic).values.T)
    box = "axlebox_fl" if side == "left" else "axlebox_fr"
    az = ride.topic(f"/{box}/imu").values[:, 5]
    return forces_from_strain(strain, az, form=form, vehicle=vehicle, side=side)


def _relative_error(got, want):
    return float(np.max(np.abs(got - want)) / np.max(np.abs(want)))


@pytest.fixture(scope="module")
def crossing():
    return _both_forms(CLOSE)


@pytest.fixture(scope="module")
def ordinary():
    return _both_forms(V)


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_bend_form_is_exact_where_the_inboard_moment_crosses_zero(crossing, side):
    bend2 = crossing["bend"].topic(f"/ws1_{side}/bending").values[:, 1]
    assert bend2.min() < 0 < bend2.max()  # the inboard moment changes sign during the ride
    truth = crossing["bend"].topic(f"/truth/ws1_{side}/contact").values
    exact = _forces(crossing["bend"], CLOSE, side, "bend")
    assert _relative_error(exact.vertical, truth[:, 2]) < 1e-9
    assert _relative_error(exact.lateral, truth[:, 1]) < 1e-9
    # |M₂| folds the negative part up: the lateral force is wrong by the order of itself
    folded = _forces(crossing["bridge"], CLOSE, side, "bridge")
    assert _relative_error(folded.lateral, truth[:, 1]) > 0.3
    assert np.corrcoef(folded.lateral, truth[:, 1])[0, 1] < 0.99


@pytest.mark.parametrize("side", ["left", "right"])
def test_where_both_moments_keep_their_sign_both_forms_agree(ordinary, side):
    bend = ordinary["bend"].topic(f"/ws1_{side}/bending").values
    assert (bend > 0).all()
    truth = ordinary["bend"].topic(f"/truth/ws1_{side}/contact").values
    exact = _forces(ordinary["bend"], V, side, "bend")
    assert _relative_error(exact.vertical, truth[:, 2]) < 1e-9
    assert _relative_error(exact.lateral, truth[:, 1]) < 1e-9
    # the magnitude form differs only by the creep moment M_h and the bridges' offsets removed
    mag = _forces(ordinary["bridge"], V, side, "bridge")
    rms = np.sqrt(np.mean((mag.vertical - exact.vertical) ** 2))
    assert rms < 0.01 * exact.vertical.mean()
    assert np.corrcoef(mag.lateral, exact.lateral)[0, 1] > 0.999


def test_the_two_forms_differ_in_the_strain_topic_only():
    """Same spec, same noise seed: every other topic of the two forms is the same, noise too."""
    spec = RideSpec("forms", duration_s=2.0, speed_mps=20.0, seed=3)
    a, b = (
        simulate_ride(spec, V, sensors=SensorOptions(strain_form=form))
        for form in ("bridge", "bend")
    )
    names_a = {t.name for t in a.topics}
    names_b = {t.name for t in b.topics}
    assert names_a - names_b == {"/ws1_left/strain", "/ws1_right/strain"}
    assert names_b - names_a == {"/ws1_left/bending", "/ws1_right/bending"}
    for name in names_a & names_b:
        np.testing.assert_array_equal(a.topic(name).values, b.topic(name).values)
        np.testing.assert_array_equal(a.topic(name).stamp_ns, b.topic(name).stamp_ns)
    assert b.metadata["axlebox.ride"]["strain_form"] == "bend"


def test_measured_forces_of_a_bend_ride_through_ingest(tmp_path, crossing):
    from axlebox.ingest import read_ride
    from axlebox.process.measured import with_measured_forces
    from axlebox.sim import write_ride

    table = with_measured_forces(read_ride(write_ride(crossing["bend"], tmp_path / "b.mcap")))
    for side in ("left", "right"):
        for ax in "zy":
            got = table.signals[f"ws1_{side}.force.{ax}"]
            assert table.valid[f"ws1_{side}.force.{ax}"].all()
            assert _relative_error(got, table.signals[f"truth.ws1_{side}.force.{ax}"]) < 1e-9


def test_a_mapping_file_maps_a_daq_topic_to_the_bend_form(tmp_path):
    """A DAQ's own topic names, in microstrain: mapped to bend.{1,2}, the forces follow."""
    from axlebox.ingest import read_ride
    from axlebox.process.measured import with_measured_forces
    from axlebox.sim import write_ride

    spec = RideSpec("daq", duration_s=2.0, speed_mps=20.0, seed=3)
    ride = simulate_ride(spec, V, sensors=SensorOptions(strain_form="bend", **QUIET))
    path = write_ride(ride, tmp_path / "daq.mcap")
    mapping = tmp_path / "daq.toml"
    mapping.write_text(
        "".join(
            f'[[signal]]\ntopic = "/ws1_{side}/bending"\nfield = "bend{k}"\n'
            f'name = "ws1_{side}.bend.{k}"\nfrom_unit = "strain"\n\n'
            for side in ("left", "right")
            for k in "12"
        )
    )
    table = with_measured_forces(read_ride(path, mapping=mapping))
    truth = table.signals["truth.ws1_left.force.z"]
    assert _relative_error(table.signals["ws1_left.force.z"], truth) < 1e-9


@pytest.mark.parametrize(
    ("names", "match"),
    [
        (
            ["ws1_left.strain.a1", "ws1_left.strain.b1", "ws1_left.strain.a2"],
            r"^ride r: the ws1_left strain channels are incomplete \(bridge form\): missing "
            r"ws1_left.strain.b2; have ws1_left.strain.a1, ws1_left.strain.b1, "
            r"ws1_left.strain.a2$",
        ),
        (
            ["ws1_left.bend.1"],
            r"^ride r: the ws1_left strain channels are incomplete \(bend form\): missing "
            r"ws1_left.bend.2; have ws1_left.bend.1$",
        ),
        (
            ["ws1_left.strain.a1", "ws1_left.strain.b1", "ws1_left.bend.2"],
            r"^ride r: ws1_left has strain channels of both forms \(ws1_left.strain.a1, "
            r"ws1_left.strain.b1, ws1_left.bend.2\); map one form only",
        ),
    ],
)
def test_incomplete_or_mixed_strain_sets_are_refused(names, match):
    with pytest.raises(DataError, match=match):
        strain_channels(names, "left", where="ride r")


def test_no_strain_at_all_is_no_form():
    assert strain_channels(["axlebox_fl.acc.z"], "left", where="ride r") is None
    assert strain_channels(["ws1_left.bend.1", "ws1_left.bend.2"], "left", where="r") == "bend"
    assert strain_channels(["ws1_left.bend.1"], "right", where="r") is None


def test_a_ride_with_an_incomplete_strain_set_is_one_line(tmp_path):
    """Mapped without b2, the ride's error names the missing channel (not 'no signal')."""
    import dataclasses

    from axlebox.ingest import read_ride
    from axlebox.process.measured import with_measured_forces
    from axlebox.sim import write_ride

    ride = simulate_ride(RideSpec("part", duration_s=1.0), V)
    table = read_ride(write_ride(ride, tmp_path / "part.mcap"))
    keep = {k: v for k, v in table.signals.items() if k != "ws1_right.strain.b2"}
    table = dataclasses.replace(table, signals=keep)
    with pytest.raises(
        DataError,
        match=r"^ride part: the ws1_right strain channels are incomplete \(bridge form\): "
        r"missing ws1_right.strain.b2; ",
    ):
        with_measured_forces(table)


def test_a_calibration_rig_matrix_replaces_the_lever_arms(crossing):
    """K equal to the lever arms' gives the same forces; another K other forces, linearly."""
    ew = CLOSE.axle.youngs_modulus * CLOSE.axle.section_modulus
    c = calibration_matrix(CLOSE)
    rig = {
        "ws1_left": (ew * c).tolist(),
        "ws1_right": (ew * np.diag([1.0, -1.0]) @ c).tolist(),
    }
    same = CLOSE.updated({"calibration": rig})
    assert same.calibration.ws1_left is not None
    for side in ("left", "right"):
        want = _forces(crossing["bend"], CLOSE, side, "bend")
        got = _forces(crossing["bend"], same, side, "bend")
        np.testing.assert_allclose(got.lateral, want.lateral, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(got.vertical, want.vertical, rtol=1e-12)
    scaled = CLOSE.updated({"calibration": {"ws1_left": (1.1 * ew * c).tolist()}})
    want = _forces(crossing["bend"], CLOSE, "left", "bend")
    got = _forces(crossing["bend"], scaled, "left", "bend")
    np.testing.assert_allclose(got.lateral, 1.1 * want.lateral, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(got.journal, 1.1 * want.journal, rtol=1e-12)
    # the right wheel has no matrix of its own: the lever arms
    right = _forces(crossing["bend"], scaled, "right", "bend")
    np.testing.assert_array_equal(
        right.lateral, _forces(crossing["bend"], CLOSE, "right", "bend").lateral
    )


def test_section_moment_keeps_the_sign():
    m = section_moment([-1e-5, 2e-5], youngs_modulus=2e11, section_modulus=1e-4)
    np.testing.assert_allclose(m, [-200.0, 400.0])
    with pytest.raises(InputError, match="NaN"):
        section_moment([np.nan], youngs_modulus=1, section_modulus=1)
    with pytest.raises(InputError, match=r"the bend form needs 2 strain signals"):
        forces_from_strain([[1.0]], [1.0], form="bend", vehicle=V, side="left")
    with pytest.raises(InputError, match=r"strain form must be one of bridge, bend"):
        forces_from_strain([[1.0]], [1.0], form="twist", vehicle=V, side="left")
