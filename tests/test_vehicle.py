import math

import pytest

from axlebox.errors import ConfigError
from axlebox.vehicle import G, default_vehicle_toml, load_vehicle, vehicle_from_dict


def test_builtin_wagon_is_an_empty_fals_axle_load():
    v = load_vehicle()
    assert v.geometry.wheel_radius == 0.46
    assert v.geometry.gauge == 1.435
    # 6.4 t per axle, two axles
    assert v.total_mass == pytest.approx(12800.0)
    assert v.static_wheel_load == pytest.approx(12800.0 * G / 4)
    assert v.axle.section_modulus == pytest.approx(math.pi * 0.16**3 / 32)


def test_user_file_overrides_a_subset(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text("[car_body]\nmass = 20000.0\n[axle]\nbore = 0.06\n")
    v = load_vehicle(f)
    assert v.car_body.mass == 20000.0
    assert v.car_body.inertia_roll == load_vehicle().car_body.inertia_roll
    d, di = 0.16, 0.06
    assert v.axle.section_modulus == pytest.approx(math.pi * (d**4 - di**4) / (32 * d))
    assert v.source == str(f)


def test_builtin_text_is_loadable_as_a_user_file(tmp_path):
    f = tmp_path / "copy.toml"
    f.write_text(default_vehicle_toml())
    assert load_vehicle(f).to_dict() == load_vehicle().to_dict()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[car_body\nmass = 1", "not valid TOML"),
        ("[wings]\nspan = 3.0\n", r"unknown section \[wings\]"),
        ("[car_body]\nmas = 3.0\n", "unknown key car_body.mas"),
        ("[car_body]\nmass = -3.0\n", "car_body.mass must be positive, got -3.0"),
        ("[track]\nstiffness = 0\n", "track.stiffness must be positive"),
        ("[car_body]\nmass = 'heavy'\n", "car_body.mass must be a number"),
        ("[geometry]\njournal_half_spacing = 0.5\n", "journals are outboard"),
        ("[axle]\nsection_outboard = 0.3\n", "section_outboard must lie between"),
        ("[axle]\nbore = 0.2\n", "bore must be smaller"),
        ("calibration = 3\n", r"\[calibration\] must be a table"),
        ("[calibration]\nws2_left = [[1, 0], [0, 1]]\n", "unknown key calibration.ws2_left"),
        (
            "[calibration]\nws1_left = [1, 0, 0, 1]\n",
            r"calibration.ws1_left must be a 2x2 matrix \[\[k11, k12\], \[k21, k22\]\]",
        ),
        ("[calibration]\nws1_left = [[1, 0, 0], [0, 1, 0]]\n", "must be a 2x2 matrix"),
        ("[calibration]\nws1_right = [[1, 0], [0, 'one']]\n", "must hold numbers only"),
        ("[calibration]\nws1_right = [[1, 0], [0, true]]\n", "must hold numbers only"),
        ("[calibration]\nws1_left = [[1, 0], [0, nan]]\n", "must hold finite numbers"),
        ("[calibration]\nws1_left = [[inf, 0], [0, 1]]\n", "must hold finite numbers"),
        (
            "[calibration]\nws1_left = [[6e8, 3e8], [1.2e9, 6e8]]\n",
            r"calibration.ws1_left is singular or ill-conditioned \(condition number inf, at most "
            r"1e\+06\): its rows cannot separate the vertical and the lateral force$",
        ),
        (
            "[calibration]\nws1_left = [[6e8, 0], [0, 1e2]]\n",
            r"ill-conditioned \(condition number 6e\+06,",
        ),
    ],
)
def test_bad_vehicle_files(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_vehicle(f)
    assert str(f) in str(err.value)


def test_missing_vehicle_file(tmp_path):
    with pytest.raises(ConfigError, match="vehicle file not found"):
        load_vehicle(tmp_path / "nope.toml")


def test_dict_round_trip_as_stored_in_ride_metadata():
    v = load_vehicle()
    again = vehicle_from_dict(v.to_dict(), source="ride metadata")
    assert again.to_dict() == v.to_dict()
    assert again.source == "ride metadata"


def test_a_calibration_rig_matrix_is_read_and_kept_in_the_ride_metadata(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text("[calibration]\nws1_left = [[6.7e8, 1e6], [3.6e8, -1.8e8]]\n")
    v = load_vehicle(f)
    assert v.calibration.ws1_left == ((6.7e8, 1e6), (3.6e8, -1.8e8))
    assert v.calibration.ws1_right is None
    d = v.to_dict()
    assert d["calibration"] == {"ws1_left": [[6.7e8, 1e6], [3.6e8, -1.8e8]]}
    assert vehicle_from_dict(d, source="ride metadata").calibration == v.calibration
    assert "calibration" not in load_vehicle().to_dict()  # no rig: described as before


def test_the_documented_calibration_is_the_lever_arms(tmp_path):
    """fals.toml's commented [calibration] example is the built-in wagon's own statics."""
    import numpy as np

    from axlebox.process.forces import calibration_matrix

    lines = [ln.removeprefix("# ") for ln in default_vehicle_toml().splitlines()]
    start = lines.index(next(ln for ln in lines if ln.startswith("[calibration]")))
    body = [ln for ln in lines[start + 1 :] if ln.startswith("ws1_")][:2]
    f = tmp_path / "doc.toml"
    f.write_text("[calibration]\n" + "\n".join(body) + "\n")
    rig = load_vehicle(f).calibration
    v = load_vehicle()
    ew = v.axle.youngs_modulus * v.axle.section_modulus
    k = ew * calibration_matrix(v)
    np.testing.assert_allclose(rig.ws1_left, k, rtol=1e-3, atol=1.0)
    np.testing.assert_allclose(rig.ws1_right, np.diag([1.0, -1.0]) @ k, rtol=1e-3, atol=1.0)


# --- built-in wagons and the Y25-like suspension ------------------------------------------


def test_builtin_wagons():
    from axlebox.vehicle import BUILTIN_VEHICLES, builtin_vehicle

    assert BUILTIN_VEHICLES == ("fals", "y25", "y25-loaded")
    assert builtin_vehicle("fals").to_dict() == load_vehicle().to_dict()
    empty, loaded = builtin_vehicle("y25"), builtin_vehicle("y25-loaded")
    assert empty.suspension.has_friction and empty.suspension.has_second_stage
    assert empty.total_mass == pytest.approx(2 * 6400.0)
    assert loaded.total_mass == pytest.approx(2 * 22500.0)  # ~90 t gross on 4 axles
    ratio = loaded.car_body.mass / empty.car_body.mass
    assert loaded.car_body.inertia_pitch / empty.car_body.inertia_pitch == pytest.approx(
        ratio, 0.01
    )
    assert loaded.car_body.inertia_roll / empty.car_body.inertia_roll == pytest.approx(ratio, 0.01)
    # empty: outer coils only at rest, ~15 mm short of the inner ones; loaded: both engaged
    d2 = empty.suspension.second_stage_deflection
    assert 0.010 < d2 - empty.static_deflection < 0.020
    assert loaded.static_deflection > d2
    f = loaded.static_spring_force
    k1, k2 = loaded.suspension.vertical_stiffness, loaded.suspension.second_stage_stiffness
    assert loaded.static_deflection == pytest.approx(d2 + (f - k1 * d2) / (k1 + k2), rel=1e-12)
    assert loaded.contact.creep_lateral == pytest.approx(5e6 * (22.5 / 6.4) ** (2 / 3), 0.01)


def test_builtin_files_load_as_user_files(tmp_path):
    from importlib import resources

    from axlebox.vehicle import builtin_vehicle

    for name in ("y25", "y25-loaded"):
        f = tmp_path / f"{name}.toml"
        f.write_text(resources.files("axlebox").joinpath(f"{name}.toml").read_text())
        assert load_vehicle(f).to_dict() == builtin_vehicle(name).to_dict()


def test_dataclass_defaults_are_the_file_defaults():
    import dataclasses
    import tomllib

    from axlebox.vehicle import Suspension

    file = tomllib.loads(default_vehicle_toml())["suspension"]
    for field in dataclasses.fields(Suspension):
        if field.default is not dataclasses.MISSING:
            assert file[field.name] == field.default


def test_switched_off_structure_is_left_out_of_the_dict():
    from axlebox.vehicle import builtin_vehicle

    linear = load_vehicle().to_dict()["suspension"]
    assert not [k for k in linear if k.startswith(("friction_", "second_stage_"))]
    y25 = builtin_vehicle("y25")
    d = y25.to_dict()
    assert d["suspension"]["friction_coefficient"] == 0.08
    assert vehicle_from_dict(d, source="meta").to_dict() == d
    no_friction = y25.updated({"suspension": {"friction_coefficient": 0.0}})
    assert "friction_velocity" not in no_friction.to_dict()["suspension"]
    assert no_friction.to_dict()["suspension"]["second_stage_stiffness"] == 2.2e6
    assert no_friction.car_body == y25.car_body


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"suspension": {"friction_coefficient": 1.5}}, "friction_coefficient must be below 1"),
        ({"suspension": {"friction_coefficient": -0.1}}, "friction_coefficient must be positive"),
        ({"suspension": {"friction_velocity": 0.0}}, "friction_velocity must be positive"),
        ({"suspension": {"second_stage_deflection": 0.0}}, "second_stage_deflection must be pos"),
        ({"suspension": {"friction": 0.1}}, "unknown key suspension.friction"),
        ({"suspension": 3}, r"\[suspension\] must be a table"),
    ],
)
def test_bad_updates(values, match):
    with pytest.raises(ConfigError, match=match):
        load_vehicle().updated(values)


def test_unknown_builtin_vehicle():
    from axlebox.vehicle import builtin_vehicle

    with pytest.raises(ConfigError, match="unknown built-in vehicle 'y26'; expected one of fals"):
        builtin_vehicle("y26")
