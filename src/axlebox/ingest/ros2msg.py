"""Parse ``ros2msg`` (and ``ros1msg``) schema text: the concatenated ``.msg`` definitions.

A schema is the root definition followed by its dependencies, each after a line of ``=`` and a
``MSG: pkg/Type`` line. Only what ingest needs is kept: field names, types and array kinds.
Constants and default values are skipped. ROS 1's ``time`` and ``duration`` become structs with
members ``sec`` and ``nanosec`` (as ``builtin_interfaces/Time`` in ROS 2).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

__all__ = [
    "PRIMITIVE_SIZES",
    "FieldDef",
    "MsgDefs",
    "leaf_fields",
    "normalize_type",
    "parse_ros2msg",
]

#: Size in bytes (= CDR alignment) of the numeric primitives.
PRIMITIVE_SIZES = {
    "bool": 1,
    "byte": 1,
    "char": 1,
    "uint8": 1,
    "int8": 1,
    "uint16": 2,
    "int16": 2,
    "uint32": 4,
    "int32": 4,
    "uint64": 8,
    "int64": 8,
    "float32": 4,
    "float64": 8,
}
STRINGS = ("string", "wstring")

_BUILTIN = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n",
    # ROS 1 primitives, as structs with the ROS 2 member names (so header.stamp.sec works)
    "ros1/msg/time": "uint32 sec\nuint32 nanosec\n",
    "ros1/msg/duration": "int32 sec\nint32 nanosec\n",
}
_ROS1_PRIMITIVES = {"time": "ros1/msg/time", "duration": "ros1/msg/duration"}
_SEPARATOR = re.compile(r"^=+\s*$")
_CONSTANT = re.compile(r"^\S+\s+[A-Za-z_]\w*\s*=")
_TYPE = re.compile(
    r"^(?P<base>[A-Za-z_][\w/]*)(?:<=(?P<sbound>\d+))?(?P<arr>\[(?P<alen><=)?(?P<n>\d*)\])?$"
)


@dataclass(frozen=True)
class FieldDef:
    """One field: ``array`` is None (scalar), N (fixed array of N) or -1 (sequence)."""

    name: str
    type: str
    array: int | None

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVE_SIZES

    @property
    def is_string(self) -> bool:
        return self.type in STRINGS


MsgDefs = dict[str, tuple[FieldDef, ...]]


def normalize_type(name: str, package: str = "") -> str:
    """``pkg/Type`` → ``pkg/msg/Type``; ``Header`` → ``std_msgs/msg/Header``; primitives kept."""
    if name in PRIMITIVE_SIZES or name in STRINGS:
        return name
    if name in _ROS1_PRIMITIVES:
        return _ROS1_PRIMITIVES[name]
    if name == "Header":
        return "std_msgs/msg/Header"
    parts = name.split("/")
    if len(parts) == 1:
        return f"{package}/msg/{name}" if package else name
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _parse_fields(text: str, package: str) -> tuple[FieldDef, ...]:
    fields = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or _CONSTANT.match(line):
            continue
        tokens = line.split()
        if len(tokens) < 2:
            raise ValueError(f"cannot parse field line {raw.strip()!r}")
        m = _TYPE.match(tokens[0])
        if m is None:
            raise ValueError(f"cannot parse field type {tokens[0]!r}")
        array: int | None = None
        if m.group("arr"):
            array = -1 if (m.group("alen") or not m.group("n")) else int(m.group("n"))
        fields.append(FieldDef(tokens[1], normalize_type(m.group("base"), package), array))
    return tuple(fields)


def parse_ros2msg(name: str, text: str) -> MsgDefs:
    """Parse schema text into ``{normalized type name: fields}``; the root is ``name``.

    Raises
    ------
    ValueError
        If a line cannot be parsed or a referenced type is not defined.
    """
    root = normalize_type(name)
    sections: list[tuple[str, list[str]]] = [(root, [])]
    for line in text.splitlines():
        if _SEPARATOR.match(line):
            sections.append(("", []))
            continue
        if not sections[-1][0] and line.startswith("MSG:"):
            sections[-1] = (normalize_type(line[4:].strip()), [])
            continue
        sections[-1][1].append(line)
    defs: MsgDefs = {}
    for tname, lines in sections:
        if not tname:
            continue
        package = tname.split("/")[0] if "/" in tname else ""
        defs[tname] = _parse_fields("\n".join(lines), package)
    for tname, body in _BUILTIN.items():
        defs.setdefault(tname, _parse_fields(body, "builtin_interfaces"))
    for tname in list(defs):
        for f in defs[tname]:
            if not (f.is_primitive or f.is_string) and f.type not in defs:
                raise ValueError(f"type {f.type!r} used by {tname} is not defined in the schema")
    return defs


def leaf_fields(defs: MsgDefs, root: str, *, max_array: int = 64) -> Iterator[tuple[str, str]]:
    """Yield ``(path, primitive type)`` of the numeric leaves reachable without sequences.

    Paths use dots for nesting and ``[i]`` for fixed-array elements, e.g.
    ``angular_velocity_covariance[0]``; arrays longer than ``max_array`` are left out.
    """

    def walk(tname: str, prefix: str, depth: int) -> Iterator[tuple[str, str]]:
        if depth > 16:
            return
        for f in defs[tname]:
            if f.array == -1 or f.is_string:
                continue
            names = [f.name] if f.array is None else [f"{f.name}[{i}]" for i in range(f.array)]
            if f.array is not None and f.array > max_array:
                continue
            for n in names:
                if f.is_primitive:
                    yield prefix + n, f.type
                else:
                    yield from walk(f.type, prefix + n + ".", depth + 1)

    yield from walk(normalize_type(root), "", 0)
