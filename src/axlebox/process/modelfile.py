"""The model file: the JSON contract between ``axlebox fit`` and ``axlebox reconstruct``.

Layout (``schema = "axlebox.model"``, ``schema_version = 1``)::

    {"schema": "axlebox.model", "schema_version": 1, "software_version": "…",
     "rate_hz": 150.0, "identification_rides": […], "validation_rides": […],
     "targets": [ {"name": "ws1_left.force.z", "method": "miso" | "fir" | "siso",
                   "inverse": {…}, "model": {…PolyModel…, siso only}, "output": "…",
                   "highpass_hz": 0.3, "validation": {"pearson": …, "rides": […]}} ],
     "candidates": [ {"target": …, "method": …, "description": …, "pearson": …} ]}

Never pickle: every number is plain JSON, so the file is portable and diffable.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

from axlebox import __version__
from axlebox.atomic import atomic_write_text
from axlebox.errors import ConfigError
from axlebox.process.fit import Candidate, FitResult
from axlebox.process.targets import Target

__all__ = ["SCHEMA", "SCHEMA_VERSION", "ModelFile", "load_model", "save_model"]

SCHEMA = "axlebox.model"
SCHEMA_VERSION = 1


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

    @classmethod
    def from_fit(cls, result: FitResult, *, rate_hz: float) -> ModelFile:
        return cls(
            result.targets, rate_hz, result.identification, result.validation, result.candidates
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "software_version": self.software_version,
            "rate_hz": self.rate_hz,
            "identification_rides": list(self.identification_rides),
            "validation_rides": list(self.validation_rides),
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
    """Read a model file; :class:`ConfigError` naming the file when it is not one."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: model file not found") from None
    except OSError as err:
        raise ConfigError(f"{p}: cannot read model file ({err.strerror})") from err
    try:
        d = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"{p}: not a JSON model file ({err})") from err
    if not isinstance(d, dict) or d.get("schema") != SCHEMA:
        raise ConfigError(f"{p}: not an axlebox model file (schema {SCHEMA!r} expected)")
    if d.get("schema_version") != SCHEMA_VERSION:
        raise ConfigError(
            f"{p}: model schema version {d.get('schema_version')!r} is not "
            f"supported (expected {SCHEMA_VERSION})"
        )
    try:
        targets = tuple(Target.from_dict(t, where=str(p)) for t in d["targets"])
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
            float(d["rate_hz"]),
            tuple(d["identification_rides"]),
            tuple(d["validation_rides"]),
            cands,
            hashlib.sha256(raw).hexdigest(),
            str(d.get("software_version", "")),
        )
    except ConfigError:
        raise
    except Exception as err:  # any malformed entry: the file is the problem
        raise ConfigError(f"{p}: invalid model file ({type(err).__name__}: {err})") from err
