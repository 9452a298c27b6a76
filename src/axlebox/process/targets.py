"""Fitted reconstructions: one input signal each, by any method's :class:`Reconstructor`.

A :class:`Target` knows which input signal it reconstructs (``ws1_left.force.z``,
``truth.ws1_left.irr.z`` …), by which method and inverse, how well it validated and how
uncertain it is. Every method's inverse — the multi-channel
:class:`~axlebox.process.miso.MisoInverse` (``miso``, ``fir``, ``narx``) and the paper's
:class:`~axlebox.process.siso.SisoInverse` — implements the :class:`Reconstructor` protocol;
the model file (:mod:`axlebox.process.modelfile`) reads them back through the method registry
(:data:`axlebox.process.methods.METHODS`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from axlebox.ingest import RideTable
from axlebox.process.invert import butter_sos, zero_phase
from axlebox.process.tables import RideCache, edge_distance
from axlebox.signals import SPEED

__all__ = ["Reconstructor", "Target", "edge_factor", "target_highpass"]

FloatArray = NDArray[np.float64]


class Reconstructor(Protocol):
    """What a fitted inverse of any method offers: read a ride, give the input back.

    Implementations are frozen dataclasses of numbers (checked whole when a model file is
    read) with a ``from_dict`` classmethod inverse to :meth:`to_dict`.
    """

    @property
    def needs(self) -> tuple[str, ...]:
        """The ride-table signals it reads."""
        ...

    @property
    def reach(self) -> int:
        """Samples it looks ahead and back: within that many of a gap or an end, its output
        weighs bridged samples and is marked invalid."""
        ...

    def margin(self, fs: float) -> int | None:
        """Rows of context a window of a ride needs on either side for ``apply`` on it to give
        the whole ride's numbers on the window's own rows
        (:meth:`~axlebox.process.tables.RideCache.windows`); None: only whole rides."""
        ...

    def apply(self, table: RideTable, cache: RideCache | None = None) -> FloatArray:
        """The reconstruction over the ride's grid, shape (n,); ``cache``: the ride's
        :class:`~axlebox.process.tables.RideCache`, shared by every target of one ride, or
        one of its windows (then ``table`` is the window's rows)."""
        ...

    def describe(self) -> str:
        """Structure and settings in one line."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON numbers and strings (the model file's ``inverse`` entry)."""
        ...


def target_highpass(u: FloatArray, *, fs: float, highpass_hz: float) -> FloatArray:
    """Zero-phase high-pass of an irregularity: the long waves no accelerometer sees."""
    sos = butter_sos(2, highpass_hz, "highpass", fs)
    return zero_phase(sos, u, padlen=min(u.size - 1, int(3 * fs / highpass_hz)))


def edge_factor(d: FloatArray, zones: Sequence[float], factors: ArrayLike) -> FloatArray:
    """Per sample the band's widening at ``d`` seconds from the end of its valid run:
    ``factors[i]`` inside zone ``i`` (``d`` below ``zones[i]``, above the zone before), 1
    beyond the last zone."""
    g = np.append(np.asarray(factors, dtype=np.float64), 1.0)
    return np.asarray(g[np.searchsorted(np.asarray(zones, dtype=np.float64), d, side="right")])


@dataclass(frozen=True)
class Target:
    """How one input signal is reconstructed, with its validation scores.

    ``method`` names the registry entry (:data:`axlebox.process.methods.METHODS`) that fitted
    ``inverse``; ``uncertainty`` is σ(v, d) = (a + b·|v|)·g(d) of the reconstruction error,
    from cross-validation (empty: unknown): ``g`` widens it in the zones ``edge_s`` (seconds
    from the end of a valid run) by ``edge_factor``, 1 elsewhere and where the entry has none.
    """

    name: str
    method: str
    inverse: Reconstructor
    highpass_hz: float | None = None
    validation: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: Mapping[str, Any] = field(default_factory=dict)

    @property
    def needs(self) -> tuple[str, ...]:
        """The ride-table signals the reconstruction reads."""
        return self.inverse.needs

    @property
    def reach(self) -> int:
        """Samples the reconstruction looks ahead and back."""
        return self.inverse.reach

    def reconstruct(self, table: RideTable, cache: RideCache | None = None) -> FloatArray:
        """The reconstructed input over the ride's grid, shape (n,) (``cache``: the ride's)."""
        return self.inverse.apply(table, cache)

    def std(
        self,
        table: RideTable,
        cache: RideCache | None = None,
        *,
        valid: NDArray[np.bool_] | None = None,
    ) -> FloatArray | None:
        """The standard deviation of the reconstruction error over the ride's grid, shape (n,):
        ``a + b·|v|`` at the ride's speed, clamped to the fitted speeds, times the edge factor
        of the sample's distance to the end of its run of ``valid`` samples (default: the whole
        ride is one run) where the uncertainty has edge zones (None: unknown). A ride of one of
        the identification rides' vehicles gets the band of their own sensors
        (``own_installation``) where the entry has one; every other ride the band calibrated
        for re-installed sensors."""
        unc = self.uncertainty
        if not unc:
            return None
        own = unc.get("own_installation")
        if own and table.vehicle is not None and table.vehicle in own.get("vehicles", ()):
            unc = own  # the identification rides' own sensors: no re-installation to allow for
        a, b = float(unc["a"]), float(unc["b"])
        lo, hi = unc["speed_range_mps"]
        if b == 0.0 or SPEED not in table.signals:
            v = np.full(len(table), 0.5 * (lo + hi))
        else:
            v = np.abs((cache or RideCache(table)).filled(SPEED)[0])
        sigma = np.asarray(a + b * np.clip(v, lo, hi), dtype=np.float64)
        zones, factors = unc.get("edge_s"), unc.get("edge_factor")
        if zones and factors:  # model files before the edge zones have none: factor 1
            ok = np.ones(len(table), bool) if valid is None else np.asarray(valid, dtype=bool)
            sigma = sigma * edge_factor(edge_distance(ok) / table.rate_hz, zones, factors)
        return sigma

    def describe(self) -> str:
        """Method, structure and settings in one line, e.g. ``siso arx(na=3, nb=10, nk=0),
        reflect inverse`` or ``miso(lags=±5, ridge=0.001, 15 channels, features acc+vel)``."""
        if self.method == "siso":
            return f"siso {self.inverse.describe()}"
        return f"{self.method}({self.inverse.describe()})"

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
        return out
