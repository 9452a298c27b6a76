"""The options of reading one MCAP log, as one typed, validated, picklable object.

:class:`IngestOptions` is what ``axlebox ingest``, ``fit``, ``reconstruct``, ``export``, ``viz``
and ``batch`` take as ``--map``, ``--rate``, ``--time-source``, ``--max-gap``, ``--require``,
``--strict`` / ``--lenient``, and what the batch ships to its workers (a process pool or a
Dask cluster: plain values only, the mapping file by path).
"""

from __future__ import annotations

import math
from collections.abc import Mapping as MappingABC
from dataclasses import dataclass, fields
from os import PathLike
from pathlib import Path
from typing import Any, Self

from axlebox.errors import ConfigError, InputError
from axlebox.ingest.mapping import Mapping, default_mapping, load_mapping

__all__ = ["DEFAULT_MAX_GAP_S", "DEFAULT_RATE_HZ", "TIME_SOURCES", "IngestOptions"]

#: Which time stamps the samples (:mod:`axlebox.ingest.align`)
TIME_SOURCES = ("header", "publish_time", "log_time")
#: Default gap limit (s): 7.5 samples at 150 Hz; see :mod:`axlebox.ingest.align`.
DEFAULT_MAX_GAP_S = 0.05

#: Default grid rate (Hz): the sensors' nominal rate.
DEFAULT_RATE_HZ = 150.0
_RATE_LIMITS = (1.0, 10_000.0)
_GAP_LIMITS = (0.0, 3600.0)


def _number(value: Any, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and low <= value <= high):
        raise InputError(f"{name} must be from {low:g} to {high:g}, got {value!r}")
    return float(value)


@dataclass(frozen=True, kw_only=True)
class IngestOptions:
    """How a log is read into a ride table (:func:`axlebox.ingest.read_ride`); checked on
    creation.

    Attributes
    ----------
    mapping : Path or None
        TOML mapping file (:mod:`axlebox.ingest.mapping`); None: the built-in rules.
    rate_hz : float
        Grid rate, 1 to 10 000 Hz.
    time_source : {"header", "publish_time", "log_time"}
        Which time stamps the samples.
    max_gap_s : float
        Gaps longer than this (or 2.5 periods) stay gaps, 0 to 3600 s.
    strict, lenient : bool
        Problem handling (:mod:`axlebox.ingest.policy`); they exclude each other.
    require : tuple of str
        Topics a ride must have.

    Examples
    --------
    >>> opts = IngestOptions(rate_hz=100.0, require=("/vehicle/speed",))
    >>> opts.read_kwargs()["rate_hz"]
    100.0
    >>> IngestOptions.from_dict({"rate_hz": 100}) == IngestOptions(rate_hz=100.0)
    True
    """

    mapping: Path | None = None
    rate_hz: float = DEFAULT_RATE_HZ
    time_source: str = "header"
    max_gap_s: float = DEFAULT_MAX_GAP_S
    strict: bool = False
    lenient: bool = False
    require: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.mapping is not None and not isinstance(self.mapping, str | PathLike):
            raise InputError(f"mapping must be a path, got {self.mapping!r}")
        if self.mapping is not None:
            object.__setattr__(self, "mapping", Path(self.mapping))
        object.__setattr__(self, "rate_hz", _number(self.rate_hz, "rate_hz", *_RATE_LIMITS))
        object.__setattr__(self, "max_gap_s", _number(self.max_gap_s, "max_gap_s", *_GAP_LIMITS))
        if self.time_source not in TIME_SOURCES:
            raise InputError(
                f"time_source must be one of {', '.join(TIME_SOURCES)}, got {self.time_source!r}"
            )
        for name in ("strict", "lenient"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.strict and self.lenient:
            raise InputError("strict and lenient exclude each other, got both")
        if isinstance(self.require, str) or not all(isinstance(t, str) and t for t in self.require):
            raise InputError(f"require must be a list of topic names, got {self.require!r}")
        object.__setattr__(self, "require", tuple(self.require))

    @classmethod
    def from_dict(cls, values: MappingABC[str, Any], *, where: str = "ingest options") -> Self:
        """Options from a plain mapping of field names (a config file's ``[ingest]`` table).

        Unknown keys and wrong types are :class:`axlebox.errors.ConfigError`\\ s naming
        ``where`` and the key.
        """
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ConfigError(
                f"{where}: unknown key {unknown[0]!r}, expected some of {', '.join(known)}"
            )
        kw = dict(values)
        if "require" in kw and isinstance(kw["require"], list):
            kw["require"] = tuple(kw["require"])
        if "mapping" in kw and not isinstance(kw["mapping"], str):
            raise ConfigError(f"{where}: mapping must be a path string, got {kw['mapping']!r}")
        try:
            return cls(**kw)
        except InputError as err:
            raise ConfigError(f"{where}: {err}") from None

    def replace(self, **changes: Any) -> Self:
        """A copy with ``changes`` (checked like a new object)."""
        return type(self)(**{**self._fields(), **changes})

    def _fields(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the mapping as a string path, or None)."""
        d = self._fields()
        d["mapping"] = None if self.mapping is None else str(self.mapping)
        d["require"] = list(self.require)
        return d

    @property
    def is_default(self) -> bool:
        """True when every option has its default value."""
        return self == IngestOptions()

    def rules(self) -> Mapping:
        """The topic → signal rules: the mapping file, loaded (checked), or the built-in ones.

        Raises
        ------
        axlebox.errors.ConfigError
            If the mapping file is missing or invalid.
        """
        return default_mapping() if self.mapping is None else load_mapping(self.mapping)

    def read_kwargs(self, *, mapping: Mapping | None = None) -> dict[str, Any]:
        """Keyword arguments of :func:`axlebox.ingest.read_ride` (``mapping``: the rules
        already loaded, instead of the file's path)."""
        return {
            "mapping": mapping if mapping is not None else self.mapping,
            "rate_hz": self.rate_hz,
            "time_source": self.time_source,
            "max_gap_s": self.max_gap_s,
            "strict": self.strict,
            "lenient": self.lenient,
            "require": self.require,
        }
