"""The vehicle file: parameters of the 7-body wagon model, read from TOML.

The built-in file ``fals.toml`` (an empty Fals wagon) documents every parameter and its source;
a user file overrides any subset of it. Unknown sections or keys and non-positive physical
quantities are :class:`~axlebox.errors.ConfigError` naming the file and the key. An optional
``[calibration]`` table holds strain-to-force matrices from a calibration rig
(:class:`Calibration`).

Beside it lie other built-in wagons (:data:`BUILTIN_VEHICLES`, :func:`builtin_vehicle`), each a
file that overrides a subset of ``fals.toml``: ``y25`` (the empty Fals on a Y25-like primary
suspension: Lenoir friction dampers and two-stage coil nests) and ``y25-loaded`` (the same,
loaded to 22.5 t per axle).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from axlebox.errors import ConfigError

__all__ = [
    "BUILTIN_VEHICLES",
    "CALIBRATED_WHEELS",
    "MAX_CALIBRATION_CONDITION",
    "Calibration",
    "G",
    "Vehicle",
    "builtin_vehicle",
    "default_vehicle_toml",
    "load_vehicle",
    "vehicle_from_dict",
]

G = 9.80665  # m/s^2, standard gravity


@dataclass(frozen=True)
class CarBody:
    mass: float
    inertia_pitch: float
    inertia_roll: float
    inertia_yaw: float


@dataclass(frozen=True)
class Geometry:
    wheelbase: float
    wheel_radius: float
    gauge: float
    contact_half_base: float
    journal_half_spacing: float
    suspension_half_spacing: float
    suspension_below_cg: float
    frame_sensor_x: float
    frame_sensor_below_cg: float


@dataclass(frozen=True)
class Unsprung:
    wheelset_mass: float
    axle_box_mass: float
    wheelset_yaw_inertia: float


@dataclass(frozen=True)
class Suspension:
    """Primary suspension per axle box; the vertical force on the car body (+ up) is

    F = k₁·d + k₂·max(d − d₂, 0) + c·ḋ + μ·|k₁·d + k₂·max(d − d₂, 0)|·tanh(ḋ/v_ε)

    with d the spring deflection from its free length (compression positive) and ḋ its rate:
    outer coils k₁ (``vertical_stiffness``), inner coils k₂ (``second_stage_stiffness``)
    engaging beyond d₂ (``second_stage_deflection``), viscous c (``vertical_damping``) and a
    Lenoir friction damper whose friction is μ (``friction_coefficient``) times the spring
    force, a Coulomb law regularised over v_ε (``friction_velocity``). μ = 0 and k₂ = 0 (the
    defaults) give the linear spring-damper of the paper.
    """

    vertical_stiffness: float
    vertical_damping: float
    lateral_stiffness: float
    lateral_damping: float
    longitudinal_stiffness: float
    longitudinal_damping: float
    friction_coefficient: float = 0.0
    friction_velocity: float = 0.005
    second_stage_stiffness: float = 0.0
    second_stage_deflection: float = 0.04

    @property
    def has_friction(self) -> bool:
        """Whether the Lenoir friction damper is on (μ > 0)."""
        return self.friction_coefficient > 0.0

    @property
    def has_second_stage(self) -> bool:
        """Whether the coil nest is two-stage (k₂ > 0)."""
        return self.second_stage_stiffness > 0.0

    def spring_force(self, deflection: float) -> float:
        """Static force of one coil nest at ``deflection`` (m from free length, + compression)."""
        extra = max(deflection - self.second_stage_deflection, 0.0)
        return self.vertical_stiffness * deflection + self.second_stage_stiffness * extra

    def spring_deflection(self, force: float) -> float:
        """Inverse of :meth:`spring_force` (piecewise linear, monotonic), m.

        d = F/k₁ while F ≤ k₁·d₂ (inner coils free), else d₂ + (F − k₁·d₂)/(k₁ + k₂).
        """
        k1 = self.vertical_stiffness
        if not self.has_second_stage or force <= k1 * self.second_stage_deflection:
            return force / k1
        d2 = self.second_stage_deflection
        return d2 + (force - k1 * d2) / (k1 + self.second_stage_stiffness)


@dataclass(frozen=True)
class Track:
    mass: float
    stiffness: float
    damping: float


@dataclass(frozen=True)
class Contact:
    hertz_coefficient: float
    creep_longitudinal: float
    creep_lateral: float
    conicity: float
    flange_clearance: float
    flange_stiffness: float


@dataclass(frozen=True)
class Axle:
    diameter: float
    bore: float
    youngs_modulus: float
    section_outboard: float
    section_inboard: float

    @property
    def section_modulus(self) -> float:
        """Bending section modulus W = π(d⁴ − dᵢ⁴)/(32 d) (solid axle: πd³/32), m³."""
        import math

        return math.pi * (self.diameter**4 - self.bore**4) / (32.0 * self.diameter)


@dataclass(frozen=True)
class Sensors:
    acc_noise: float
    acc_bias: float
    gyro_noise: float
    gyro_bias: float
    strain_noise: float
    strain_bias: float
    speed_noise: float


Matrix2 = tuple[tuple[float, float], tuple[float, float]]
#: Wheels a calibration-rig matrix may be given for (the instrumented wheelset's).
CALIBRATED_WHEELS = ("ws1_left", "ws1_right")
#: Largest condition number accepted for a calibration-rig matrix.
MAX_CALIBRATION_CONDITION = 1e6


@dataclass(frozen=True)
class Calibration:
    """Strain-to-force matrices of a calibration rig, per wheel of wheelset 1 (optional).

    ``K`` maps the two sections' bending strains (dimensionless; the signed ``bend`` channels,
    or the bridge pairs' magnitudes) to the journal (axle-box) load P and the lateral contact
    force Y (+ towards the left rail), N: ``[P, Y]ᵀ = K·[ε₁, ε₂]ᵀ``, ε₁ outboard, ε₂ inboard.
    The vertical contact force is then ``Q = P + ½·m_ws·a_z`` as without a matrix (a rig that
    loads the wheel at rest measures ``P = Q − ½·m_ws·g``). None: the lever arms of the
    vehicle file (:func:`axlebox.process.forces.calibration_matrix`).
    """

    ws1_left: Matrix2 | None = None
    ws1_right: Matrix2 | None = None


@dataclass(frozen=True)
class Vehicle:
    """All parameters of the wagon model (SI units). Build with :func:`load_vehicle`."""

    name: str
    car_body: CarBody
    geometry: Geometry
    unsprung: Unsprung
    suspension: Suspension
    track: Track
    contact: Contact
    axle: Axle
    sensors: Sensors
    source: str = "built-in"
    calibration: Calibration = Calibration()

    @property
    def wheel_end_mass(self) -> float:
        """Unsprung mass per wheel end: half a wheelset plus one axle box, kg."""
        return 0.5 * self.unsprung.wheelset_mass + self.unsprung.axle_box_mass

    @property
    def total_mass(self) -> float:
        """Mass carried by the four wheels (car body + unsprung), kg."""
        return self.car_body.mass + 4.0 * self.wheel_end_mass

    @property
    def static_wheel_load(self) -> float:
        """Static vertical wheel load m·g/4 on level track, N."""
        return self.total_mass * G / 4.0

    @property
    def static_spring_force(self) -> float:
        """Static force in each primary coil nest on level track: m_c·g/4, N."""
        return self.car_body.mass * G / 4.0

    @property
    def static_deflection(self) -> float:
        """Static deflection of each primary coil nest from its free length, m."""
        return self.suspension.spring_deflection(self.static_spring_force)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a plain nested dict (the TOML layout).

        The keys of a structure that is switched off (``friction_*`` while μ = 0,
        ``second_stage_*`` while k₂ = 0, ``[calibration]`` without rig matrices) are left
        out, so the linear wagon is described, and
        its rides' ``axlebox.vehicle`` metadata written, exactly as before those keys existed;
        :func:`vehicle_from_dict` reads such a dict back to the same vehicle.
        """
        out = dataclasses.asdict(self)
        out["vehicle"] = {"name": out.pop("name")}
        out.pop("source")
        rig = {k: [list(row) for row in m] for k, m in out.pop("calibration").items() if m}
        if rig:
            out["calibration"] = rig
        susp = out["suspension"]
        for prefix, on in (
            ("friction_", self.suspension.has_friction),
            ("second_stage_", self.suspension.has_second_stage),
        ):
            if not on:
                for key in [k for k in susp if k.startswith(prefix)]:
                    del susp[key]
        return out

    def updated(self, values: dict[str, dict[str, Any]], *, source: str | None = None) -> Vehicle:
        """A copy with some keys changed, checked like a vehicle file.

        ``values`` has the TOML layout, e.g.
        ``v.updated({"suspension": {"friction_coefficient": 0.05}})``.
        """
        merged = self.to_dict()
        for section, entries in values.items():
            if not isinstance(entries, dict):
                raise ConfigError(f"{source or self.source}: [{section}] must be a table")
            merged.setdefault(section, {}).update(entries)
        return vehicle_from_dict(merged, source=source or f"{self.source} (updated)")


