"""Write a :class:`~axlebox.sim.ride.SimulatedRide` as an MCAP file (ROS 2, protobuf or JSON).

Files carry the ``ros2`` profile for the ROS 2 encoding, chunked and zstd-compressed, with a
summary and message indices, so Foxglove and mcap's own readers open them. Messages are written
in log-time order. The write is atomic: a temporary file in the same directory, then a rename.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from axlebox import __version__
from axlebox.atomic import atomic_write
from axlebox.errors import InputError
from axlebox.sim.messages import KINDS, cdr_payloads, json_message, json_schema, proto_class
from axlebox.sim.ride import SimulatedRide, Topic

__all__ = ["ENCODINGS", "write_ride"]

ENCODINGS = ("ros2", "protobuf", "json")


def _rows(topic: Topic, ride: SimulatedRide, at: NDArray[np.intp]) -> NDArray[np.float64]:
    """Messages ``at`` of the topic, expanded to every float64 field of its message kind."""
    values = topic.values[at]
    n = values.shape[0]
    kind = "imu" if topic.kind == "accel" else topic.kind
    rows = np.zeros((n, len(KINDS[kind].fields)))
    if kind != "imu":
        rows[:, : values.shape[1]] = values
        return rows
    s = ride.vehicle.sensors
    rows[:, 3] = 1.0  # orientation w (identity quaternion) ...
    rows[:, 4] = -1.0  # ... flagged "not provided" by covariance[0] = -1 (sensor_msgs/Imu)
    rows[:, 13:16] = values[:, :3]
    if topic.kind == "accel":
        rows[:, 16] = -1.0  # no gyro on axle boxes
    else:
        rows[:, [16, 20, 24]] = s.gyro_noise**2
    rows[:, 25:28] = values[:, 3:6]
    rows[:, [28, 32, 36]] = s.acc_noise**2
    return rows


def write_ride(ride: SimulatedRide, path: Path | str, *, encoding: str = "ros2") -> Path:
    """Write one ride to ``path`` (atomically) and return the path.

    Parameters
    ----------
    ride
        From :func:`axlebox.sim.simulate_ride`.
    encoding
        ``ros2`` (CDR with ros2msg schemas), ``protobuf`` or ``json`` (with jsonschema).
    """
    if encoding not in ENCODINGS:
        raise InputError(f"encoding must be one of {', '.join(ENCODINGS)}, got {encoding!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as stream:
        _write(ride, stream, encoding)
    return path


#: Messages encoded at a time: the payloads of a window, never of the whole ride, are held.
WINDOW_MESSAGES = 1 << 18


def _write(ride: SimulatedRide, stream: object, encoding: str) -> None:
    writer = Writer(stream, compression=CompressionType.ZSTD, enable_data_crcs=True)  # type: ignore[arg-type]
    writer.start(profile="ros2" if encoding == "ros2" else "", library=f"axlebox {__version__}")
    schema_ids: dict[str, int] = {}
    channels = []
    for topic in ride.topics:
        kind = "imu" if topic.kind == "accel" else topic.kind
        if kind not in schema_ids:
            schema_ids[kind] = _register_schema(writer, kind, encoding)
        channels.append(
            writer.register_channel(
                topic=topic.name,
                message_encoding={"ros2": "cdr"}.get(encoding, encoding),
                schema_id=schema_ids[kind],
            )
        )
    log = np.concatenate([t.log_ns for t in ride.topics])
    pub = np.concatenate([t.stamp_ns for t in ride.topics])
    seq = np.concatenate([np.arange(t.log_ns.size) for t in ride.topics])
    which = np.concatenate(
        [np.full(t.log_ns.size, i, dtype=np.int32) for i, t in enumerate(ride.topics)]
    )
    chan = np.asarray(channels, dtype=np.int64)[which]
    order = np.lexsort((seq, chan, log))  # by log time; ties by channel, then sequence
    encode = _ENCODERS[encoding]
    for start in range(0, order.size, WINDOW_MESSAGES):
        at = order[start : start + WINDOW_MESSAGES]
        payloads: list[bytes] = [b""] * at.size
        topic_of = which[at]
        for i in np.unique(topic_of).tolist():
            topic = ride.topics[i]
            kind = "imu" if topic.kind == "accel" else topic.kind
            mine = np.flatnonzero(topic_of == i)
            stamp = pub[at[mine]]
            sec = (stamp // 1_000_000_000).astype(np.int32)
            nsec = (stamp % 1_000_000_000).astype(np.uint32)
            encoded = encode(kind, sec, nsec, topic.frame_id, _rows(topic, ride, seq[at[mine]]))
            for j, payload in zip(mine.tolist(), encoded, strict=True):
                payloads[j] = payload
        for c, t, payload, p, q in zip(
            chan[at].tolist(),
            log[at].tolist(),
            payloads,
            pub[at].tolist(),
            seq[at].tolist(),
            strict=True,
        ):
            writer.add_message(channel_id=c, log_time=t, data=payload, publish_time=p, sequence=q)
    for name, data in ride.metadata.items():
        writer.add_metadata(name, data)
    writer.add_metadata(
        "axlebox.vehicle", {"json": json.dumps(ride.vehicle.to_dict(), sort_keys=True)}
    )
    writer.finish()


def _register_schema(writer: Writer, kind: str, encoding: str) -> int:
    spec = KINDS[kind]
    if encoding == "ros2":
        return writer.register_schema(spec.ros_type, "ros2msg", spec.msgdef.encode())
    if encoding == "json":
        return writer.register_schema(spec.ros_type, "jsonschema", json_schema(kind))
    cls = proto_class(kind)
    return writer.register_schema(cls.DESCRIPTOR.full_name, "protobuf", _fds(cls))


def _fds(cls: type) -> bytes:
    """Serialised FileDescriptorSet holding the class's file and its dependencies."""
    from google.protobuf import descriptor_pb2

    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: object) -> None:
        name = fd.name  # type: ignore[attr-defined]
        if name in seen:
            return
        seen.add(name)
        for dep in fd.dependencies:  # type: ignore[attr-defined]
            add(dep)
        fd.CopyToProto(fds.file.add())  # type: ignore[attr-defined]

    add(cls.DESCRIPTOR.file)  # type: ignore[attr-defined]
    return fds.SerializeToString()


