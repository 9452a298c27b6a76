"""The model file: the JSON contract between ``axlebox fit`` and ``axlebox reconstruct``.

Layout (``schema = "axlebox.model"``, ``schema_version = 2``)::

    {"schema": "axlebox.model", "schema_version": 2, "software_version": "…",
     "rate_hz": 150.0, "identification_rides": […], "validation_rides": […],
     "domain": {"speed_mps": [lo, hi], "wheel_load_n": …, "vehicle": {…},
                "builds": [{"wheel_load_n": …, "vehicle": {…}}, …], "rms": {…}},
     "targets": [ {"name": "ws1_left.force.z", "method": "miso" | "fir" | "narx" | "siso",
                   "inverse": {…the method's inverse, its to_dict()…},
                   "highpass_hz": 0.3, "validation": {"pearson": …, "rides": […]},
                   "uncertainty": {"model": "(a + b*speed) * edge_factor", "a": …, "b": …,
                                   "edge_s": […], "edge_factor": […],
                                   "sensor_tolerance": {"scale": …, "cross_axis": …,
                                                        "misalignment_rad": …, "draws": …},
                                   "own_installation": {"vehicles": […], "a": …, …},
                                   …}} ],
     "candidates": [ {"target": …, "method": …, "description": …, "pearson": …} ]}

A ``siso`` target's ``inverse`` is ``{"filter": {…Inverse…}, "model": {…PolyModel…},
"output": "axlebox_fl.acc.z", "offset": …, "structure": "arx(na=…)"}``. Version 1 files (the
SISO parts at the target's top level) are read too, and so are files whose ``uncertainty``
has no edge zones (``edge_s``, ``edge_factor``: written before them; the band is then one
width up to the ends), or no ``sensor_tolerance`` (calibrated on the held-out rides as
recorded: for the identification rides' own sensors; recorded, not read back) or no
``own_installation`` (that band, for rides of the identification rides' vehicles: every ride
then gets the entry's top-level band).

Never pickle: every number is plain JSON, so the file is portable and diffable.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from axlebox import __version__
from axlebox.atomic import atomic_write_text
from axlebox.errors import ConfigError
from axlebox.process.fitbase import Candidate
from axlebox.process.methods import BLEND, METHODS, read_inverse
from axlebox.process.targets import Target

__all__ = ["MAX_BYTES", "SCHEMA", "SCHEMA_VERSION", "ModelFile", "load_model", "save_model"]

SCHEMA = "axlebox.model"
SCHEMA_VERSION = 2
#: Versions :func:`load_model` reads
READABLE_VERSIONS = (1, 2)

#: The largest model file read (a six-target model is ~0.5 MB).
MAX_BYTES = 64 * 2**20
#: Upper bounds of the integers that size an allocation (samples, lags, orders).
_INT_LIMITS = {
    "preview": 100_000,
    "align": 100_000,
    "lags": 1_000,
    "highpass_order": 20,
    "nk": 1_000,
}
#: Fields that may legitimately hold NaN (scores and statistics, never used to reconstruct).
_MAY_BE_NAN = frozenset({"noise_variance", "covariance", "report", "validation", "pearson"})


@dataclass(frozen=True)
class ModelFile:
    """A loaded model file."""

    targets: tuple[Target, ...]
    rate_hz: float
    identification_rides: tuple[str, ...]
    validation_rides: tuple[str, ...]
    candidates: tuple[Candidate, ...]
    sha256: str = ""
    software_version: str = __version__
    #: What the model was fitted on (:mod:`axlebox.process.domain`); empty: unknown
    domain: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "software_version": self.software_version,
            "rate_hz": self.rate_hz,
            "identification_rides": list(self.identification_rides),
            "validation_rides": list(self.validation_rides),
            "domain": dict(self.domain),
            "targets": [t.to_dict() for t in self.targets],
            "candidates": [
                {
                    "target": c.target,
                    "method": c.method,
                    "description": c.description,
                    "pearson": c.pearson,
                }
                for c in self.candidates
            ],
        }


def _finite(x: Any) -> Any:
    """NaN and ±inf (a failed candidate's score) as null: strict JSON, readable everywhere."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def save_model(model: ModelFile, path: str | PathLike[str]) -> Path:
    """Write the model file atomically (temp file + rename); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(_finite(model.to_dict()), indent=1, allow_nan=False) + "\n"
    return atomic_write_text(p, text)


def load_model(path: str | PathLike[str]) -> ModelFile:
    """Read a model file and check all of it; :class:`ConfigError` naming the file and key.

    Checked before anything is reconstructed: size (:data:`MAX_BYTES`), strict JSON (no
    ``NaN``/``Infinity``, no overflowing numbers), schema and version, ``rate_hz``, every
    coefficient finite, every integer that sizes an allocation (preview, lags, orders) in
    range, and each target's own structure (shapes, methods, feature kinds).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_BYTES:
            raise ConfigError(f"{p}: model file of {size} bytes exceeds the {MAX_BYTES} limit")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: model file not found") from None
    except OSError as err:
        raise ConfigError(f"{p}: cannot read model file ({err.strerror})") from err

    def constant(name: str) -> Any:
        raise ConfigError(f"{p}: {name} is not a number a model file may hold")

    def number(text: str) -> float:
        value = float(text)
        if not math.isfinite(value):
            raise ConfigError(f"{p}: number {text[:40]} is out of range")
        return value

    try:
        d = json.loads(raw, parse_constant=constant, parse_float=number)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"{p}: not a JSON model file ({err})") from err
    except RecursionError:
        raise ConfigError(f"{p}: not a model file (JSON nested too deep)") from None
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise ConfigError(f"{p}: not an axlebox model file (schema {SCHEMA!r} expected)")
    version = d.get("schema_version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise ConfigError(
            f"{p}: model schema version {version!r} is not supported (this axlebox reads "
            f"{', '.join(map(str, READABLE_VERSIONS))})"
        )
    rate = d.get("rate_hz")
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate <= 10_000:
        raise ConfigError(f"{p}: rate_hz must be a number in (0, 10000], got {rate!r}")
    if not isinstance(d.get("targets"), list) or not d["targets"]:
        raise ConfigError(f"{p}: targets must be a non-empty list")
    try:
        targets = tuple(_target(t, version, where=p) for t in d["targets"])
        for i, t in enumerate(targets):
            _check_values(t, f"targets[{i}]", where=p)
            _check_rate(t, float(rate), f"targets[{i}]", where=p)
        cands = tuple(
            Candidate(
                c["target"],
                c["method"],
                c["description"],
                float("nan") if c["pearson"] is None else float(c["pearson"]),
            )
            for c in d.get("candidates", [])
        )
        return ModelFile(
            targets,
            float(rate),
            tuple(str(r) for r in d["identification_rides"]),
            tuple(str(r) for r in d["validation_rides"]),
            cands,
            hashlib.sha256(raw).hexdigest(),
            str(d.get("software_version", "")),
            _domain(d.get("domain") or {}, where=p),
        )
    except ConfigError:
        raise
    except Exception as err:  # any malformed entry: the file is the problem
        raise ConfigError(f"{p}: invalid model file ({type(err).__name__}: {err})") from err


