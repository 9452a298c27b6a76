"""Every encoding round-trips through mcap's own reader and decoder factories."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from axlebox.errors import InputError
from axlebox.sim import RideSpec, SensorOptions, simulate_ride, write_ride
from axlebox.sim.mcap_out import _rows
from axlebox.sim.messages import KINDS


def _get(msg, path):
    """Field ``a.b[3]`` of a decoded message (ROS/protobuf object or JSON dict)."""
    node = msg
    for part in path.split("."):
        name, _, index = part.partition("[")
        node = node[name] if isinstance(node, dict) else getattr(node, name)
        if index:
            node = node[int(index[:-1])]
    return node


def _read(path, encoding):
    factories = {"ros2": [Ros2Decoders()], "protobuf": [ProtobufDecoders()], "json": []}[encoding]
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=factories)
        summary = reader.get_summary()
        if encoding == "json":
            items = ((ch, m, json.loads(m.data)) for _, ch, m in reader.iter_messages())
        else:
            items = ((ch, m, d) for _, ch, m, d in reader.iter_decoded_messages())
        for channel, message, decoded in items:
            out.setdefault(channel.topic, []).append((message, decoded))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return out, summary, meta


@pytest.mark.parametrize("encoding", ["ros2", "protobuf", "json"])
def test_round_trip_gives_identical_values(tmp_path, short_ride, encoding):
    path = write_ride(short_ride, tmp_path / f"ride-{encoding}.mcap", encoding=encoding)
    got, summary, meta = _read(path, encoding)
    assert set(got) == {t.name for t in short_ride.topics}
    for topic in short_ride.topics:
        kind = "imu" if topic.kind == "accel" else topic.kind
        rows = _rows(topic, short_ride, np.arange(topic.log_ns.size))
        messages = got[topic.name]
        assert len(messages) == rows.shape[0]
        decoded = np.array([[float(_get(d, f)) for f in KINDS[kind].fields] for _, d in messages])
        np.testing.assert_array_equal(decoded, rows)
        stamps = np.array(
            [
                _get(d, "header.stamp.sec") * 10**9 + _get(d, "header.stamp.nanosec")
                for _, d in messages
            ]
        )
        np.testing.assert_array_equal(stamps, topic.stamp_ns)
        np.testing.assert_array_equal([m.log_time for m, _ in messages], topic.log_ns)
        assert {_get(d, "header.frame_id") for _, d in messages} == {topic.frame_id}
    assert summary is not None and summary.statistics.message_count == sum(
        len(v) for v in got.values()
    )
    assert meta["axlebox.ride"]["ride_id"] == short_ride.spec.ride_id
    assert json.loads(meta["axlebox.vehicle"]["json"])["geometry"]["wheel_radius"] == 0.46


def test_ros2_schemas_are_standard_types(tmp_path, short_ride):
    path = write_ride(short_ride, tmp_path / "r.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    names = {s.name for s in summary.schemas.values()}
    assert {
        "sensor_msgs/msg/Imu",
        "geometry_msgs/msg/TwistStamped",
        "geometry_msgs/msg/WrenchStamped",
        "geometry_msgs/msg/Vector3Stamped",
        "geometry_msgs/msg/PointStamped",
        "axlebox_msgs/msg/AxleStrain",
    } == names
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}


def test_channel_rates(tmp_path, vehicle):
    spec = RideSpec("rates", duration_s=4.0, speed_mps=20.0)
    ride = simulate_ride(spec, vehicle, sensors=SensorOptions(drop_rate=0.0, jitter_s=0.0))
    got, _, _ = _read(write_ride(ride, tmp_path / "r.mcap"), "ros2")
    assert len(got["/axlebox_fl/imu"]) == 600
    assert len(got["/frame/imu"]) == 600
    assert len(got["/ws1_left/strain"]) == 600
    assert len(got["/truth/ws2_right/contact"]) == 600
    assert len(got["/vehicle/speed"]) == 40
    stamps = ride.topic("/axlebox_fl/imu").stamp_ns
    np.testing.assert_array_equal(np.diff(stamps) % 6666666, np.diff(stamps) % 6666666)
    assert np.abs(np.diff(stamps) - 1e9 / 150).max() <= 1  # exactly on the 150 Hz grid


def test_same_seed_gives_identical_bytes(tmp_path, vehicle):
    spec = RideSpec("same", duration_s=2.0, speed_mps=20.0, seed=9)
    a = write_ride(simulate_ride(spec, vehicle), tmp_path / "a.mcap").read_bytes()
    b = write_ride(simulate_ride(spec, vehicle), tmp_path / "b.mcap").read_bytes()
    other = RideSpec("same", duration_s=2.0, speed_mps=20.0, seed=10)
    c = write_ride(simulate_ride(other, vehicle), tmp_path / "c.mcap").read_bytes()
    assert a == b
    assert a != c


def test_drops_and_jitter_do_what_they_say(vehicle):
    spec = RideSpec("spoilt", duration_s=10.0, speed_mps=20.0, seed=1)
    opts = SensorOptions(drop_rate=0.2, jitter_s=1e-3)
    ride = simulate_ride(spec, vehicle, sensors=opts)
    n = 1500
    grid = spec.start_time_ns + np.round(np.arange(n) * 1e9 / 150).astype(np.int64)
    for name in ("/axlebox_fl/imu", "/frame/imu", "/ws1_right/strain"):
        t = ride.topic(name)
        kept = t.stamp_ns.size
        assert abs(kept - 0.8 * n) < 4 * np.sqrt(n * 0.2 * 0.8)  # binomial, 4 sigma
        idx = np.round((t.stamp_ns - spec.start_time_ns) * 150 / 1e9).astype(int)
        jitter = (t.stamp_ns - grid[idx]) / 1e9
        assert np.std(jitter) == pytest.approx(1e-3, rel=0.1)
        assert np.all(t.log_ns >= t.stamp_ns - 5_000_000)
    for name in ("/truth/ws1_left/contact", "/truth/distance"):
        np.testing.assert_array_equal(ride.topic(name).stamp_ns, grid)


def test_unknown_encoding_is_refused(tmp_path, short_ride):
    with pytest.raises(InputError, match="encoding must be one of ros2, protobuf, json"):
        write_ride(short_ride, tmp_path / "x.mcap", encoding="cbor")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("encoding", ["ros2", "protobuf", "json"])
def test_payloads_encoded_window_by_window_give_the_same_file(
    tmp_path, monkeypatch, short_ride, encoding
):
    """The writer encodes a window of messages at a time (so a shift-long ride's payloads are
    never all held); where the windows fall must not change a byte, and the file stays in
    log-time order across them (the ride's latencies put topics out of step)."""
    from axlebox.sim import mcap_out

    monkeypatch.setattr(mcap_out, "WINDOW_MESSAGES", 1 << 40)
    whole = write_ride(short_ride, tmp_path / "whole.mcap", encoding=encoding).read_bytes()
    monkeypatch.setattr(mcap_out, "WINDOW_MESSAGES", 97)
    path = write_ride(short_ride, tmp_path / "windows.mcap", encoding=encoding)
    assert path.read_bytes() == whole
    with open(path, "rb") as f:
        log = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert len(log) == sum(t.log_ns.size for t in short_ride.topics)
    assert np.all(np.diff(log) >= 0)
