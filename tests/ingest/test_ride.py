"""read_ride / ingest_file end to end: encodings, real bags, Parquet contract, atomic writes."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from axlebox.errors import DataError
from axlebox.ingest import (
    METADATA_KEY,
    NoSignalsError,
    NotMcapError,
    RideTable,
    decode_file,
    ingest_file,
    read_ride,
    read_ride_table,
    write_ride_table,
)

from .conftest import (
    KINDS,
    SHARED,
    Msg,
    _encoder,
    make_messages,
    requires_shared,
    write_json,
    write_protobuf,
    write_ros2,
)

SHARED_FILES = sorted(
    [*(SHARED / "mcap-rosbag2").rglob("*.mcap"), *(SHARED / "mcap-rosbags-rs").rglob("*.mcap")]
)

SIM_SIGNALS = {
    *(f"axlebox_{p}.acc.{a}" for p in ("fl", "fr", "rl", "rr") for a in "xyz"),
    *(f"frame.{q}.{a}" for q in ("acc", "gyro") for a in "xyz"),
    "vehicle.speed",
    *(f"ws1_{s}.strain.{g}" for s in ("left", "right") for g in ("a1", "b1", "a2", "b2")),
    *(
        f"truth.{w}.force.{a}"
        for w in ("ws1_left", "ws1_right", "ws2_left", "ws2_right")
        for a in "xyz"
    ),
    *(
        f"truth.{w}.irr.{a}"
        for w in ("ws1_left", "ws1_right", "ws2_left", "ws2_right")
        for a in "yz"
    ),
    "truth.distance",
}


@pytest.fixture(scope="module")
def ride(ros2_ride: Path) -> RideTable:
    return read_ride(ros2_ride)


@requires_shared
def test_shared_data_has_the_files_the_readme_lists() -> None:
    assert len(SHARED_FILES) == 8


@requires_shared
@pytest.mark.parametrize("path", SHARED_FILES, ids=[p.name for p in SHARED_FILES])
def test_every_shared_bag_reads_without_error(path: Path) -> None:
    if path.name != "test_bag_mcap.mcap":  # rosbag2 bags: strings, logs, test types
        # nothing to ingest: refused, naming every topic with messages and its type
        unmapped = decode_file(path).unmapped
        assert unmapped
        listing = ", ".join(f"{u.topic} ({u.schema_name})" for u in unmapped)
        with pytest.raises(NoSignalsError) as caught:
            read_ride(path, strict=True)
        assert str(caught.value) == f"{path}: no topic matched a signal rule; unmapped: {listing}"
        return
    ride = read_ride(path, strict=True)
    rep = ride.report
    assert not any(p["kind"].endswith("Error") for p in rep["problems"])
    assert rep["unmapped_topics"] and len(ride.signals) > 0


@requires_shared
def test_shared_bag_counts_match_their_metadata() -> None:
    counts = {
        "cdr_test_0.mcap": 7,
        "talker.mcap": 20,
        "multiple_files_0.mcap": 1324,
        "multiple_files_1.mcap": 1324,
        "multiple_files_2.mcap": 529,
        "only_topics.mcap": 7,
        "test_bag_for_seek_0.mcap": 5,
    }
    for path in SHARED_FILES:
        if path.name in counts:
            decoded = decode_file(path)
            assert sum(u.messages for u in decoded.unmapped) == counts[path.name]
            assert sum(decoded.topic_counts.values()) == counts[path.name]


@requires_shared
def test_rosbags_rs_imu_values_as_in_its_readme() -> None:
    ride = read_ride(SHARED / "mcap-rosbags-rs" / "test_bag_mcap.mcap")
    rep = ride.report["channels"]["/test/sensor_msgs/imu"]
    assert rep["samples"] == 2 and rep["first_time"] == 1749315324953324032
    assert rep["last_time"] == 1749315325013542912
    for name, value in (
        ("acc.x", 0.1),
        ("acc.y", 0.2),
        ("acc.z", 9.8),
        ("gyro.x", 0.01),
        ("gyro.y", 0.02),
        ("gyro.z", 0.03),
    ):
        sig = ride.signals[f"test.sensor_msgs.{name}"]
        ok = ride.valid[f"test.sensor_msgs.{name}"]
        assert ok.sum() >= 9
        np.testing.assert_allclose(sig[ok], value, rtol=0, atol=1e-15)
    assert len(ride.report["unmapped_topics"]) > 30


def test_simulator_topics_need_no_configuration(ride: RideTable) -> None:
    assert set(ride.signals) == SIM_SIGNALS | {"diagnostics.cpu"}
    assert ride.units["axlebox_fl.acc.z"] == "m/s^2"
    assert ride.units["frame.gyro.x"] == "rad/s"
    assert ride.units["ws1_left.strain.a1"] == "1"
    assert ride.units["truth.ws1_left.force.z"] == "N"
    assert ride.units["truth.ws2_right.irr.z"] == "m"
    assert ride.units["vehicle.speed"] == "m/s"
    assert ride.report["unmapped_topics"] == [] and ride.report["problems"] == []


def test_grid_is_uniform_at_150_hz(ride: RideTable) -> None:
    dt = np.diff(ride.time)
    assert dt.min() >= 6_666_666 and dt.max() <= 6_666_667
    assert ride.rate_hz == 150.0 and len(ride) > 290


def test_values_are_linear_interpolation_of_the_samples(
    ride: RideTable, messages: list[Msg]
) -> None:
    ms = sorted((m for m in messages if m.topic == "/axlebox_rl/imu"), key=lambda m: m.stamp)
    t = np.array([m.stamp for m in ms])
    z = np.array([m.body["linear_acceleration"]["z"] for m in ms])
    sig, ok = ride.signals["axlebox_rl.acc.z"], ride.valid["axlebox_rl.acc.z"]
    t0 = t[0]  # float64 of absolute ns would lose 256 ns
    want = np.interp((ride.time - t0).astype(float), (t - t0).astype(float), z)
    np.testing.assert_allclose(sig[ok], want[ok], rtol=1e-12)
    assert ok.mean() > 0.95 and np.isnan(sig[~ok]).all()


def test_distance_integrates_the_speed(ride: RideTable) -> None:
    assert ride.distance[0] == 0.0
    truth, ok = ride.signals["truth.distance"], ride.valid["truth.distance"]
    # both 20 m/s; the truth starts at the first truth sample, distance at the grid start
    d = ride.distance[ok] - ride.distance[ok][0]
    # the fixture's truth is speed x nominal time, the stamps jitter by 0.2 ms: 20 m/s x 1 ms
    np.testing.assert_allclose(d, truth[ok] - truth[ok][0], atol=0.02)


def test_report_counts_drops_and_jitter(ride: RideTable, messages: list[Msg]) -> None:
    rep = ride.report["channels"]["/axlebox_fl/imu"]
    n = sum(m.topic == "/axlebox_fl/imu" for m in messages)
    assert rep["samples"] == n and rep["dropped"] == 300 - n
    assert 1e-4 < rep["max_jitter_s"] < 2e-3
    assert rep["out_of_order"] == 0 and rep["clock_jumps"] == 0
    assert rep["fast_messages"] == n and rep["slow_messages"] == 0


def test_three_encodings_give_the_same_table(
    tmp_path: Path, messages: list[Msg], ride: RideTable
) -> None:
    for write in (write_protobuf, write_json):
        other = read_ride(write(tmp_path / f"{write.__name__}.mcap", messages))
        assert other.names == ride.names
        np.testing.assert_array_equal(other.time, ride.time)
        for name in ride.names:
            np.testing.assert_array_equal(other.valid[name], ride.valid[name], err_msg=name)
            np.testing.assert_array_equal(other.signals[name], ride.signals[name], err_msg=name)
        slow = [c["slow_messages"] for c in other.report["channels"].values()]
        assert all(s > 0 for s in slow)


def test_fast_and_per_message_paths_agree(ros2_ride: Path, ride: RideTable) -> None:
    slow = read_ride(ros2_ride, fast=False)
    for name in ride.names:
        np.testing.assert_array_equal(slow.signals[name], ride.signals[name], err_msg=name)


def test_time_source_choice(ros2_ride: Path, ride: RideTable) -> None:
    by_log = read_ride(ros2_ride, time_source="log_time")
    assert by_log.meta["time_source"] == "log_time"
    assert by_log.report["channels"]["/frame/imu"]["time_source"] == "log_time"
    assert ride.report["channels"]["/frame/imu"]["time_source"] == "header"
    assert by_log.time[0] > ride.time[0]  # log times are 1-1.5 ms after the stamps


def test_gaps_stay_gaps(tmp_path: Path) -> None:
    msgs = make_messages(1.0, seed=2, drop=0.0, topics={"/frame/imu": ("imu", 150.0)})
    cut = [m for m in msgs if not (0.4e9 < m.stamp - msgs[0].stamp < 0.6e9)]
    ride = read_ride(write_ros2(tmp_path / "gap.mcap", cut), max_gap_s=0.05)
    t = (ride.time - ride.time[0]) * 1e-9
    inside = (t > 0.41) & (t < 0.59)
    assert not ride.valid["frame.acc.z"][inside].any()
    outside = (t < 0.39) | (t > 0.61)
    assert ride.valid["frame.acc.z"][outside].all()
    rep = ride.report["channels"]["/frame/imu"]
    assert 25 <= rep["dropped"] <= 31
    wide = read_ride(tmp_path / "gap.mcap", max_gap_s=0.5)
    assert wide.valid["frame.acc.z"][inside].all()


def test_parquet_contract(tmp_path: Path, ros2_ride: Path, ride: RideTable) -> None:
    out = write_ride_table(ride, tmp_path / "ride.parquet")
    pf = pq.ParquetFile(out)
    schema = pf.schema_arrow
    assert schema.field("time").type == pa.timestamp("ns", "UTC")
    assert schema.field("distance").type == pa.float64()
    assert all(schema.field(n).type == pa.float64() for n in ride.names)
    assert schema.names == ["time", "distance", *sorted(ride.names)]
    assert pf.metadata.row_group(0).column(0).compression == "ZSTD"
    meta = json.loads(schema.metadata[METADATA_KEY])
    for key in (
        "schema",
        "schema_version",
        "software_version",
        "rate_hz",
        "time_source",
        "units",
        "vehicle",
        "ride_id",
        "route_id",
        "ride",
        "vehicle_toml",
        "vehicle_config",
        "source",
        "signals",
        "ingest_report",
    ):
        assert key in meta, key
    assert meta["source"]["sha256"] == hashlib.sha256(ros2_ride.read_bytes()).hexdigest()
    assert meta["vehicle"] == "fals-01" and meta["ride_id"] == "r0001"
    assert meta["ride"]["track_class"] == "fra4" and meta["vehicle_toml"] == "name = 'fals'\n"
    assert meta["vehicle_config"] == {"toml": "name = 'fals'\n"}
    assert meta["units"]["axlebox_fl.acc.z"] == "m/s^2"
    assert schema.field("axlebox_fl.acc.z").metadata[b"unit"] == b"m/s^2"
    table = pq.read_table(out)
    col = table.column("axlebox_fl.acc.z")
    assert col.null_count == int((~ride.valid["axlebox_fl.acc.z"]).sum())
    back = read_ride_table(out)
    assert back.names == ride.names and back.vehicle == "fals-01"
    np.testing.assert_array_equal(back.time, ride.time)
    np.testing.assert_array_equal(back.distance, ride.distance)
    for name in ride.names:
        np.testing.assert_array_equal(back.signals[name], ride.signals[name])
        np.testing.assert_array_equal(back.valid[name], ride.valid[name])
    assert back.report == json.loads(json.dumps(dict(ride.report)))


def test_write_is_atomic(tmp_path: Path, ride: RideTable, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "ride.parquet"
    out.write_bytes(b"old")

    def boom(*args: object, **kwargs: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(DataError, match="cannot write the ride table: disk full"):
        write_ride_table(ride, out)
    assert out.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["ride.parquet"]


def test_ingest_file_writes_one_file_or_nothing(tmp_path: Path, ros2_ride: Path) -> None:
    done = ingest_file(ros2_ride, tmp_path / "out")
    out = done.output
    assert out == tmp_path / "out" / "ride_ros2.parquet" and out.exists()
    assert Path(done) == out and done.rows == len(read_ride_table(out))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(NotMcapError):
        ingest_file(bad, tmp_path / "out2")
    assert not (tmp_path / "out2").exists()


def test_read_ride_table_refuses_other_files(tmp_path: Path) -> None:
    p = tmp_path / "x.parquet"
    pq.write_table(pa.table({"a": [1.0]}), p)
    with pytest.raises(DataError, match="not a ride table"):
        read_ride_table(p)
    (tmp_path / "y.parquet").write_bytes(b"nope")
    with pytest.raises(DataError, match="not a readable Parquet file"):
        read_ride_table(tmp_path / "y.parquet")


def test_unmapped_topics_are_listed(tmp_path: Path) -> None:
    msgs = make_messages(0.2, seed=1, topics={"/frame/imu": ("imu", 150.0)})
    p = write_ros2(tmp_path / "u.mcap", msgs)
    from axlebox.ingest import Mapping

    decoded = decode_file(p, mapping=Mapping(use_defaults=False))
    assert [asdict(u) for u in decoded.unmapped] == [
        {
            "topic": "/frame/imu",
            "schema_name": "sensor_msgs/msg/Imu",
            "message_encoding": "cdr",
            "messages": len(msgs),
        }
    ]
    # nothing maps: refused with the reason (issue 15, item 4), nothing written
    out = tmp_path / "out"
    with pytest.raises(
        NoSignalsError,
        match=r"u\.mcap: no topic matched a signal rule; unmapped: /frame/imu "
        r"\(sensor_msgs/msg/Imu\)$",
    ):
        ingest_file(p, out, mapping=Mapping(use_defaults=False))
    assert not out.exists()


def test_a_mapped_topic_that_gives_no_signal_is_named(tmp_path: Path) -> None:
    """An Imu topic whose covariances mark acceleration and rate as absent in every message
    is mapped and decoded but gives no signal: refused, naming it."""
    msgs = make_messages(0.2, seed=1, topics={"/frame/imu": ("imu", 150.0)})
    for m in msgs:
        m.body["linear_acceleration_covariance"][0] = -1.0
        m.body["angular_velocity_covariance"][0] = -1.0
    p = write_ros2(tmp_path / "absent.mcap", msgs)
    with pytest.raises(
        NoSignalsError, match=r"absent\.mcap: the mapped topics \(/frame/imu\) gave no sample$"
    ):
        read_ride(p)


# -- the simulator's own rides --------------------------------------------------------------
sim = pytest.importorskip("axlebox.sim")


@pytest.fixture(scope="module")
def sim_rides(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("sim")
    return {
        enc: next(iter(sim.simulate_fleet(out / enc, rides=1, duration_s=2.0, encoding=enc)))
        for enc in sim.ENCODINGS
    }


def test_simulator_rides_ingest_in_every_encoding(sim_rides: dict[str, Path]) -> None:
    rides = {enc: read_ride(p) for enc, p in sim_rides.items()}
    ros2 = rides["ros2"]
    assert set(ros2.signals) == SIM_SIGNALS
    assert ros2.report["problems"] == [] and ros2.report["unmapped_topics"] == []
    assert ros2.vehicle == "fals-01" and ros2.ride_id
    assert ros2.meta["vehicle_config"]
    for enc, other in rides.items():
        assert other.names == ros2.names, enc
        for name in ros2.names:
            np.testing.assert_array_equal(
                other.signals[name], ros2.signals[name], err_msg=f"{enc} {name}"
            )
    ok = ros2.valid["truth.distance"] & ros2.valid["vehicle.speed"]
    d = ros2.distance[ok] - ros2.distance[ok][0]
    truth = ros2.signals["truth.distance"][ok] - ros2.signals["truth.distance"][ok][0]
    assert np.max(np.abs(d - truth)) < 0.05 * max(1.0, truth[-1])
    g = ros2.signals["axlebox_fl.acc.z"][ros2.valid["axlebox_fl.acc.z"]]
    assert 5.0 < np.mean(g) < 15.0  # includes gravity


@requires_shared
def test_multiarrays_become_indexed_signals() -> None:
    ride = read_ride(SHARED / "mcap-rosbags-rs" / "test_bag_mcap.mcap")
    for name, want in (
        ("float64_multi_array", [1.11, 2.22, 3.33]),
        ("int32_multi_array", [1.0, 2.0, 3.0]),
        ("uint8_multi_array", [1.0, 2.0, 3.0]),
    ):
        for i, value in enumerate(want):
            sig = f"test.std_msgs.{name}.{i}"
            assert (ride.signals[sig][ride.valid[sig]] == value).all(), sig
        assert f"test.std_msgs.{name}.3" not in ride.signals


def test_memory_is_bounded_by_chunks_not_file_size(tmp_path: Path) -> None:
    """48 MiB of camera-like payload streams through; only the mapped IMU is kept."""
    import tracemalloc

    from mcap.writer import CompressionType, Writer

    from .conftest import KINDS, _encoder

    msgs = make_messages(2.0, seed=5, topics={"/frame/imu": ("imu", 150.0)})
    blob = np.random.default_rng(0).bytes(170 * 1024)
    path = tmp_path / "big.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=CompressionType.NONE)
        w.start("ros2", "test")
        imu = w.register_channel(
            "/frame/imu",
            "cdr",
            w.register_schema(KINDS["imu"][0], "ros2msg", KINDS["imu"][1].encode()),
        )
        cam = w.register_channel(
            "/camera/raw",
            "cdr",
            w.register_schema("my_msgs/msg/Blob", "ros2msg", b"uint8[] data\n"),
        )
        for m in msgs:
            w.add_message(imu, m.log_time, _encoder("imu")(m.body), m.log_time)
            w.add_message(cam, m.log_time, blob, m.log_time)
        w.finish()
    assert path.stat().st_size > 45 * 2**20
    read_ride(path)  # imports, compiled kernels, decoder classes: not part of the streaming
    tracemalloc.start()
    try:
        ride = read_ride(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert ride.report["unmapped_topics"][0]["topic"] == "/camera/raw"
    assert len(ride.signals) == 6
    assert peak < 12 * 2**20, f"peak {peak / 2**20:.1f} MiB"


@pytest.mark.parametrize("first_has_messages", [False, True])
def test_every_channel_of_a_topic_is_merged(tmp_path: Path, first_has_messages: bool) -> None:
    """A recorder restart registers the topic again under a new channel id; the first channel
    may have no messages (before the fix its topic was dropped as "unmapped")."""
    from mcap.writer import Writer

    msgs = make_messages(0.4, seed=5, topics={"/frame/imu": ("imu", 150.0)})
    one = write_ros2(tmp_path / "one.mcap", msgs)
    name, text, _ = KINDS["imu"]
    path = tmp_path / "two.mcap"
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096)
        w.start("ros2", "test")
        sid = w.register_schema(name, "ros2msg", text.encode())
        first = w.register_channel("/frame/imu", "cdr", sid)
        second = w.register_channel("/frame/imu", "cdr", sid)
        half = len(msgs) // 2 if first_has_messages else 0
        for k, m in enumerate(msgs):
            cid = first if k < half else second
            w.add_message(cid, m.log_time, _encoder("imu")(m.body), m.log_time)
        w.finish()
    ride = read_ride(path, strict=True)
    assert ride.report["unmapped_topics"] == []
    assert ride.report["channels"]["/frame/imu"]["samples"] == len(msgs)
    whole = read_ride(one)
    assert set(ride.signals) == set(whole.signals)
    for name_ in whole.signals:
        np.testing.assert_array_equal(ride.signals[name_], whole.signals[name_])
        np.testing.assert_array_equal(ride.valid[name_], whole.valid[name_])