_SECTIONS: dict[str, type] = {
    "car_body": CarBody,
    "geometry": Geometry,
    "unsprung": Unsprung,
    "suspension": Suspension,
    "track": Track,
    "contact": Contact,
    "axle": Axle,
    "sensors": Sensors,
}
_MAY_BE_ZERO = {
    "bore",
    "acc_noise",
    "acc_bias",
    "gyro_noise",
    "gyro_bias",
    "strain_noise",
    "strain_bias",
    "speed_noise",
    "vertical_damping",
    "lateral_damping",
    "longitudinal_damping",
    "damping",
    "frame_sensor_x",
    "frame_sensor_below_cg",
    "suspension_below_cg",
    "friction_coefficient",
    "second_stage_stiffness",
}
_BUILTIN_FILES = {"fals": "fals.toml", "y25": "y25.toml", "y25-loaded": "y25-loaded.toml"}
BUILTIN_VEHICLES = tuple(_BUILTIN_FILES)


def _calibration(entries: Any, where: str) -> Calibration:
    """The ``[calibration]`` table: per wheel a finite, well-conditioned 2×2 matrix."""
    if not isinstance(entries, dict):
        raise ConfigError(f"{where}: [calibration] must be a table")
    matrices: dict[str, Matrix2] = {}
    for wheel, value in entries.items():
        if wheel not in CALIBRATED_WHEELS:
            raise ConfigError(
                f"{where}: unknown key calibration.{wheel}; expected "
                f"{' or '.join(CALIBRATED_WHEELS)}"
            )
        key = f"calibration.{wheel}"
        rows = value if isinstance(value, list | tuple) else None
        if (
            rows is None
            or len(rows) != 2
            or not all(isinstance(r, list | tuple) and len(r) == 2 for r in rows)
        ):
            raise ConfigError(
                f"{where}: {key} must be a 2x2 matrix [[k11, k12], [k21, k22]] (N per unit "
                f"strain), got {value!r}"
            )
        flat = [x for r in rows for x in r]
        if any(isinstance(x, bool) or not isinstance(x, int | float) for x in flat):
            raise ConfigError(f"{where}: {key} must hold numbers only, got {value!r}")
        if not all(math.isfinite(x) for x in flat):
            raise ConfigError(f"{where}: {key} must hold finite numbers, got {value!r}")
        a, b, c, d = (float(x) for x in flat)
        cond = _condition(a, b, c, d)
        if not cond <= MAX_CALIBRATION_CONDITION:
            raise ConfigError(
                f"{where}: {key} is singular or ill-conditioned (condition number {cond:.3g}, "
                f"at most {MAX_CALIBRATION_CONDITION:.0e}): its rows cannot separate the "
                "vertical and the lateral force"
            )
        matrices[wheel] = ((a, b), (c, d))
    return Calibration(**matrices)