def _encode_json(
    kind: str,
    sec: NDArray[np.int32],
    nsec: NDArray[np.uint32],
    frame_id: str,
    rows: NDArray[np.float64],
) -> list[bytes]:
    dumps = json.JSONEncoder(separators=(",", ":")).encode
    return [
        dumps(json_message(kind, int(s), int(ns), frame_id, r)).encode()
        for s, ns, r in zip(sec.tolist(), nsec.tolist(), rows, strict=True)
    ]


def _encode_proto(
    kind: str,
    sec: NDArray[np.int32],
    nsec: NDArray[np.uint32],
    frame_id: str,
    rows: NDArray[np.float64],
) -> list[bytes]:
    """Serialise n messages by refilling one message object (no dict per message)."""
    msg = proto_class(kind)()
    msg.header.frame_id = frame_id
    scalars: list[tuple[Any, str, int]] = []
    arrays: dict[str, list[int]] = {}
    for col, path in enumerate(KINDS[kind].fields):
        *parents, leaf = path.split(".")
        node = msg
        for name in parents:
            node = getattr(node, name)
        if leaf.endswith("]"):
            arrays.setdefault(path[: path.index("[")], []).append(col)
        else:
            scalars.append((node, leaf, col))
    containers = [(getattr(msg, name), cols) for name, cols in arrays.items()]
    stamp = msg.header.stamp
    out = []
    for s, ns, row in zip(sec.tolist(), nsec.tolist(), rows.tolist(), strict=True):
        stamp.sec, stamp.nanosec = s, ns
        for node, leaf, col in scalars:
            setattr(node, leaf, row[col])
        for container, cols in containers:
            container[:] = [row[c] for c in cols]
        out.append(msg.SerializeToString(deterministic=True))
    return out


_ENCODERS: dict[str, Callable[..., list[bytes]]] = {
    "ros2": lambda kind, sec, nsec, frame_id, rows: cdr_payloads(sec, nsec, frame_id, rows),
    "json": _encode_json,
    "protobuf": _encode_proto,
}
