"""The paper's reconstruction: one polynomial model from the input to its own axle box, inverted.

:class:`SisoInverse` holds the identified direct model (:class:`~axlebox.process.sysid.PolyModel`,
kept for diagnostics), its stabilised inverse filter (:class:`~axlebox.process.invert.Inverse`), the
acceleration it reads and the identification mean of the input it adds back (the static load:
the inverse sees mean-free accelerations). It is a
:class:`~axlebox.process.targets.Reconstructor`, like the multi-channel
:class:`~axlebox.process.miso.MisoInverse`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.ingest import RideTable
from axlebox.process.invert import Inverse
from axlebox.process.invert import reconstruct as invert_reconstruct
from axlebox.process.sysid import PolyModel
from axlebox.process.tables import RideCache

__all__ = ["SisoInverse"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SisoInverse:
    """An inverted direct model of one input from one acceleration ``output``.

    ``offset`` is the identification mean of the input (the static wheel load for a vertical
    force), ``structure`` the searched structure and orders, e.g. ``arx(na=3, nb=10, nk=0)``.
    """

    filter: Inverse
    model: PolyModel
    output: str
    offset: float = 0.0
    structure: str = ""

    @property
    def needs(self) -> tuple[str, ...]:
        """The one acceleration it reads."""
        return (self.output,)

    @property
    def reach(self) -> int:
        """A causal or zero-phase filter over the whole ride: no window to keep clear."""
        return 0

    def margin(self, fs: float) -> None:
        """None: the recursive inverse runs over whole rides (one channel: little memory)."""
        return None

    def apply(self, table: RideTable, cache: RideCache | None = None) -> FloatArray:
        """Reconstructed input over the ride's grid, shape (n,) (gaps bridged linearly)."""
        y, _ = (cache or RideCache(table)).filled(self.output)
        return np.asarray(invert_reconstruct(self.filter, y - y.mean())) + self.offset

    def describe(self) -> str:
        """Structure and stabilisation in one line, e.g. ``arx(na=3, nb=10, nk=0), reflect``."""
        return f"{self.structure or 'polynomial model'}, {self.filter.method} inverse"

    def to_dict(self) -> dict[str, Any]:
        return {
            "filter": self.filter.to_dict(),
            "model": self.model.to_dict(),
            "output": self.output,
            "offset": self.offset,
            "structure": self.structure,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SisoInverse:
        return cls(
            Inverse.from_dict(dict(d["filter"])),
            PolyModel.from_dict(dict(d["model"])),
            str(d["output"]),
            float(d.get("offset", 0.0)),
            str(d.get("structure", "")),
        )
