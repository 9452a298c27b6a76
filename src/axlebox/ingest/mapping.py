"""Which message fields become which signals: built-in rules and TOML mapping files.

Built-in rules (no configuration needed)
----------------------------------------
The *place* of a signal comes from the topic: all segments but the last, joined by dots
(``/axlebox_fl/imu`` → ``axlebox_fl``; a one-segment topic is its own place). By message type
(matched on the last part of the schema name, so ``sensor_msgs/msg/Imu``, ``axlebox.msgs.Imu``
and ``Imu`` are the same):

==============================  ===================================================  ========
type                            signals                                              unit
==============================  ===================================================  ========
Imu                             ``<place>.acc.{x,y,z}`` (linear_acceleration),       m/s^2,
                                ``<place>.gyro.{x,y,z}`` (angular_velocity; left      rad/s
                                out when covariance[0] is −1 in every message)
Wrench[Stamped]                 ``<place>.force.*``, ``<place>.torque.*``            N, N*m
Twist[Stamped], last segment    ``<place>.speed`` (linear.x)                         m/s
``speed``
Twist[Stamped], otherwise       ``<place>.vel.*``, ``<place>.angvel.*``              m/s, rad/s
Accel[Stamped]                  ``<place>.acc.*``, ``<place>.angacc.*``              m/s^2, rad/s^2
Vector3[Stamped], Point[Stamped] ``<place>.<last>.{x,y,z}``                          (none)
Float64, Float32, Int*, UInt*   ``<place>.<last>`` (data)                            (none)
Float64MultiArray etc.          ``<place>.<last>.<i>`` (data[i], i = 0, 1, ...)       (none)
AxleStrain                      ``<place>.strain.{a1,b1,a2,b2}``                     1
AxleBending                     ``<place>.bend.{1,2}`` (bend1, bend2)                1
==============================  ===================================================  ========

Axle strain of the instrumented wheelset comes in one of two forms (what the force derivation,
:mod:`axlebox.process.forces`, reads): the rotating bridge pairs ``ws1_<side>.strain.{a1,b1,a2,b2}``
(bridges a and b 90° apart at section 1, outboard, and section 2, inboard of the wheel), or one
de-rotated, *signed* bending strain per section, ``ws1_<side>.bend.1`` (outboard) and
``ws1_<side>.bend.2`` (inboard), as many wheelset DAQs deliver it. Strain is dimensionless in
the table; a DAQ's other topics map to either form with a file (below), e.g.::

    [[signal]]
    topic = "/daq/wheelset/left"   # e.g. std_msgs/Float64MultiArray [outboard, inboard]
    field = "data[0]"
    name = "ws1_left.bend.1"
    from_unit = "ue"               # microstrain → strain

    [[signal]]
    topic = "/daq/wheelset/left"
    field = "data[1]"
    name = "ws1_left.bend.2"
    from_unit = "ue"

The simulator's ground-truth topics have their own rules: ``/truth/<ws>/contact`` →
``truth.<ws>.force.{x,y,z}`` (N), ``/truth/<ws>/irregularity`` → ``truth.<ws>.irr.{y,z}`` (m),
``/truth/distance`` → ``truth.distance`` (m).

Mapping files
-------------
A TOML file adds or replaces topics (a topic listed in the file uses only the file's signals)::

    [mapping]
    use_defaults = true            # keep the built-in rules for other topics (default true)
    ignore = ["/rosout"]           # never ingested, not listed as unknown
    require = ["/vehicle/speed"]   # the ride is refused when one of these is missing

    [[signal]]
    topic = "/imu_front_left"
    field = "linear_acceleration.z"  # dotted path, [i] for array elements; "data[*]" takes
                                     # every element of a sequence as <name>.0, <name>.1, ...
    name = "axlebox_fl.acc.z"
    from_unit = "g"                # converted to SI with UNIT_SCALES (here × 9.80665 → m/s^2)
    # or: unit = "m/s^2" with scale = 9.80665 and offset = 0.0 (value·scale + offset)
    interp = "linear"              # linear | previous | nearest (see axlebox.ingest.align)
    required = false               # true: refuse the ride when the topic is missing

Anything else in the file is an error (:class:`axlebox.errors.ConfigError`).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

from axlebox.errors import ConfigError
from axlebox.signals import truth_name

__all__ = [
    "INTERPOLATIONS",
    "UNIT_SCALES",
    "Mapping",
    "SignalSpec",
    "TopicMap",
    "default_mapping",
    "load_mapping",
    "short_type",
]

#: Interpolation kinds a signal may ask for (implemented in :mod:`axlebox.ingest.align`).
INTERPOLATIONS = ("linear", "previous", "nearest")

#: ``from_unit`` → (SI unit, factor): value_SI = value · factor.
UNIT_SCALES: MappingProxyType[str, tuple[str, float]] = MappingProxyType(
    {
        "m/s^2": ("m/s^2", 1.0),
        "g": ("m/s^2", 9.80665),
        "mm/s^2": ("m/s^2", 1e-3),
        "rad/s": ("rad/s", 1.0),
        "deg/s": ("rad/s", math.pi / 180.0),
        "rad": ("rad", 1.0),
        "deg": ("rad", math.pi / 180.0),
        "m/s": ("m/s", 1.0),
        "km/h": ("m/s", 1.0 / 3.6),
        "m": ("m", 1.0),
        "mm": ("m", 1e-3),
        "um": ("m", 1e-6),
        "N": ("N", 1.0),
        "kN": ("N", 1e3),
        "N*m": ("N*m", 1.0),
        "kN*m": ("N*m", 1e3),
        "1": ("1", 1.0),
        "strain": ("1", 1.0),
        "ue": ("1", 1e-6),
        "µε": ("1", 1e-6),
        "με": ("1", 1e-6),
        "microstrain": ("1", 1e-6),
    }
)

_SIGNAL_NAME = re.compile(r"^[a-z0-9_]+(\.[a-z0-9_]+)+$|^[a-z0-9_]+$")
_PLACE_CHARS = re.compile(r"[^a-z0-9_]+")


@dataclass(frozen=True)
class SignalSpec:
    """One signal taken from one field: ``value_SI = raw · scale + offset``.

    ``omit_if`` = (field, value): the signal is left out when that field equals ``value`` in
    every message (the ROS convention ``covariance[0] = -1`` for "not measured").
    """

    name: str
    field: str
    unit: str = ""
    scale: float = 1.0
    offset: float = 0.0
    interp: str = "linear"
    omit_if: tuple[str, float] | None = None


@dataclass(frozen=True)
class TopicMap:
    """The signals of one topic and where the rule came from (builtin, simulator, file)."""

    topic: str
    signals: tuple[SignalSpec, ...]
    rule: str


def short_type(schema_name: str) -> str:
    """``sensor_msgs/msg/Imu`` / ``axlebox.msgs.Imu`` → ``Imu``."""
    return re.split(r"[/.:]", schema_name)[-1] if schema_name else ""


def _place_and_leaf(topic: str) -> tuple[str, str]:
    parts = [_PLACE_CHARS.sub("_", p.lower()).strip("_") for p in topic.strip("/").split("/")]
    parts = [p for p in parts if p] or ["topic"]
    leaf = parts[-1]
    place = ".".join(parts[:-1]) if len(parts) > 1 else ""
    return place, leaf


def _join(*parts: str) -> str:
    return ".".join(p for p in parts if p)


def _xyz(place: str, quantity: str, prefix: str, unit: str, **kw: Any) -> list[SignalSpec]:
    return [SignalSpec(_join(place, quantity, ax), f"{prefix}.{ax}", unit, **kw) for ax in "xyz"]


def _imu(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    place = place or leaf
    acc_omit = ("linear_acceleration_covariance[0]", -1.0)
    gyro_omit = ("angular_velocity_covariance[0]", -1.0)
    return _xyz(place, "acc", "linear_acceleration", "m/s^2", omit_if=acc_omit) + _xyz(
        place, "gyro", "angular_velocity", "rad/s", omit_if=gyro_omit
    )


def _wrench(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    p = "wrench." if stamped else ""
    place = place or leaf
    return _xyz(place, "force", p + "force", "N") + _xyz(place, "torque", p + "torque", "N*m")


def _twist(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    p = "twist." if stamped else ""
    if leaf == "speed":
        return [SignalSpec(_join(place, "speed"), p + "linear.x", "m/s")]
    place = place or leaf
    return _xyz(place, "vel", p + "linear", "m/s") + _xyz(place, "angvel", p + "angular", "rad/s")


def _accel(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    p = "accel." if stamped else ""
    place = place or leaf
    return _xyz(place, "acc", p + "linear", "m/s^2") + _xyz(
        place, "angacc", p + "angular", "rad/s^2"
    )


def _vector(member: str) -> Callable[[str, str, bool], list[SignalSpec]]:
    def rule(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
        prefix = member if stamped else ""
        return [SignalSpec(_join(place, leaf, ax), _join(prefix, ax), "") for ax in "xyz"]

    return rule


def _scalar(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    return [SignalSpec(_join(place, leaf), "data", "")]


def _strain(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    place = place or leaf
    return [SignalSpec(_join(place, "strain", g), g, "1") for g in ("a1", "b1", "a2", "b2")]


def _bending(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    place = place or leaf
    return [SignalSpec(_join(place, "bend", k), f"bend{k}", "1") for k in "12"]


def _multiarray(place: str, leaf: str, stamped: bool) -> list[SignalSpec]:
    return [SignalSpec(_join(place, leaf), "data[*]", "")]


_SCALARS = (
    "Float64",
    "Float32",
    "Int8",
    "Int16",
    "Int32",
    "Int64",
    "UInt8",
    "UInt16",
    "UInt32",
    "UInt64",
)

# short type name -> (rule, stamped)
_TYPE_RULES: dict[str, tuple[Callable[[str, str, bool], list[SignalSpec]], bool]] = {
    "Imu": (_imu, True),
    "Wrench": (_wrench, False),
    "WrenchStamped": (_wrench, True),
    "Twist": (_twist, False),
    "TwistStamped": (_twist, True),
    "Accel": (_accel, False),
    "AccelStamped": (_accel, True),
    "Vector3": (_vector("vector"), False),
    "Vector3Stamped": (_vector("vector"), True),
    "Point": (_vector("point"), False),
    "PointStamped": (_vector("point"), True),
    "AxleStrain": (_strain, True),
    "AxleBending": (_bending, True),
    **dict.fromkeys(_SCALARS, (_scalar, False)),
    **dict.fromkeys((f"{t}MultiArray" for t in _SCALARS), (_multiarray, False)),
}

_TRUTH_WHEEL = re.compile(r"^/truth/(ws[12]_(?:left|right))/(contact|irregularity)$")


def _simulator_rule(topic: str, stype: str) -> TopicMap | None:
    """The simulator's ground-truth topics (see :mod:`axlebox.sim`)."""
    if topic == "/truth/distance" and stype == "PointStamped":
        return TopicMap(topic, (SignalSpec(truth_name("distance"), "point.x", "m"),), "simulator")
    m = _TRUTH_WHEEL.match(topic)
    if m is None:
        return None
    ws, what = m.groups()
    if what == "contact" and stype == "WrenchStamped":
        specs = tuple(_xyz(truth_name(ws), "force", "wrench.force", "N"))
        return TopicMap(topic, specs, "simulator")
    if what == "irregularity" and stype == "Vector3Stamped":
        specs = tuple(SignalSpec(truth_name(f"{ws}.irr.{ax}"), f"vector.{ax}", "m") for ax in "yz")
        return TopicMap(topic, specs, "simulator")
    return None


