"""The vectorised CDR path returns exactly what mcap-ros2-support's decoder returns."""

from __future__ import annotations

import hashlib
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import NonSeekingReader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory

from axlebox.ingest import decode_file
from axlebox.ingest.cdr_fast import compile_program, decode_batch, decode_into
from axlebox.ingest.decoders import field_getter
from axlebox.ingest.mapping import Mapping, SignalSpec
from axlebox.ingest.ros2msg import leaf_fields, parse_ros2msg

from .conftest import (
    KINDS,
    SHARED,
    cdr_be_imu,
    imu_floats,
    make_messages,
    requires_shared,
    write_ros1_imu,
    write_ros2,
)

ROSBAGS_RS = SHARED / "mcap-rosbags-rs" / "test_bag_mcap.mcap"


def reference(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """topic -> [(log_time, decoded message)] in file order, by mcap + mcap-ros2-support."""
    out: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            out[channel.topic].append((message.log_time, decoded))
    return out


def assert_equal_to_reference(path: Path, mapping: Mapping | None = None) -> int:
    """Every decoded field and stamp equals the reference decoder's; returns fields checked."""
    decoded = decode_file(path, mapping=mapping)
    assert decoded.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    ref = reference(path)
    checked = 0
    for topic, ch in decoded.channels.items():
        msgs = ref[topic]
        assert len(ch) == len(msgs), topic
        assert ch.slow_messages == 0 and ch.fast_messages == len(msgs), topic
        np.testing.assert_array_equal(ch.log_time, [t for t, _ in msgs])
        if ch.header_time is not None:
            want = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in msgs]
            np.testing.assert_array_equal(ch.header_time, want)
        for path_, values in ch.fields.items():
            get = field_getter(path_)
            np.testing.assert_array_equal(values, [get(m) for _, m in msgs], err_msg=path_)
            checked += len(msgs)
    return checked


@pytest.mark.parametrize(
    ("compression", "chunked", "indexed"),
    [
        ("zstd", True, True),
        ("lz4", True, False),
        ("none", True, True),
        ("none", False, False),
        ("zstd", False, True),
        ("lz4", True, True),
    ],
)
def test_fast_path_equals_reference(
    tmp_path: Path, compression: str, chunked: bool, indexed: bool
) -> None:
    msgs = make_messages(0.6, seed=len(compression) + 10 * chunked + 100 * indexed)
    path = write_ros2(
        tmp_path / "r.mcap",
        msgs,
        compression=compression,
        chunked=chunked,
        indexed=indexed,
        chunk_size=16 * 1024,
    )
    assert assert_equal_to_reference(path) > 5000


def test_every_imu_field_equals_reference(tmp_path: Path) -> None:
    """All 40 float64 of Imu (not only the mapped ones), across frame_id lengths 0..22."""
    msgs = make_messages(0.5, seed=7, topics={"/axlebox_fl/imu": ("imu", 150.0)})
    path = write_ros2(tmp_path / "imu.mcap", msgs, compression="none")
    name, text, _ = KINDS["imu"]
    every = [f for f, _ in leaf_fields(parse_ros2msg(name, text), name)]
    specs = tuple(SignalSpec(f"x.f{i}", f) for i, f in enumerate(every))
    mapping = Mapping({"/axlebox_fl/imu": specs}, use_defaults=False)  # type: ignore[arg-type]
    # the two stamp fields become header_time, checked separately
    assert assert_equal_to_reference(path, mapping) == len(msgs) * (len(every) - 2)


@requires_shared
def test_rosbags_rs_bag_every_fixed_layout_type() -> None:
    """94 types written by another program: every numeric leaf of each fixed-layout type."""
    ref = reference(ROSBAGS_RS)
    with open(ROSBAGS_RS, "rb") as f:
        summary = NonSeekingReader(f)
        schemas = {}
        for _s, ch, _m in summary.iter_messages():
            schemas[ch.topic] = _s
    topics: dict[str, tuple[SignalSpec, ...]] = {}
    for topic, schema in schemas.items():
        defs = parse_ros2msg(schema.name, schema.data.decode())
        leaves = [f for f, _ in leaf_fields(defs, schema.name)]
        if leaves and compile_program(defs, schema.name, leaves) is not None:
            topics[topic] = tuple(SignalSpec(f"t.f{i}", f) for i, f in enumerate(leaves))
    assert len(topics) >= 50
    mapping = Mapping(topics, use_defaults=False)  # type: ignore[arg-type]
    assert assert_equal_to_reference(ROSBAGS_RS, mapping) > 500
    assert set(ref) >= set(topics)


def _write_payloads(path: Path, payloads: list[tuple[int, bytes]]) -> Path:
    name, text, _ = KINDS["imu"]
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("ros2", "test")
        sid = w.register_schema(name, "ros2msg", text.encode())
        cid = w.register_channel("/frame/imu", "cdr", sid)
        for t, data in payloads:
            w.add_message(cid, t, data, t)
        w.finish()
    return path


def test_big_endian_and_mixed_endianness(tmp_path: Path) -> None:
    msgs = make_messages(0.3, seed=5, topics={"/frame/imu": ("imu", 150.0)})
    from .conftest import _encoder

    payloads = []
    for i, m in enumerate(msgs):
        fid = m.body["header"]["frame_id"]
        if i % 3:
            payloads.append((m.log_time, cdr_be_imu(m.stamp, fid, imu_floats(m.body))))
        else:
            payloads.append((m.log_time, _encoder("imu")(m.body)))
    path = _write_payloads(tmp_path / "be.mcap", payloads)
    assert assert_equal_to_reference(path) > 0
    ch = decode_file(path).channels["/frame/imu"]
    want = [m.body["linear_acceleration"]["z"] for m in msgs]
    np.testing.assert_array_equal(ch.fields["linear_acceleration.z"], want)