def _condition(a: float, b: float, c: float, d: float) -> float:
    """2-norm condition number of [[a, b], [c, d]] (inf when singular), without numpy."""
    # singular values: s² are the eigenvalues of MᵀM, s_max·s_min = |det|
    frob2 = a * a + b * b + c * c + d * d
    det = abs(a * d - b * c)
    if det == 0.0 or not math.isfinite(frob2):
        return math.inf
    root = math.sqrt(max(frob2 * frob2 - 4.0 * det * det, 0.0))
    s_max = math.sqrt((frob2 + root) / 2.0)
    return s_max * s_max / det


def default_vehicle_toml() -> str:
    """The text of the built-in vehicle file (a documented starting point for your own)."""
    return resources.files("axlebox").joinpath("fals.toml").read_text(encoding="utf-8")


def builtin_vehicle(name: str) -> Vehicle:
    """One of the built-in wagons (:data:`BUILTIN_VEHICLES`).

    ``fals`` is the default empty Fals with a linear primary suspension; ``y25`` the empty Fals
    on a Y25-like primary (Lenoir friction dampers, two-stage coil nests); ``y25-loaded`` the
    same wagon loaded to 22.5 t per axle (inner coils engaged at rest).
    """
    if name not in _BUILTIN_FILES:
        raise ConfigError(
            f"unknown built-in vehicle {name!r}; expected one of {', '.join(BUILTIN_VEHICLES)}"
        )
    if name == "fals":
        return load_vehicle()
    text = resources.files("axlebox").joinpath(_BUILTIN_FILES[name]).read_text(encoding="utf-8")
    where = f"built-in {_BUILTIN_FILES[name]}"
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:  # pragma: no cover - shipped files are tested
        raise ConfigError(f"{where}: not valid TOML ({err})") from err
    return vehicle_from_dict(values, source=where)