def builtin_rule(topic: str, schema_name: str) -> TopicMap | None:
    """The built-in mapping of one topic, or None when neither type nor topic is known."""
    stype = short_type(schema_name)
    sim = _simulator_rule(topic, stype)
    if sim is not None:
        return sim
    entry = _TYPE_RULES.get(stype)
    if entry is None:
        return None
    rule, stamped = entry
    place, leaf = _place_and_leaf(topic)
    return TopicMap(topic, tuple(rule(place, leaf, stamped)), "builtin")


@dataclass(frozen=True)
class Mapping:
    """Topic → signals: file entries first, then (if ``use_defaults``) the built-in rules."""

    topics: MappingProxyType[str, tuple[SignalSpec, ...]] = field(
        default_factory=lambda: MappingProxyType({})
    )
    use_defaults: bool = True
    ignore: frozenset[str] = frozenset()
    require: frozenset[str] = frozenset()
    source: str = "builtin"

    def resolve(self, topic: str, schema_name: str) -> TopicMap | None:
        """The signals of ``topic`` (None: not mapped, to be listed as unknown)."""
        if topic in self.ignore:
            return None
        if topic in self.topics:
            return TopicMap(topic, self.topics[topic], self.source)
        if self.use_defaults:
            return builtin_rule(topic, schema_name)
        return None