def _target(d: Any, version: int, *, where: Path) -> Target:
    """One ``targets`` entry, read through the method registry."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: a targets entry must be an object")
    name, method = d.get("name"), d.get("method")
    if not isinstance(method, str) or method not in (*METHODS, BLEND):
        known = ", ".join([*METHODS, BLEND])
        raise ConfigError(
            f"{where}: unknown method {method!r} for target {name!r} (known: {known})"
        )
    inverse = d.get("inverse")
    if version == 1 and method == "siso":  # the SISO parts sat at the target's top level
        inverse = {
            "filter": inverse,
            "model": d.get("model"),
            "output": d.get("output"),
            "offset": d.get("offset", 0.0),
            "structure": (d.get("validation") or {}).get("structure", ""),
        }
    if not isinstance(inverse, dict):
        raise ConfigError(f"{where}: target {name!r} has no inverse object")
    try:
        return Target(
            name=str(name),
            method=str(method),
            inverse=read_inverse(method, inverse),
            highpass_hz=d.get("highpass_hz"),
            validation=dict(d.get("validation") or {}),
            uncertainty=_uncertainty(d.get("uncertainty") or {}, where, str(name)),
        )
    except (KeyError, TypeError, ValueError) as err:
        if isinstance(err, ConfigError):
            raise
        raise ConfigError(f"{where}: invalid target entry {name!r} ({err!r})") from err


def _uncertainty(d: Any, where: Path, name: str) -> dict[str, Any]:
    """The ``uncertainty`` entry of a target, checked: σ(v) = a + b·v positive on its range."""
    if not d:
        return {}
    try:
        a, b = float(d["a"]), float(d["b"])
        lo, hi = (float(x) for x in d["speed_range_mps"])
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{where}: invalid uncertainty of target {name!r} ({err!r})") from err
    ok = all(np.isfinite([a, b, lo, hi])) and 0 <= lo <= hi and a + b * lo > 0 and a + b * hi > 0
    if not ok:
        raise ConfigError(
            f"{where}: uncertainty of target {name!r} must be finite and positive on its speeds"
        )
    if "edge_s" in d or "edge_factor" in d:  # absent in files before the edge zones: factor 1
        zones, factors = d.get("edge_s"), d.get("edge_factor")
        try:
            z = np.asarray(zones, dtype=np.float64)
            g = np.asarray(factors, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ConfigError(
                f"{where}: invalid uncertainty edge zones of target {name!r} ({err!r})"
            ) from err
        ok = (
            z.ndim == g.ndim == 1
            and z.shape == g.shape
            and 0 < z.size <= 100
            and bool(np.isfinite(z).all() and np.isfinite(g).all())
            and bool((z > 0).all() and (np.diff(z) > 0).all() and (g > 0).all())
        )
        if not ok:
            raise ConfigError(
                f"{where}: uncertainty of target {name!r}: edge_s must be increasing positive "
                f"seconds and edge_factor as many positive factors"
            )
    own = d.get("own_installation")
    if own is not None:
        vehicles = own.get("vehicles") if isinstance(own, dict) else None
        if not (
            isinstance(vehicles, list) and vehicles and all(isinstance(v, str) for v in vehicles)
        ):
            raise ConfigError(
                f"{where}: uncertainty of target {name!r}: own_installation must be an "
                f"uncertainty entry with a non-empty list of vehicle ids"
            )
        _uncertainty({k: v for k, v in own.items() if k != "vehicles"}, where, name)
    return dict(d)


def _domain(d: Any, *, where: Path) -> dict[str, Any]:
    """The ``domain`` entry: speeds and wheel load as numbers, an RMS range per channel."""

    def pair(x: Any, key: str) -> list[float]:
        if (
            not isinstance(x, list)
            or len(x) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in x)
            or not 0 <= x[0] <= x[1]
        ):
            raise ConfigError(f"{where}: domain.{key} must be [low, high] with 0 <= low <= high")
        return [float(x[0]), float(x[1])]

    if not isinstance(d, dict):
        raise ConfigError(f"{where}: domain must be an object")
    if not d:  # a model file from before the domain was recorded: unknown, not "inside"
        return {}
    speed = d.get("speed_mps")
    rms = d.get("rms") or {}
    if not isinstance(rms, dict):
        raise ConfigError(f"{where}: domain.rms must be an object")
    builds = d.get("builds") or []
    if not isinstance(builds, list) or not all(isinstance(b, dict) for b in builds):
        raise ConfigError(f"{where}: domain.builds must be a list of objects")
    return {
        "speed_mps": None if speed is None else pair(speed, "speed_mps"),
        **_build(d, where, "domain"),
        "builds": [_build(b, where, f"domain.builds[{i}]") for i, b in enumerate(builds)],
        "rms": {str(c): pair(v, f"rms.{c}") for c, v in rms.items()},
    }


def _build(d: Mapping[str, Any], where: Path, key: str) -> dict[str, Any]:
    """One build's ``wheel_load_n`` (positive) and ``vehicle`` (parameter → number), or None."""
    load, vehicle = d.get("wheel_load_n"), d.get("vehicle")
    if load is not None and (
        isinstance(load, bool) or not isinstance(load, int | float) or load <= 0
    ):
        raise ConfigError(f"{where}: {key}.wheel_load_n must be a positive number")
    if vehicle is not None and (
        not isinstance(vehicle, dict)
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in vehicle.values())
    ):
        raise ConfigError(f"{where}: {key}.vehicle must map parameter names to numbers")
    return {
        "wheel_load_n": None if load is None else float(load),
        "vehicle": None if vehicle is None else {str(k): float(v) for k, v in vehicle.items()},
    }


