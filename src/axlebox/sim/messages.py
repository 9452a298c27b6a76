"""Message types the simulator writes, in each encoding, and a vectorised ROS 2 CDR encoder.

Standard ROS 2 types where one exists (sensor_msgs/msg/Imu, geometry_msgs/msg/TwistStamped,
WrenchStamped, Vector3Stamped, PointStamped) and two documented types of our own for axle
strain::

    # axlebox_msgs/msg/AxleStrain: bending strain of a rotating axle (dimensionless, not µε)
    # from two full bridges 90° apart (a, b) at two cross-sections (1 outboard, 2 inboard)
    std_msgs/Header header
    float64 a1
    float64 b1
    float64 a2
    float64 b2

    # axlebox_msgs/msg/AxleBending: de-rotated, signed bending strain of an axle (dimensionless,
    # not µε) at two cross-sections, as many instrumented-wheelset DAQs deliver it
    std_msgs/Header header
    float64 bend1  # outboard section (between journal and wheel)
    float64 bend2  # inboard section (inboard of the wheel)

Protobuf messages (package ``axlebox.msgs``) and JSON messages (with a JSON Schema) mirror the
ROS field names one for one, so one mapping serves all three encodings.
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from numpy.typing import NDArray

__all__ = [
    "KINDS",
    "MessageKind",
    "cdr_payloads",
    "json_message",
    "json_schema",
    "proto_class",
    "ros2_msgdef",
]

_SEP = "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_TWIST = "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"
_WRENCH = "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"


class MessageKind:
    """One message type: names in each encoding and how topic values fill its float64 fields."""

    def __init__(
        self, ros_type: str, body: str, deps: list[str], proto: str, fields: list[str]
    ) -> None:
        self.ros_type = ros_type
        self.msgdef = body + "".join(_SEP + d for d in deps)
        self.proto = proto
        self.fields = fields  # dotted field paths of the float64 payload, in CDR order


_IMU_FIELDS = (
    ["orientation.x", "orientation.y", "orientation.z", "orientation.w"]
    + [f"orientation_covariance[{i}]" for i in range(9)]
    + ["angular_velocity.x", "angular_velocity.y", "angular_velocity.z"]
    + [f"angular_velocity_covariance[{i}]" for i in range(9)]
    + ["linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z"]
    + [f"linear_acceleration_covariance[{i}]" for i in range(9)]
)
_IMU_BODY = (
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n"
)
KINDS: dict[str, MessageKind] = {
    "imu": MessageKind(
        "sensor_msgs/msg/Imu", _IMU_BODY, [_HEADER, _TIME, _QUAT, _VECTOR3], "Imu", _IMU_FIELDS
    ),
    "twist": MessageKind(
        "geometry_msgs/msg/TwistStamped",
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        [_HEADER, _TIME, _TWIST, _VECTOR3],
        "TwistStamped",
        [f"twist.{a}.{c}" for a in ("linear", "angular") for c in "xyz"],
    ),
    "wrench": MessageKind(
        "geometry_msgs/msg/WrenchStamped",
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        [_HEADER, _TIME, _WRENCH, _VECTOR3],
        "WrenchStamped",
        [f"wrench.{a}.{c}" for a in ("force", "torque") for c in "xyz"],
    ),
    "vector3": MessageKind(
        "geometry_msgs/msg/Vector3Stamped",
        "std_msgs/Header header\ngeometry_msgs/Vector3 vector\n",
        [_HEADER, _TIME, _VECTOR3],
        "Vector3Stamped",
        [f"vector.{c}" for c in "xyz"],
    ),
    "point": MessageKind(
        "geometry_msgs/msg/PointStamped",
        "std_msgs/Header header\ngeometry_msgs/Point point\n",
        [_HEADER, _TIME, _POINT],
        "PointStamped",
        [f"point.{c}" for c in "xyz"],
    ),
    "strain": MessageKind(
        "axlebox_msgs/msg/AxleStrain",
        "# Bending strain of a rotating axle (dimensionless, not microstrain) from two full\n"
        "# bridges 90 deg apart (a, b) at two cross-sections (1 outboard, 2 inboard of the wheel)\n"
        "std_msgs/Header header\nfloat64 a1\nfloat64 b1\nfloat64 a2\nfloat64 b2\n",
        [_HEADER, _TIME],
        "AxleStrain",
        ["a1", "b1", "a2", "b2"],
    ),
    "bend": MessageKind(
        "axlebox_msgs/msg/AxleBending",
        "# De-rotated, signed bending strain of an axle (dimensionless, not microstrain) at two\n"
        "# cross-sections: bend1 outboard (between journal and wheel), bend2 inboard of the wheel\n"
        "std_msgs/Header header\nfloat64 bend1\nfloat64 bend2\n",
        [_HEADER, _TIME],
        "AxleBending",
        ["bend1", "bend2"],
    ),
}


def ros2_msgdef(kind: str) -> str:
    """The ``ros2msg`` schema text (with dependencies) of a message kind."""
    return KINDS[kind].msgdef


def cdr_payloads(
    sec: NDArray[np.int32], nanosec: NDArray[np.uint32], frame_id: str, values: NDArray[np.float64]
) -> list[bytes]:
    """Encode n messages ``header + float64 fields`` as little-endian CDR, all at once.

    Layout: 4-byte encapsulation header (CDR_LE), then stamp.sec (int32), stamp.nanosec
    (uint32), frame_id (uint32 length incl. NUL, bytes, NUL), padding to 8 (alignment counts
    from after the encapsulation header), then the float64 fields.
    """
    name = frame_id.encode("utf-8") + b"\0"
    head = 12 + len(name)
    pad = -head % 8
    n, k = values.shape
    size = 4 + head + pad + 8 * k
    buf = np.zeros((n, size), dtype=np.uint8)
    buf[:, :4] = np.frombuffer(b"\x00\x01\x00\x00", dtype=np.uint8)
    buf[:, 4:8] = np.asarray(sec, dtype="<i4")[:, None].view(np.uint8)
    buf[:, 8:12] = np.asarray(nanosec, dtype="<u4")[:, None].view(np.uint8)
    buf[:, 12:16] = np.frombuffer(np.array([len(name)], dtype="<u4").tobytes(), dtype=np.uint8)
    buf[:, 16 : 16 + len(name)] = np.frombuffer(name, dtype=np.uint8)
    start = 4 + head + pad
    buf[:, start:] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(n, 8 * k)
    flat = buf.tobytes()
    return [flat[i * size : (i + 1) * size] for i in range(n)]


@cache
def _pool() -> descriptor_pool.DescriptorPool:
    f = descriptor_pb2.FileDescriptorProto(
        name="axlebox/msgs.proto", package="axlebox.msgs", syntax="proto3"
    )
    t = descriptor_pb2.FieldDescriptorProto

    def msg(name: str, fields: list[tuple[str, int, str | None, bool]]) -> None:
        m = f.message_type.add(name=name)
        for number, (fname, ftype, tname, repeated) in enumerate(fields, start=1):
            fd = m.field.add(
                name=fname,
                number=number,
                type=ftype,
                label=t.LABEL_REPEATED if repeated else t.LABEL_OPTIONAL,
            )
            if tname:
                fd.type_name = f".axlebox.msgs.{tname}"

    D, M = t.TYPE_DOUBLE, t.TYPE_MESSAGE
    msg("Time", [("sec", t.TYPE_INT32, None, False), ("nanosec", t.TYPE_UINT32, None, False)])
    msg("Header", [("stamp", M, "Time", False), ("frame_id", t.TYPE_STRING, None, False)])
    for name, comps in [("Vector3", "xyz"), ("Point", "xyz"), ("Quaternion", "xyzw")]:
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
        [("header", M, "Header", False)] + [(c, D, None, False) for c in ("a1", "b1", "a2", "b2")],
    )
    msg(
        "AxleBending",
        [("header", M, "Header", False)] + [(c, D, None, False) for c in ("bend1", "bend2")],
    )
    pool = descriptor_pool.DescriptorPool()
    pool.Add(f)
    return pool


@cache
def proto_class(kind: str) -> Any:
    """The generated protobuf message class of a kind (``axlebox.msgs.<Name>``)."""
    desc = _pool().FindMessageTypeByName(f"axlebox.msgs.{KINDS[kind].proto}")
    return message_factory.GetMessageClass(desc)


def nested(fields: list[str], row: NDArray[np.float64]) -> dict[str, Any]:
    """Field paths + values → nested dict (arrays for ``name[i]`` paths)."""
    out: dict[str, Any] = {}
    for path, value in zip(fields, row.tolist(), strict=True):
        *parents, leaf = path.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        if leaf.endswith("]"):
            node.setdefault(leaf[: leaf.index("[")], []).append(value)
        else:
            node[leaf] = value
    return out


def json_message(
    kind: str, sec: int, nanosec: int, frame_id: str, row: NDArray[np.float64]
) -> dict[str, Any]:
    """A JSON-encodable message dict mirroring the ROS field names."""
    msg = {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}}
    msg.update(nested(KINDS[kind].fields, row))
    return msg


@cache
def json_schema(kind: str) -> bytes:
    """JSON Schema (draft 2020-12) of a kind's JSON messages."""
    number = {"type": "number"}
    example = json_message(kind, 0, 0, "", np.zeros(len(KINDS[kind].fields)))

    def schema(node: Any) -> dict[str, Any]:
        if isinstance(node, dict):
            return {
                "type": "object",
                "properties": {k: schema(v) for k, v in node.items()},
                "required": list(node),
            }
        if isinstance(node, list):
            return {"type": "array", "items": number, "minItems": len(node), "maxItems": len(node)}
        if isinstance(node, str):
            return {"type": "string"}
        return (
            {"type": "integer"} if isinstance(node, int) and not isinstance(node, bool) else number
        )

    body = schema(example)
    body["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    body["title"] = KINDS[kind].ros_type
    body["properties"]["header"]["properties"]["stamp"]["properties"]["nanosec"]["minimum"] = 0
    return json.dumps(body, sort_keys=True).encode()