def load_vehicle(path: Path | str | None = None) -> Vehicle:
    """Read a vehicle file; keys it does not set keep the built-in Fals values.

    Parameters
    ----------
    path
        A TOML file laid out like ``fals.toml`` (``axlebox.vehicle.default_vehicle_toml()``),
        or None for the built-in wagon.

    Raises
    ------
    ConfigError
        The file is missing, is not TOML, has unknown sections/keys or invalid values.
    """
    if path is None:
        return vehicle_from_dict({}, source="built-in fals.toml")
    where = str(path)
    try:
        user = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{where}: vehicle file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{where}: cannot read vehicle file ({err})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML ({err})") from err
    return vehicle_from_dict(user, source=where)


@functools.lru_cache(maxsize=1)
def _builtin_values() -> dict[str, Any]:
    """The built-in vehicle file, parsed once (every ride's recorded vehicle starts from it)."""
    return tomllib.loads(default_vehicle_toml())


def vehicle_from_dict(values: dict[str, Any], *, source: str) -> Vehicle:
    """Build a :class:`Vehicle` from a nested dict (the TOML layout, e.g. ``Vehicle.to_dict()``
    as stored in a ride's ``axlebox.vehicle`` metadata); unset keys keep the built-in values.
    """
    base = copy.deepcopy(_builtin_values())
    where = source
    values = dict(values)
    calibration = _calibration(values.pop("calibration", {}), where)
    for section, entries in values.items():
        if section not in base:
            raise ConfigError(
                f"{where}: unknown section [{section}]; expected one of {', '.join(sorted(base))}"
            )
        if not isinstance(entries, dict):
            raise ConfigError(f"{where}: [{section}] must be a table")
        for key, value in entries.items():
            if key not in base[section]:
                raise ConfigError(f"{where}: unknown key {section}.{key}")
            base[section][key] = value
    parts: dict[str, Any] = {}
    for section, cls in _SECTIONS.items():
        kwargs = {}
        for field in dataclasses.fields(cls):
            value = base[section][field.name]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(
                    f"{where}: {section}.{field.name} must be a number, got {value!r}"
                )
            value = float(value)
            if value < 0 or (value == 0 and field.name not in _MAY_BE_ZERO):
                raise ConfigError(f"{where}: {section}.{field.name} must be positive, got {value}")
            kwargs[field.name] = value
        parts[section] = cls(**kwargs)
    vehicle = Vehicle(
        name=str(base["vehicle"].get("name", "vehicle")),
        source=where,
        calibration=calibration,
        **parts,
    )
    g = vehicle.geometry
    if g.journal_half_spacing <= g.contact_half_base:
        raise ConfigError(
            f"{where}: geometry.journal_half_spacing ({g.journal_half_spacing}) must "
            f"exceed contact_half_base ({g.contact_half_base}): journals are outboard"
        )
    a = vehicle.axle
    if not 0 < a.section_outboard < g.journal_half_spacing - g.contact_half_base:
        raise ConfigError(
            f"{where}: axle.section_outboard must lie between journal and wheel "
            f"(0..{g.journal_half_spacing - g.contact_half_base} m)"
        )
    if a.section_inboard <= g.journal_half_spacing - g.contact_half_base:
        raise ConfigError(
            f"{where}: axle.section_inboard must lie inboard of the wheel "
            f"(> {g.journal_half_spacing - g.contact_half_base} m from the journal)"
        )
    if a.bore >= a.diameter:
        raise ConfigError(f"{where}: axle.bore must be smaller than axle.diameter")
    s = vehicle.suspension
    if not s.friction_coefficient < 1.0:
        raise ConfigError(
            f"{where}: suspension.friction_coefficient must be below 1 (Lenoir links: "
            f"0.07-0.1), got {s.friction_coefficient}"
        )
    return vehicle