def test_messages_the_fast_path_cannot_read_fall_back(tmp_path: Path) -> None:
    """A parameter-list encapsulation or a short message goes to the per-message decoder."""
    msgs = make_messages(0.1, seed=2, topics={"/frame/imu": ("imu", 150.0)})
    from .conftest import _encoder

    good = [(m.log_time, _encoder("imu")(m.body)) for m in msgs]
    good[3] = (good[3][0], good[3][1][:40])  # cut: neither decoder can read it
    path = _write_payloads(tmp_path / "short.mcap", good)
    with pytest.warns(Warning, match="does not decode"):
        d = decode_file(path, lenient=True)
    ch = d.channels["/frame/imu"]
    assert len(ch) == len(msgs) - 1 and ch.failed_messages == 1


def test_program_refuses_sequences() -> None:
    text = "float64[] data\nfloat64 x\n"
    defs = parse_ros2msg("pkg/msg/Seq", text)
    assert compile_program(defs, "pkg/msg/Seq", ["x"]) is None
    assert compile_program(defs, "pkg/msg/Seq", []) is None


def test_decode_batch_bounds_checks_every_message() -> None:
    name, text, _ = KINDS["imu"]
    defs = parse_ros2msg(name, text)
    prog = compile_program(defs, name, ["linear_acceleration.z"])
    assert prog is not None
    buf = np.zeros(64, np.uint8)
    buf[1] = 1
    buf[12] = 0xFF  # frame_id length 255 > message
    vals, status = decode_batch(prog, buf, np.array([0, 0, 60]), np.array([64, 3, 4]))
    assert vals.shape == (1, 3)
    assert status.tolist() == [3, 1, 3]
    assert np.isnan(vals).all()


def test_decode_into_splits_rows_and_reads_the_stamp(tmp_path: Path) -> None:
    """Stored rows into ``out`` at an offset, the rest into ``aux``, the stamp in ns: the same
    numbers as the whole-row decode, and for a message that does not decode NaN and -1."""
    path = write_ros2(tmp_path / "a.mcap", make_messages(0.2, topics={"/a/imu": ("imu", 150.0)}))
    name, text, _ = KINDS["imu"]
    fields = ["linear_acceleration.z", "angular_velocity.x", "header.stamp.sec"]
    fields += ["header.stamp.nanosec", "orientation_covariance[0]"]
    prog = compile_program(parse_ros2msg(name, text), name, fields)
    assert prog is not None
    with open(path, "rb") as f:
        payloads = [msg.data for _, _, msg in NonSeekingReader(f).iter_messages()]
    buf = np.frombuffer(b"".join(payloads) + bytes(8), np.uint8)
    lengths = np.array([len(p) for p in payloads])
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1]))
    lengths[1] = 5  # too short: does not decode
    whole, status = decode_batch(prog, buf, starts, lengths)
    m = starts.shape[0]
    out = np.full((2, m + 3), 7.0)
    aux = np.empty((3, m))
    hdr = np.full(m + 3, 9, np.int64)
    status2 = decode_into(prog, buf, starts, lengths, out, 3, aux, (2, hdr))
    assert status2.tolist() == status.tolist() and status[1] == 3 and (status[2:] == 0).all()
    np.testing.assert_array_equal(out[:, 3:], whole[:2])
    np.testing.assert_array_equal(aux, whole[2:])
    assert (out[:, :3] == 7.0).all() and (hdr[:3] == 9).all()  # before ``at``: untouched
    ok = status == 0
    expected = whole[2, ok].astype(np.int64) * 1_000_000_000 + whole[3, ok].astype(np.int64)
    np.testing.assert_array_equal(hdr[3:][ok], expected)
    assert (hdr[3:][~ok] == -1).all() and np.isnan(out[:, 3:][:, ~ok]).all()
    with pytest.raises(ValueError, match="stamp row"):
        decode_into(prog, buf, starts, lengths, out, 3, aux, (1, hdr))  # a stored row


def test_ros1_fixed_layout_messages(tmp_path: Path) -> None:
    """ROS 1 serialization (packed, no encapsulation header) through the same kernel."""
    from axlebox.ingest import read_ride

    msgs = make_messages(0.5, seed=8, topics={"/frame/imu": ("imu", 150.0)})
    path = write_ros1_imu(tmp_path / "ros1.mcap", msgs)
    ch = decode_file(path).channels["/frame/imu"]
    assert ch.fast_messages == len(msgs)
    np.testing.assert_array_equal(ch.header_time, [m.stamp for m in msgs])
    for axis in "xyz":
        np.testing.assert_array_equal(
            ch.fields[f"linear_acceleration.{axis}"],
            [m.body["linear_acceleration"][axis] for m in msgs],
        )
        np.testing.assert_array_equal(
            ch.fields[f"angular_velocity.{axis}"], [m.body["angular_velocity"][axis] for m in msgs]
        )
    ride = read_ride(path)
    assert {"frame.acc.z", "frame.gyro.x"} <= set(ride.signals)
