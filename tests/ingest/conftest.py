"""Fixtures for the ingest tests: small MCAP rides written with mcap's own writers.

Rides mirror the simulator's topics (four axle-box IMUs without gyro, a frame IMU with gyro,
10 Hz speed, axle strain, ground truth) in ROS 2 CDR, protobuf and JSON, with frame_id lengths
that vary from message to message, any compression, chunked or not, with or without index.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer
from mcap_ros2._dynamic import serialize_dynamic

from axlebox.ingest import RideTable
from axlebox.ingest.records import MAGIC
from tests.shared_data import SHARED_DATA

#: Real MCAP files written by other programs (tests.shared_data: ``$AXLEBOX_SHARED_DATA`` or
#: ``../shared/data``). Tests that need them are skipped (with the reason) where absent.
SHARED = SHARED_DATA
requires_shared = pytest.mark.skipif(
    not (SHARED / "mcap-rosbag2").is_dir(), reason=f"shared data not found at {SHARED}"
)

SEP = "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
VEC3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
TWIST = "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
WRENCH = "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"


def _def(body: str, *deps: str) -> str:
    return body + "".join(SEP + d for d in deps)


#: kind -> (ROS type, ros2msg text, protobuf name)
KINDS: dict[str, tuple[str, str, str]] = {
    "imu": (
        "sensor_msgs/msg/Imu",
        _def(
            "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
            "float64[9] orientation_covariance # row major\n"
            "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
            "geometry_msgs/Vector3 linear_acceleration\n"
            "float64[9] linear_acceleration_covariance\n",
            HEADER,
            TIME,
            QUAT,
            VEC3,
        ),
        "Imu",
    ),
    "twist": (
        "geometry_msgs/msg/TwistStamped",
        _def("std_msgs/Header header\ngeometry_msgs/Twist twist\n", HEADER, TIME, TWIST, VEC3),
        "TwistStamped",
    ),
    "wrench": (
        "geometry_msgs/msg/WrenchStamped",
        _def("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n", HEADER, TIME, WRENCH, VEC3),
        "WrenchStamped",
    ),
    "vector3": (
        "geometry_msgs/msg/Vector3Stamped",
        _def("std_msgs/Header header\ngeometry_msgs/Vector3 vector\n", HEADER, TIME, VEC3),
        "Vector3Stamped",
    ),
    "point": (
        "geometry_msgs/msg/PointStamped",
        _def("std_msgs/Header header\ngeometry_msgs/Point point\n", HEADER, TIME, POINT),
        "PointStamped",
    ),
    "strain": (
        "axlebox_msgs/msg/AxleStrain",
        _def(
            "# axle strain, dimensionless\nstd_msgs/Header header\nfloat64 a1\n"
            "float64 b1\nfloat64 a2\nfloat64 b2\nint32 SOME_CONSTANT=3\n",
            HEADER,
            TIME,
        ),
        "AxleStrain",
    ),
    "float64": ("std_msgs/msg/Float64", "float64 data\n", "Float64"),
}

WHEELS = ("ws1_left", "ws1_right", "ws2_left", "ws2_right")
#: topic -> (kind, rate Hz)
TOPICS: dict[str, tuple[str, float]] = {
    **{f"/axlebox_{p}/imu": ("imu", 150.0) for p in ("fl", "fr", "rl", "rr")},
    "/frame/imu": ("imu", 150.0),
    "/vehicle/speed": ("twist", 10.0),
    "/ws1_left/strain": ("strain", 150.0),
    "/ws1_right/strain": ("strain", 150.0),
    **{f"/truth/{w}/contact": ("wrench", 150.0) for w in WHEELS},
    **{f"/truth/{w}/irregularity": ("vector3", 150.0) for w in WHEELS},
    "/truth/distance": ("point", 150.0),
    "/diagnostics/cpu": ("float64", 1.0),
}
FRAME_IDS = ("", "a", "ab", "abc", "base_link", "imu_axlebox_front_left", "x" * 13, "frame")
T0 = 1_700_000_000_000_000_000


@dataclass(frozen=True)
class Msg:
    """One message: topic, kind, log time, header stamp (ns), and the message dict."""

    topic: str
    kind: str
    log_time: int
    stamp: int
    body: dict[str, Any]


def _vec(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _body(
    kind: str,
    stamp: int,
    frame_id: str,
    rng: np.random.Generator,
    t: float,
    gyro: bool,
    speed: float,
) -> dict[str, Any]:
    head = {
        "stamp": {"sec": stamp // 1_000_000_000, "nanosec": stamp % 1_000_000_000},
        "frame_id": frame_id,
    }
    if kind == "imu":
        acc = rng.normal(0, 1, 3) + np.array([0.0, 0.0, 9.81])
        gcov = [1e-4] * 9 if gyro else [-1.0] + [0.0] * 8
        return {
            "header": head,
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": [-1.0] + [0.0] * 8,
            "angular_velocity": _vec(rng.normal(0, 0.1, 3) if gyro else np.zeros(3)),
            "angular_velocity_covariance": gcov,
            "linear_acceleration": _vec(acc),
            "linear_acceleration_covariance": [0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01],
        }
    if kind == "twist":
        return {
            "header": head,
            "twist": {"linear": _vec(np.array([speed, 0.0, 0.0])), "angular": _vec(np.zeros(3))},
        }
    if kind == "wrench":
        return {
            "header": head,
            "wrench": {
                "force": _vec(rng.normal([0, 1e3, 5e4], 100.0)),
                "torque": _vec(np.zeros(3)),
            },
        }
    if kind == "vector3":
        return {"header": head, "vector": _vec(rng.normal(0, 1e-3, 3))}
    if kind == "point":
        return {"header": head, "point": _vec(np.array([speed * t, 0.0, 0.0]))}
    if kind == "strain":
        a = rng.normal(0, 1e-4, 4)
        return {"header": head, "a1": a[0], "b1": a[1], "a2": a[2], "b2": a[3]}
    if kind == "float64":
        return {"data": float(rng.normal())}
    raise KeyError(kind)


def make_messages(
    duration_s: float = 2.0,
    *,
    seed: int = 0,
    drop: float = 0.01,
    jitter_s: float = 2e-4,
    speed: float = 20.0,
    topics: dict[str, tuple[str, float]] | None = None,
) -> list[Msg]:
    """Messages of a short ride, sorted by log time, with drops, jitter, varied frame ids."""
    rng = np.random.default_rng(seed)
    out: list[Msg] = []
    for ti, (topic, (kind, rate)) in enumerate((topics or TOPICS).items()):
        n = int(duration_s * rate)
        for i in range(n):
            if kind != "twist" and rng.random() < drop:
                continue
            t = i / rate
            stamp = T0 + round(t * 1e9 + rng.normal(0, jitter_s * 1e9))
            log_time = stamp + 1_000_000 + int(rng.integers(0, 500_000))
            frame_id = FRAME_IDS[(i + ti) % len(FRAME_IDS)]
            gyro = topic == "/frame/imu"
            out.append(
                Msg(topic, kind, log_time, stamp, _body(kind, stamp, frame_id, rng, t, gyro, speed))
            )
    out.sort(key=lambda m: m.log_time)
    return out


def _writer(
    path: Path,
    *,
    compression: str,
    chunked: bool,
    indexed: bool,
    chunk_size: int,
    data_crc: bool = False,
) -> tuple[Writer, Any]:
    f = open(path, "wb")  # noqa: SIM115 - closed by the caller
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
        compression
    ]
    kw: dict[str, Any] = {"enable_data_crcs": data_crc}
    if not indexed:
        kw = {
            "index_types": IndexType.NONE,
            "repeat_channels": False,
            "repeat_schemas": False,
            "use_statistics": False,
            "use_summary_offsets": False,
            "enable_data_crcs": data_crc,
        }
    return Writer(f, chunk_size=chunk_size, compression=comp, use_chunking=chunked, **kw), f


RIDE_METADATA = {
    "vehicle": "fals-01",
    "ride_id": "r0001",
    "route_id": "route-a",
    "seed": "0",
    "track_class": "fra4",
    "encoding": "ros2",
    "software_version": "test",
}


@cache
def _encoder(kind: str) -> Callable[[Any], bytes]:
    name, text, _ = KINDS[kind]
    enc: Callable[[Any], bytes] = serialize_dynamic(name, text)[name]
    return enc


def write_ros2(
    path: Path,
    msgs: list[Msg],
    *,
    compression: str = "zstd",
    chunked: bool = True,
    indexed: bool = True,
    chunk_size: int = 64 * 1024,
    metadata: bool = True,
    data_crc: bool = False,
) -> Path:
    """Write ``msgs`` as ROS 2 CDR with mcap's Writer and mcap-ros2-support's encoder
    (``data_crc``: also the data-section CRC, which mcap's Writer leaves out by default)."""
    w, f = _writer(
        path,
        compression=compression,
        chunked=chunked,
        indexed=indexed,
        chunk_size=chunk_size,
        data_crc=data_crc,
    )
    w.start(profile="ros2", library="axlebox-tests")
    schemas: dict[str, int] = {}
    chans: dict[str, int] = {}
    for m in msgs:
        if m.kind not in schemas:
            name, text, _ = KINDS[m.kind]
            schemas[m.kind] = w.register_schema(name, "ros2msg", text.encode())
        if m.topic not in chans:
            chans[m.topic] = w.register_channel(m.topic, "cdr", schemas[m.kind])
        w.add_message(chans[m.topic], m.log_time, _encoder(m.kind)(m.body), m.log_time)
    if metadata:
        w.add_metadata("axlebox.ride", RIDE_METADATA)
        w.add_metadata("axlebox.vehicle", {"toml": "name = 'fals'\n"})
    w.finish()
    f.close()
    return path


# -- big-endian CDR (mcap-ros2-support writes little endian only) --------------------------------
def cdr_be_imu(stamp: int, frame_id: str, floats: list[float]) -> bytes:
    """A big-endian sensor_msgs/Imu payload (encapsulation 00 00)."""
    out = bytearray(b"\x00\x00\x00\x00")
    name = frame_id.encode() + b"\0"
    out += struct.pack(">iI", stamp // 1_000_000_000, stamp % 1_000_000_000)
    out += struct.pack(">I", len(name)) + name
    while (len(out) - 4) % 8:
        out += b"\0"
    out += struct.pack(f">{len(floats)}d", *floats)
    return bytes(out)


def imu_floats(body: dict[str, Any]) -> list[float]:
    """The 37 float64 of an Imu body dict, in CDR order."""
    o = body["orientation"]
    vals = [o["x"], o["y"], o["z"], o["w"], *body["orientation_covariance"]]
    for part in ("angular_velocity", "linear_acceleration"):
        v = body[part]
        vals += [v["x"], v["y"], v["z"], *body[f"{part}_covariance"]]
    return [float(x) for x in vals]


# -- ROS 1 (packed little endian; written by hand, no ROS 1 library is installed) -----------------
ROS1_IMU = (
    "Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
    "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n"
    + SEP
    + "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
    + SEP
    + QUAT
    + SEP
    + VEC3
)


def write_ros1_imu(path: Path, msgs: list[Msg]) -> Path:
    """Imu messages in ROS 1 serialization (schema ``ros1msg``, encoding ``ros1``)."""
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("ros1", "axlebox-tests")
        sid = w.register_schema("sensor_msgs/Imu", "ros1msg", ROS1_IMU.encode())
        chans: dict[str, int] = {}
        for seq, m in enumerate(msgs):
            if m.topic not in chans:
                chans[m.topic] = w.register_channel(m.topic, "ros1", sid)
            fid = m.body["header"]["frame_id"].encode()
            data = struct.pack("<III", seq, m.stamp // 10**9, m.stamp % 10**9)
            data += struct.pack("<I", len(fid)) + fid + struct.pack("<37d", *imu_floats(m.body))
            w.add_message(chans[m.topic], m.log_time, data, m.log_time)
        w.finish()
    return path


# -- protobuf -----------------------------------------------------------------------------------
@cache
def proto_classes() -> dict[str, Any]:
    """Message classes of package ``axlebox.msgs`` built from a FileDescriptorProto."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fdp = descriptor_pb2.FileDescriptorProto(
        name="axlebox_test/msgs.proto", package="axlebox.msgs", syntax="proto3"
    )
    t = descriptor_pb2.FieldDescriptorProto

    def msg(name: str, fields: list[tuple[str, int, str | None, bool]]) -> None:
        m = fdp.message_type.add(name=name)
        for number, (fname, ftype, tname, repeated) in enumerate(fields, start=1):
            fd = m.field.add(
                name=fname,
                number=number,
                type=ftype,  # type: ignore[arg-type]
                label=t.LABEL_REPEATED if repeated else t.LABEL_OPTIONAL,
            )
            if tname:
                fd.type_name = f".axlebox.msgs.{tname}"

    D, M = t.TYPE_DOUBLE, t.TYPE_MESSAGE
    msg("Time", [("sec", t.TYPE_INT32, None, False), ("nanosec", t.TYPE_UINT32, None, False)])
    msg("Header", [("stamp", M, "Time", False), ("frame_id", t.TYPE_STRING, None, False)])
    for name, comps in (("Vector3", "xyz"), ("Point", "xyz"), ("Quaternion", "xyzw")):
        msg(name, [(c, D, None, False) for c in comps])
    msg(
        "Imu",
        [
            ("header", M, "Header", False),
            ("orientation", M, "Quaternion", False),
            ("orientation_covariance", D, None, True),
            ("angular_velocity", M, "Vector3", False),
            ("angular_velocity_covariance", D, None, True),
            ("linear_acceleration", M, "Vector3", False),
            ("linear_acceleration_covariance", D, None, True),
        ],
    )
    msg("Twist", [("linear", M, "Vector3", False), ("angular", M, "Vector3", False)])
    msg("TwistStamped", [("header", M, "Header", False), ("twist", M, "Twist", False)])
    msg("Wrench", [("force", M, "Vector3", False), ("torque", M, "Vector3", False)])
    msg("WrenchStamped", [("header", M, "Header", False), ("wrench", M, "Wrench", False)])
    msg("Vector3Stamped", [("header", M, "Header", False), ("vector", M, "Vector3", False)])
    msg("PointStamped", [("header", M, "Header", False), ("point", M, "Point", False)])
    msg(
        "AxleStrain",
        [("header", M, "Header", False), *((c, D, None, False) for c in ("a1", "b1", "a2", "b2"))],
    )
    msg("Float64", [("data", D, None, False)])
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return {
        k: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"axlebox.msgs.{p}"))
        for k, (_, _, p) in KINDS.items()
    }


def _fill(pb: Any, body: dict[str, Any]) -> Any:
    for key, value in body.items():
        if isinstance(value, dict):
            _fill(getattr(pb, key), value)
        elif isinstance(value, list):
            getattr(pb, key).extend(value)
        else:
            setattr(pb, key, value)
    return pb


def write_protobuf(path: Path, msgs: list[Msg], *, compression: str = "zstd") -> Path:
    """Write ``msgs`` as protobuf with mcap-protobuf-support's Writer."""
    from mcap_protobuf.writer import Writer as PbWriter

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
        compression
    ]
    classes = proto_classes()
    with open(path, "wb") as f:
        w = PbWriter(f, compression=comp, chunk_size=64 * 1024)
        for m in msgs:
            w.write_message(
                m.topic,
                _fill(classes[m.kind](), m.body),
                log_time=m.log_time,
                publish_time=m.log_time,
            )
        w._writer.add_metadata("axlebox.ride", {**RIDE_METADATA, "encoding": "protobuf"})
        w.finish()
    return path


# -- JSON ---------------------------------------------------------------------------------------
def _json_schema(kind: str, example: dict[str, Any]) -> bytes:
    def schema(node: Any) -> dict[str, Any]:
        if isinstance(node, dict):
            return {"type": "object", "properties": {k: schema(v) for k, v in node.items()}}
        if isinstance(node, list):
            return {"type": "array", "items": {"type": "number"}}
        if isinstance(node, str):
            return {"type": "string"}
        return {"type": "number"}

    body = schema(example)
    body["title"] = KINDS[kind][0]
    return json.dumps(body).encode()


def write_json(path: Path, msgs: list[Msg], *, compression: str = "lz4") -> Path:
    """Write ``msgs`` as JSON messages with jsonschema schemas, via mcap's Writer."""
    w, f = _writer(path, compression=compression, chunked=True, indexed=True, chunk_size=64 * 1024)
    w.start(profile="", library="axlebox-tests")
    schemas: dict[str, int] = {}
    chans: dict[str, int] = {}
    for m in msgs:
        if m.kind not in schemas:
            schemas[m.kind] = w.register_schema(
                KINDS[m.kind][0], "jsonschema", _json_schema(m.kind, m.body)
            )
        if m.topic not in chans:
            chans[m.topic] = w.register_channel(m.topic, "json", schemas[m.kind])
        w.add_message(chans[m.topic], m.log_time, json.dumps(m.body).encode(), m.log_time)
    w.add_metadata("axlebox.ride", {**RIDE_METADATA, "encoding": "json"})
    w.finish()
    f.close()
    return path


# -- fixtures -----------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def messages() -> list[Msg]:
    """A 2 s ride of all simulator topics."""
    return make_messages(2.0, seed=1)


@pytest.fixture(scope="session")
def ride_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("rides")


@pytest.fixture(scope="session")
def ros2_ride(ride_dir: Path, messages: list[Msg]) -> Path:
    """The ride as ROS 2, zstd, chunked, indexed (like the simulator)."""
    return write_ros2(ride_dir / "ride_ros2.mcap", messages)


@pytest.fixture(scope="session")
def small_ride(ride_dir: Path) -> Path:
    """A 0.5 s ride, uncompressed small chunks: the base file for corruption tests."""
    msgs = make_messages(0.5, seed=3)
    return write_ros2(ride_dir / "small.mcap", msgs, compression="none", chunk_size=8 * 1024)


def iter_files(root: Path) -> Iterator[Path]:
    yield from sorted(root.rglob("*.mcap"))


# -- MCAP bytes: records, Footer, summary (for mutations) ---------------------------------------
def records(
    data: bytes, start: int = len(MAGIC), end: int | None = None
) -> list[tuple[int, int, int]]:
    """(opcode, offset, body length) of the whole top-level records in ``data[start:end]``
    (default: after the magic, up to the closing magic: data section, summary and Footer)."""
    stop = len(data) - len(MAGIC) if end is None else end
    out = []
    pos = start
    while pos + 9 <= stop:
        op, n = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + n > stop:
            break
        out.append((op, pos, n))
        pos += 9 + n
    return out


def footer(data: bytes) -> tuple[int, int]:
    """``(footer offset, summary start)`` of a whole file."""
    at = len(data) - len(MAGIC) - 29
    return at, struct.unpack_from("<Q", data, at + 9)[0]


def summary_records(data: bytes) -> list[tuple[int, int, int]]:
    at, start = footer(data)
    return records(data, start, at) if start else []


def with_summary_crc(data: bytes, crc: int | None = None) -> bytes:
    """``data`` with the Footer's summary CRC set to ``crc`` (None: recomputed, so that a
    changed summary passes its CRC, as a writer would have made it)."""
    at, start = footer(data)
    if crc is None:
        crc = zlib.crc32(data[start or at : at + 25])
    return data[: at + 25] + struct.pack("<I", crc) + data[at + 29 :]


def table_differences(a: RideTable, b: RideTable) -> list[str]:
    """What differs between two ride tables, as short lines (empty: the same table).

    Compared: the grid, distance, every signal's values where valid and its validity, units,
    signal metadata (topic, field, scale), the ride and vehicle metadata and the unmapped topics
    with their message counts; not the ``source`` block (another file is another file) or the
    report's problems and timing statistics.
    """
    out: list[str] = []
    if set(a.signals) != set(b.signals):
        out.append(f"signals {sorted(set(a.signals) ^ set(b.signals))[:4]}")
    if not np.array_equal(a.time, b.time):
        out.append(f"time: {len(a.time)} vs {len(b.time)} rows")
    elif not np.array_equal(a.distance, b.distance, equal_nan=True):
        out.append("distance")
    else:
        for name in sorted(set(a.signals) & set(b.signals)):
            va, vb = a.valid[name], b.valid[name]
            if not np.array_equal(va, vb) or not np.array_equal(
                a.signals[name][va], b.signals[name][vb]
            ):
                out.append(f"values of {name}")
    for key in ("units", "signals", "ride", "vehicle_config", "vehicle", "ride_id", "route_id"):
        if a.meta.get(key) != b.meta.get(key):
            out.append(f"metadata {key}")
    if a.report["unmapped_topics"] != b.report["unmapped_topics"]:
        out.append("unmapped topics")
    return out
