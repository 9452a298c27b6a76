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
