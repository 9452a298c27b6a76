"""Exceedance thresholds per EN 13848 band (D1, D2, D3) and the segment length: what a batch
configuration and the export check, without the numerics (the batch process reads them)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from axlebox.errors import InputError

__all__ = ["DEFAULT_THRESHOLDS", "Thresholds", "check_segment_m", "check_thresholds"]


@dataclass(frozen=True)
class Thresholds:
    """Limits of one band; a statistic strictly above its limit is flagged. ``None``: no flag.

    Attributes
    ----------
    std_m : float or None
        Limit of the segment standard deviation, m.
    mean_to_peak_m : float or None
        Limit of the mean-to-peak value, m.
    """

    std_m: float | None = None
    mean_to_peak_m: float | None = None


#: Placeholders in the range of EN 13848-5 alert limits for longitudinal level at
#: 80–120 km/h; the standard's limits depend on the line speed: set your own.
DEFAULT_THRESHOLDS: Mapping[str, Thresholds] = MappingProxyType(
    {
        "D1": Thresholds(std_m=2.0e-3, mean_to_peak_m=10.0e-3),
        "D2": Thresholds(std_m=None, mean_to_peak_m=16.0e-3),
        "D3": Thresholds(std_m=None, mean_to_peak_m=None),
    }
)


def check_segment_m(segment_m: float) -> float:
    """``segment_m`` as a float, or :class:`InputError` unless it is finite and ≥ 1 m."""
    try:
        value = float(segment_m)
    except (TypeError, ValueError):
        raise InputError(f"segment_m must be a number of metres, got {segment_m!r}") from None
    if not (math.isfinite(value) and value >= 1.0):
        raise InputError(f"segment_m must be a finite length of at least 1 m, got {segment_m!r}")
    return value


def check_thresholds(thresholds: Mapping[str, Thresholds] | None) -> Mapping[str, Thresholds]:
    """Validated thresholds per band (``None``: :data:`DEFAULT_THRESHOLDS`)."""
    if thresholds is None:
        return DEFAULT_THRESHOLDS
    if not isinstance(thresholds, Mapping):
        raise InputError(
            f"thresholds must map band names to Thresholds, got {type(thresholds).__name__}"
        )
    out = {}
    for band, th in thresholds.items():
        if band not in DEFAULT_THRESHOLDS:
            raise InputError(f"unknown band {band!r} in thresholds; expected one of D1, D2, D3")
        if not isinstance(th, Thresholds):
            raise InputError(f"thresholds[{band!r}] must be Thresholds, got {th!r}")
        for name in ("std_m", "mean_to_peak_m"):
            v = getattr(th, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise InputError(f"thresholds[{band!r}].{name} must be > 0 m or None, got {v!r}")
        out[band] = th
    return MappingProxyType({b: out.get(b, Thresholds()) for b in DEFAULT_THRESHOLDS})
