"""Built-in rules and TOML mapping files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from axlebox.errors import ConfigError
from axlebox.ingest import load_mapping, read_ride
from axlebox.ingest.mapping import builtin_rule, default_mapping

from .conftest import make_messages, write_ros2


@pytest.mark.parametrize(
    ("topic", "schema", "names"),
    [
        (
            "/axlebox_fl/imu",
            "sensor_msgs/msg/Imu",
            [
                "axlebox_fl.acc.x",
                "axlebox_fl.acc.y",
                "axlebox_fl.acc.z",
                "axlebox_fl.gyro.x",
                "axlebox_fl.gyro.y",
                "axlebox_fl.gyro.z",
            ],
        ),
        ("/vehicle/speed", "geometry_msgs/msg/TwistStamped", ["vehicle.speed"]),
        (
            "/ws1_left/strain",
            "axlebox_msgs/msg/AxleStrain",
            [
                "ws1_left.strain.a1",
                "ws1_left.strain.b1",
                "ws1_left.strain.a2",
                "ws1_left.strain.b2",
            ],
        ),
        (
            "/ws1_right/bending",
            "axlebox_msgs/msg/AxleBending",
            ["ws1_right.bend.1", "ws1_right.bend.2"],
        ),
        (
            "/truth/ws2_right/contact",
            "geometry_msgs/msg/WrenchStamped",
            ["truth.ws2_right.force.x", "truth.ws2_right.force.y", "truth.ws2_right.force.z"],
        ),
        (
            "/truth/ws1_left/irregularity",
            "axlebox.msgs.Vector3Stamped",
            ["truth.ws1_left.irr.y", "truth.ws1_left.irr.z"],
        ),
        ("/truth/distance", "geometry_msgs/msg/PointStamped", ["truth.distance"]),
        (
            "/frame/wrench",
            "geometry_msgs/msg/WrenchStamped",
            [
                "frame.force.x",
                "frame.force.y",
                "frame.force.z",
                "frame.torque.x",
                "frame.torque.y",
                "frame.torque.z",
            ],
        ),
        ("/bogie/temperature", "std_msgs/msg/Float64", ["bogie.temperature"]),
        (
            "/Odd Topic/Twist",
            "geometry_msgs/msg/Twist",
            [
                "odd_topic.vel.x",
                "odd_topic.vel.y",
                "odd_topic.vel.z",
                "odd_topic.angvel.x",
                "odd_topic.angvel.y",
                "odd_topic.angvel.z",
            ],
        ),
    ],
)
def test_builtin_rules(topic: str, schema: str, names: list[str]) -> None:
    rule = builtin_rule(topic, schema)
    assert rule is not None and [s.name for s in rule.signals] == names


def test_unknown_types_are_not_mapped() -> None:
    assert builtin_rule("/rosout", "rcl_interfaces/msg/Log") is None
    assert default_mapping().resolve("/chatter", "std_msgs/msg/String") is None


MAPPING = """
[mapping]
use_defaults = false
ignore = ["/diagnostics/cpu"]

[[signal]]
topic = "/my_imu"
field = "linear_acceleration.z"
name = "axlebox_fl.acc.z"
from_unit = "g"

[[signal]]
topic = "/my_imu"
field = "angular_velocity.x"
name = "axlebox_fl.gyro.x"
from_unit = "deg/s"
interp = "nearest"

[[signal]]
topic = "/my_strain"
field = "a1"
name = "ws1_left.strain.a1"
from_unit = "µε"
required = true

[[signal]]
topic = "/my_speed"
field = "twist.linear.x"
name = "vehicle.speed"
unit = "m/s"
scale = 0.5
offset = 1.0
"""


def test_mapping_file_maps_and_scales(tmp_path: Path) -> None:
    (tmp_path / "map.toml").write_text(MAPPING, encoding="utf-8")
    mapping = load_mapping(tmp_path / "map.toml")
    assert mapping.require == {"/my_strain"} and not mapping.use_defaults
    msgs = make_messages(
        0.5,
        seed=9,
        drop=0.0,
        jitter_s=0.0,
        topics={
            "/my_imu": ("imu", 150.0),
            "/my_strain": ("strain", 150.0),
            "/my_speed": ("twist", 150.0),
            "/frame/imu": ("imu", 150.0),
        },
    )
    path = write_ros2(tmp_path / "r.mcap", msgs)
    ride = read_ride(path, mapping=tmp_path / "map.toml")
    assert ride.names == (
        "axlebox_fl.acc.z",
        "axlebox_fl.gyro.x",
        "vehicle.speed",
        "ws1_left.strain.a1",
    )
    assert ride.units["axlebox_fl.acc.z"] == "m/s^2" and ride.units["ws1_left.strain.a1"] == "1"
    first = {m.topic: m for m in reversed(msgs)}
    k = 0  # the grid starts at the first sample; jitter 0, so grid point 0 is a sample
    assert ride.signals["axlebox_fl.acc.z"][k] == pytest.approx(
        first["/my_imu"].body["linear_acceleration"]["z"] * 9.80665
    )
    assert ride.signals["axlebox_fl.gyro.x"][k] == pytest.approx(
        first["/my_imu"].body["angular_velocity"]["x"] * math.pi / 180
    )
    assert ride.signals["ws1_left.strain.a1"][k] == pytest.approx(
        first["/my_strain"].body["a1"] * 1e-6
    )
    assert ride.signals["vehicle.speed"][k] == pytest.approx(20.0 * 0.5 + 1.0)
    assert ride.meta["signals"]["axlebox_fl.gyro.x"]["interp"] == "nearest"
    unmapped = {u["topic"] for u in ride.report["unmapped_topics"]}
    assert unmapped == {"/frame/imu"}
    assert np.isfinite(ride.distance).all()


BAD_MAPPINGS = [
    ("[mapping]\nuse_defaults = 3\n", "use_defaults must be true or false"),
    ("[maping]\n", r"unknown tables \['maping'\]"),
    ("[[signal]]\ntopic = '/a'\nfield = 'x'\n", "'name' must be a non-empty string"),
    ("[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'Acc Z'\n", "is not <place>.<quantity>"),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\nfrom_unit = 'furlong'\n",
        "unknown from_unit 'furlong'",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\nfrom_unit = 'g'\nscale = 2.0\n",
        "give from_unit or scale, not both",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\nscale = 'big'\n",
        "scale must be a finite number",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\ninterp = 'cubic'\n",
        "interp must be one of",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\ncolour = 'red'\n",
        r"unknown keys \['colour'\]",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\n[[signal]]\ntopic = '/b'\n"
        "field = 'y'\nname = 'a.b'\n",
        "signal 'a.b' is defined twice",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'x'\nname = 'a.b'\nfrom_unit = 'g'\nunit = 'N'\n",
        "converts to 'm/s\\^2', not 'N'",
    ),
    (
        "[[signal]]\ntopic = '/a'\nfield = 'header.stamp.sec'\nname = 'a.b'\n",
        "is the header stamp, the time every sample is placed at",
    ),
    ("this is = not [toml", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "match"), BAD_MAPPINGS)
def test_bad_mapping_files(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        load_mapping(p)


def test_missing_mapping_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="mapping file not found"):
        load_mapping(tmp_path / "nope.toml")