def default_mapping() -> Mapping:
    """The built-in mapping (standard types and the simulator's topics)."""
    return Mapping()


_MAPPING_KEYS = {"use_defaults", "ignore", "require"}
_SIGNAL_KEYS = {
    "topic",
    "field",
    "name",
    "unit",
    "from_unit",
    "scale",
    "offset",
    "interp",
    "required",
}


def _str_list(value: Any, what: str, where: str) -> frozenset[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(f"{where}: [mapping] {what} must be a list of topic strings")
    return frozenset(value)


def _signal(entry: Any, i: int, where: str) -> tuple[str, SignalSpec, bool]:
    at = f"{where}: [[signal]] #{i + 1}"
    if not isinstance(entry, dict):
        raise ConfigError(f"{at} must be a table")
    unknown = set(entry) - _SIGNAL_KEYS
    if unknown:
        raise ConfigError(
            f"{at}: unknown keys {sorted(unknown)}, expected some of {sorted(_SIGNAL_KEYS)}"
        )
    for key in ("topic", "field", "name"):
        if not isinstance(entry.get(key), str) or not entry[key]:
            raise ConfigError(f"{at}: {key!r} must be a non-empty string")
    name = entry["name"]
    if entry["field"].startswith("header.stamp."):
        raise ConfigError(
            f"{at}: field {entry['field']!r} is the header stamp, the time every sample is "
            "placed at (time_source), not a signal"
        )
    if not _SIGNAL_NAME.match(name):
        raise ConfigError(
            f"{at}: signal name {name!r} is not <place>.<quantity>.<axis> in lower case"
        )
    unit = entry.get("unit", "")
    scale = entry.get("scale", 1.0)
    offset = entry.get("offset", 0.0)
    if "from_unit" in entry:
        if "scale" in entry:
            raise ConfigError(f"{at}: give from_unit or scale, not both")
        fu = entry["from_unit"]
        if fu not in UNIT_SCALES:
            raise ConfigError(
                f"{at}: unknown from_unit {fu!r}, expected one of {sorted(UNIT_SCALES)}"
            )
        si, scale = UNIT_SCALES[fu]
        if unit and unit != si:
            raise ConfigError(f"{at}: from_unit {fu!r} converts to {si!r}, not {unit!r}")
        unit = si
    for key, val in (("scale", scale), ("offset", offset)):
        if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
            raise ConfigError(f"{at}: {key} must be a finite number, got {val!r}")
    if not isinstance(unit, str):
        raise ConfigError(f"{at}: unit must be a string")
    interp = entry.get("interp", "linear")
    if interp not in INTERPOLATIONS:
        raise ConfigError(f"{at}: interp must be one of {INTERPOLATIONS}, got {interp!r}")
    required = entry.get("required", False)
    if not isinstance(required, bool):
        raise ConfigError(f"{at}: required must be true or false")
    spec = SignalSpec(name, entry["field"], unit, float(scale), float(offset), interp)
    return entry["topic"], spec, required


def load_mapping(path: str | PathLike[str]) -> Mapping:
    """Read a TOML mapping file (format in the module docstring).

    Raises
    ------
    ConfigError
        If the file is missing, is not TOML, or has unknown keys or bad values.
    """
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: mapping file not found") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read mapping file: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    unknown = set(doc) - {"mapping", "signal"}
    if unknown:
        raise ConfigError(
            f"{p}: unknown tables {sorted(unknown)}, expected [mapping] and [[signal]]"
        )
    head = doc.get("mapping", {})
    if not isinstance(head, dict) or set(head) - _MAPPING_KEYS:
        raise ConfigError(f"{p}: [mapping] may only hold {sorted(_MAPPING_KEYS)}")
    use_defaults = head.get("use_defaults", True)
    if not isinstance(use_defaults, bool):
        raise ConfigError(f"{p}: [mapping] use_defaults must be true or false")
    ignore = _str_list(head.get("ignore", []), "ignore", str(p))
    require = set(_str_list(head.get("require", []), "require", str(p)))
    entries = doc.get("signal", [])
    if not isinstance(entries, list):
        raise ConfigError(f"{p}: signal must be an array of tables ([[signal]])")
    topics: dict[str, list[SignalSpec]] = {}
    names: set[str] = set()
    for i, entry in enumerate(entries):
        topic, spec, required = _signal(entry, i, str(p))
        if spec.name in names:
            raise ConfigError(f"{p}: signal {spec.name!r} is defined twice")
        names.add(spec.name)
        topics.setdefault(topic, []).append(spec)
        if required:
            require.add(topic)
    return Mapping(
        MappingProxyType({t: tuple(s) for t, s in topics.items()}),
        use_defaults,
        ignore,
        frozenset(require),
        f"mapping file {p.name}",
    )