def _check_values(value: Any, key: str, *, where: Path) -> None:
    """Every number reachable from a loaded target finite; size-giving integers in range."""
    name = key.rpartition(".")[2].partition("[")[0]
    if name in _MAY_BE_NAN or value is None or isinstance(value, str | bool | Mapping):
        return
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _check_values(getattr(value, f.name), f"{key}.{f.name}", where=where)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            raise ConfigError(f"{where}: {key} holds NaN, infinite or null values")
        if value.dtype.kind == "O":
            raise ConfigError(f"{where}: {key} must hold numbers only")
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {key} must be a finite number, got {value!r}")
    elif isinstance(value, int):
        limit = _INT_LIMITS.get(name)
        if (value < 0 and name != "align") or (limit is not None and abs(value) > limit):
            bound = f"0 to {limit}" if limit is not None else "not negative"
            raise ConfigError(f"{where}: {key} must be {bound}, got {value}")
    elif isinstance(value, tuple | list):
        for i, v in enumerate(value):
            _check_values(v, f"{key}[{i}]", where=where)


def _fields(value: Any, key: str) -> Iterator[tuple[str, str, Any]]:
    """``(key, field name, value)`` of every field of a dataclass tree, depth first."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            yield f"{key}.{f.name}", f.name, v
            yield from _fields(v, f"{key}.{f.name}")


def _check_rate(target: Target, rate_hz: float, key: str, *, where: Path) -> None:
    """Every sample time in a target (a SISO inverse's and model's) is the file's; every
    high-pass below Nyquist."""
    for path, name, value in _fields(target, key):
        if name in ("ts", "Ts") and value is not None and abs(value * rate_hz - 1.0) > 1e-6:
            raise ConfigError(
                f"{where}: {path} is {value!r} s, but the file's rate_hz is {rate_hz:g}"
            )
        if name == "highpass_hz" and value is not None and not 0.0 < value < rate_hz / 2:
            raise ConfigError(f"{where}: {path} must be in (0, {rate_hz / 2:g}) Hz")
