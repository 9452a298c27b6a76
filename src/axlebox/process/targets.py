"""Fitted reconstructions: one input signal each, by a multi-channel inverse or an inverted model.

A :class:`Target` knows how to reconstruct one input signal (``ws1_left.force.z``,
``truth.ws1_left.irr.z`` …) from a ride table, and how to serialise itself into the model file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from axlebox.errors import ConfigError
from axlebox.ingest import RideTable
from axlebox.process.invert import Inverse
from axlebox.process.invert import reconstruct as invert_reconstruct
from axlebox.process.miso import FeatureSpec, MisoInverse
from axlebox.process.rides import filled, ride_speed
from axlebox.process.sysid import PolyModel

__all__ = ["Target", "is_irregularity", "speed_for", "target_highpass"]

FloatArray = NDArray[np.float64]


def speed_for(table: RideTable, spec: FeatureSpec) -> FloatArray:
    """The ride's speed where the features use it (``vel_v``, ``creep``), else zeros."""
    if {"vel_v", "creep"} & set(spec.kinds):
        return ride_speed(table)
    return np.zeros(len(table))


def is_irregularity(name: str) -> bool:
    """Rail geometry (``….irr.*``) rather than a force."""
    return ".irr." in name


def target_highpass(u: FloatArray, *, fs: float, highpass_hz: float) -> FloatArray:
    """Zero-phase high-pass of an irregularity: the long waves no accelerometer sees."""
    sos = signal.butter(2, highpass_hz, "highpass", fs=fs, output="sos")
    return np.asarray(signal.sosfiltfilt(sos, u, padlen=min(u.size - 1, int(3 * fs / highpass_hz))))


@dataclass(frozen=True)
class Target:
    """How one input signal is reconstructed, with its validation scores.

    ``method`` is ``miso`` / ``fir`` / ``narx`` (a :class:`MisoInverse` in ``inverse``) or ``siso``
    (a direct :class:`PolyModel` from ``output`` to the input's axle box, inverted by an
    :class:`Inverse`).
    """

    name: str
    method: str
    inverse: MisoInverse | Inverse
    model: PolyModel | None = None
    output: str | None = None
    highpass_hz: float | None = None
    validation: Mapping[str, Any] = field(default_factory=dict)
    offset: float = 0.0  # siso: the identification mean of the input (the static load)
    #: σ(v) = a + b·|v| of the reconstruction error, from cross-validation (empty: unknown)
    uncertainty: Mapping[str, Any] = field(default_factory=dict)

    def reconstruct(self, table: RideTable) -> FloatArray:
        """The reconstructed input over the ride's grid, shape (n,)."""
        fs = table.rate_hz
        if isinstance(self.inverse, MisoInverse):
            chans = {c: filled(table, c)[0] for c in self.inverse.spec.channels}
            return self.inverse.apply(chans, speed_for(table, self.inverse.spec), fs=fs)
        assert self.output is not None
        y, _ = filled(table, self.output)
        return np.asarray(invert_reconstruct(self.inverse, y - y.mean())) + self.offset

    @property
    def reach(self) -> int:
        """Samples the reconstruction looks ahead and back (a multi-channel inverse's lags)."""
        return self.inverse.spec.lags if isinstance(self.inverse, MisoInverse) else 0

    def std(self, table: RideTable) -> FloatArray | None:
        """The standard deviation of the reconstruction error over the ride's grid, shape (n,):
        ``a + b·|v|`` at the ride's speed, clamped to the fitted speeds (None: unknown)."""
        if not self.uncertainty:
            return None
        a, b = float(self.uncertainty["a"]), float(self.uncertainty["b"])
        lo, hi = self.uncertainty["speed_range_mps"]
        if b == 0.0 or "vehicle.speed" not in table.signals:
            v = np.full(len(table), 0.5 * (lo + hi))
        else:
            v = np.abs(filled(table, "vehicle.speed")[0])
        return np.asarray(a + b * np.clip(v, lo, hi), dtype=np.float64)

    def describe(self) -> str:
        """Structure and orders in one line, e.g. ``arx(na=3, nb=10, nk=0), reflect``."""
        if isinstance(self.inverse, MisoInverse):
            spec = self.inverse.spec
            return (
                f"{self.method}(lags=±{spec.lags}, ridge={self.inverse.ridge:g}, "
                f"{len(spec.channels)} channels, features {'+'.join(spec.kinds)})"
            )
        structure = self.validation.get("structure") or "polynomial model"
        return f"siso {structure}, {self.inverse.method} inverse"

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "method": self.method,
            "inverse": self.inverse.to_dict(),
            "highpass_hz": self.highpass_hz,
            "validation": dict(self.validation),
        }
        if self.uncertainty:
            out["uncertainty"] = dict(self.uncertainty)
        if self.model is not None:
            out["model"] = self.model.to_dict()
            out["output"] = self.output
            out["offset"] = self.offset
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str) -> Target:
        try:
            method = str(d["method"])
            if method in ("miso", "fir", "narx"):
                inverse: MisoInverse | Inverse = MisoInverse.from_dict(d["inverse"])
                model = None
            elif method == "siso":
                inverse = Inverse.from_dict(dict(d["inverse"]))
                model = PolyModel.from_dict(dict(d["model"]))
            else:
                raise ConfigError(f"{where}: unknown method {method!r} for target {d['name']!r}")
            return cls(
                name=str(d["name"]),
                method=method,
                inverse=inverse,
                model=model,
                output=d.get("output"),
                highpass_hz=d.get("highpass_hz"),
                validation=dict(d.get("validation", {})),
                offset=float(d.get("offset", 0.0)),
                uncertainty=_uncertainty(d.get("uncertainty") or {}, where, str(d["name"])),
            )
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            raise ConfigError(f"{where}: invalid target entry ({err!r})") from err


def _uncertainty(d: Mapping[str, Any], where: str, name: str) -> dict[str, Any]:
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
    return dict(d)
