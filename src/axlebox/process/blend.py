"""A weighted mean of the inverses of different methods for one target.

Inverses of different structure err differently: the plain FIR of the accelerations, the
``miso`` features and the physics-informed ``narx`` terms each extrapolate in their own way to
a wagon or a speed they were not fitted on, so their mean errs less than either wherever their
errors are not the same. ``fit`` forms blends of every two of the methods it compared, for
each target, and keeps one only where its cross-validated score beats every single method
(:func:`axlebox.process.fit.fit_targets`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from axlebox.errors import InputError
from axlebox.process.tables import RideCache

if TYPE_CHECKING:
    from axlebox.ingest import RideTable
    from axlebox.process.targets import Reconstructor

__all__ = ["BLEND_WEIGHTS", "BlendInverse"]

FloatArray = NDArray[np.float64]

#: The first (better-scoring) member's weights tried; the second member gets the rest
BLEND_WEIGHTS = (0.75, 0.5)


@dataclass(frozen=True)
class BlendInverse:
    """``u = Σ wᵢ·uᵢ`` over member inverses (``methods[i]`` names the registry entry of
    ``members[i]``); the weights are positive and sum to 1."""

    methods: tuple[str, ...]
    members: tuple[Reconstructor, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=np.float64)
        if not (
            len(self.methods) == len(self.members) == w.size >= 2
            and bool(np.isfinite(w).all() and (w > 0).all())
            and abs(float(w.sum()) - 1.0) <= 1e-9
        ):
            raise InputError(
                f"a blend needs two or more members with positive weights summing to 1, got "
                f"{list(self.methods)} with weights {list(self.weights)}"
            )
        if "blend" in self.methods:
            raise InputError("a blend's members must be single methods, not blends")

    @property
    def needs(self) -> tuple[str, ...]:
        """Every signal a member reads."""
        return tuple(dict.fromkeys(n for m in self.members for n in m.needs))

    @property
    def reach(self) -> int:
        """The longest member reach."""
        return max(m.reach for m in self.members)

    def margin(self, fs: float) -> int | None:
        """The widest member margin; None when a member runs over whole rides only."""
        margins = [m.margin(fs) for m in self.members]
        return None if None in margins else max(m for m in margins if m is not None)

    def apply(self, table: RideTable, cache: RideCache | None = None) -> FloatArray:
        """The weighted mean of the members' reconstructions (``cache``: shared with them)."""
        cache = cache or RideCache(table)
        out = np.zeros(len(table))
        for w, m in zip(self.weights, self.members, strict=True):
            out += w * m.apply(table, cache)
        return out

    def describe(self) -> str:
        """``0.75 × narx(…) + 0.25 × fir(…)``."""
        return " + ".join(
            f"{w:g} × {method}({m.describe()})"
            for method, m, w in zip(self.methods, self.members, self.weights, strict=True)
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "members": [
                {"method": method, "weight": w, "inverse": m.to_dict()}
                for method, m, w in zip(self.methods, self.members, self.weights, strict=True)
            ]
        }

    @classmethod
    def from_dict(
        cls, d: Mapping[str, Any], *, read: Callable[[str, Mapping[str, Any]], Reconstructor]
    ) -> BlendInverse:
        """Read back :meth:`to_dict`; ``read(method, entry)`` reads a member's inverse
        (:func:`axlebox.process.methods.read_inverse`)."""
        members: Sequence[Mapping[str, Any]] = d["members"]
        if not isinstance(members, list):
            raise InputError("a blend's members must be a list")
        methods = tuple(str(m["method"]) for m in members)
        inverses = tuple(
            read(method, m["inverse"]) for method, m in zip(methods, members, strict=True)
        )
        return cls(methods, inverses, tuple(float(m["weight"]) for m in members))
