"""The batch configuration file (``axlebox batch --config nightly.toml``).

A TOML file with any of these keys (every one optional; command-line flags override them)::

    logs = ["/data/logs", "extra/*.mcap"]   # files, directories, globs
    model = "model.json"                    # or one per build: ["empty.json", "loaded.json"]
    out = "/data/axlebox"
    workers = 16                            # local worker processes
    max_memory_gb = 48                      # what the batch may take on this machine, GB
    scheduler = "tcp://head:8786"           # a Dask scheduler instead
    viz = true                              # also a Rerun recording per ride
    viz_connect = "rerun+http://host:9876/proxy"  # and stream each ride to a viewer
    verify = false                          # hash every log
    segment_m = 200.0                       # track-segment length of the export, m

    [ingest]                                # how each log is read (axlebox.ingest.IngestOptions)
    mapping = "fleet-mapping.toml"          # topic -> signal rules
    rate_hz = 150.0
    time_source = "header"                  # header | publish_time | log_time
    max_gap_s = 0.05
    strict = false
    lenient = false
    require = ["/vehicle/speed"]

    [thresholds.D1]                         # exceedance limits per EN 13848 band, m
    std_m = 0.002
    mean_to_peak_m = 0.010

Relative paths (``logs``, ``model``, ``out``, ``ingest.mapping``) are relative to the file's
directory, not to the working directory. A band given under ``[thresholds]`` replaces that
band's limits (a limit left out is not flagged); the bands not given keep the defaults
(:data:`axlebox.export.segments.DEFAULT_THRESHOLDS`). Unknown keys and values of the wrong type
are :class:`axlebox.errors.ConfigError`\\ s naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any

from axlebox.errors import ConfigError
from axlebox.ingest.options import IngestOptions

__all__ = ["BatchConfig", "load_batch_config", "thresholds_from_dict"]

#: Limits the command line also applies (``--workers``, ``--max-memory``, ``--segment-m``).
WORKERS_RANGE = (1, 1024)
MEMORY_RANGE_GB = (0.1, 1e6)
SEGMENT_RANGE = (1.0, 100_000.0)
BANDS = ("D1", "D2", "D3")
_LIMITS = ("std_m", "mean_to_peak_m")


@dataclass(frozen=True, kw_only=True)
class BatchConfig:
    """What a batch runs with: the file's values, then the command line's over them.

    ``thresholds`` maps band → ``{"std_m": …, "mean_to_peak_m": …}`` for the bands that differ
    from the defaults (None: all defaults); ``source`` is the configuration file, if any.
    """

    logs: tuple[str, ...] = ()
    model: tuple[Path, ...] = ()
    out: Path | None = None
    workers: int | None = None
    max_memory_gb: float | None = None
    scheduler: str | None = None
    viz: bool = False
    viz_connect: str | None = None
    verify: bool = False
    segment_m: float = 200.0
    thresholds: Mapping[str, Mapping[str, float | None]] | None = None
    ingest: IngestOptions = field(default_factory=IngestOptions)
    source: Path | None = None


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def thresholds_from_dict(
    values: Any, *, where: str
) -> MappingProxyType[str, MappingProxyType[str, float | None]]:
    """``{band: {"std_m": m, "mean_to_peak_m": m}}`` checked: bands D1/D2/D3, positive
    finite limits; a limit left out is None (not flagged)."""
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: thresholds must be a table of bands (D1, D2, D3)")
    out = {}
    for band, limits in values.items():
        if band not in BANDS:
            raise ConfigError(
                f"{where}: unknown key 'thresholds.{band}', expected some of {', '.join(BANDS)}"
            )
        if not isinstance(limits, Mapping):
            raise ConfigError(f"{where}: thresholds.{band} must be a table of {', '.join(_LIMITS)}")
        for key, v in limits.items():
            if key not in _LIMITS:
                raise ConfigError(
                    f"{where}: unknown key 'thresholds.{band}.{key}', expected some of "
                    f"{', '.join(_LIMITS)}"
                )
            if v is not None and not (_is_number(v) and v > 0):  # None (from Python): no flag
                raise ConfigError(
                    f"{where}: thresholds.{band}.{key} must be a positive number of metres, "
                    f"got {v!r}"
                )
        out[band] = MappingProxyType(
            {k: (None if limits.get(k) is None else float(limits[k])) for k in _LIMITS}
        )
    return MappingProxyType(out)


def _path(value: Any, key: str, where: str, base: Path) -> Path:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: {key} must be a path string, got {value!r}")
    p = Path(value).expanduser()
    return p if p.is_absolute() else base / p


def _paths(v: Any, key: str, where: str, base: Path) -> tuple[Path, ...]:
    """A path or a non-empty list of paths (each :func:`_path`)."""
    items = [v] if isinstance(v, str) else v
    if not isinstance(items, list) or not items or not all(isinstance(x, str) and x for x in items):
        raise ConfigError(f"{where}: {key} must be a path or a list of paths, got {v!r}")
    return tuple(_path(x, key, where, base) for x in items)


def _check(doc: Mapping[str, Any], where: str, base: Path) -> dict[str, Any]:
    known = [f.name for f in fields(BatchConfig) if f.name != "source"]
    values: dict[str, Any] = {}
    for key, v in doc.items():
        if key not in known:
            raise ConfigError(f"{where}: unknown key {key!r}, expected some of {', '.join(known)}")
        if key == "logs":
            values[key] = tuple(str(p) for p in _paths(v, key, where, base))
        elif key == "model":
            values[key] = _paths(v, key, where, base)
        elif key == "out":
            values[key] = _path(v, key, where, base)
        elif key == "workers":
            low, high = WORKERS_RANGE
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise ConfigError(
                    f"{where}: workers must be an integer from {low} to {high}, got {v!r}"
                )
            values[key] = v
        elif key == "max_memory_gb":
            low_gb, high_gb = MEMORY_RANGE_GB
            if not (_is_number(v) and low_gb <= v <= high_gb):
                raise ConfigError(
                    f"{where}: max_memory_gb must be a number from {low_gb:g} to {high_gb:g} GB, "
                    f"got {v!r}"
                )
            values[key] = float(v)
        elif key in ("scheduler", "viz_connect"):
            if not isinstance(v, str) or not v:
                raise ConfigError(f"{where}: {key} must be an address string, got {v!r}")
            values[key] = v
        elif key in ("viz", "verify"):
            if not isinstance(v, bool):
                raise ConfigError(f"{where}: {key} must be true or false, got {v!r}")
            values[key] = v
        elif key == "segment_m":
            low_m, high_m = SEGMENT_RANGE
            if not (_is_number(v) and low_m <= v <= high_m):
                raise ConfigError(
                    f"{where}: segment_m must be a number from {low_m:g} to {high_m:g} m, got {v!r}"
                )
            values[key] = float(v)
        elif key == "thresholds":
            values[key] = thresholds_from_dict(v, where=where)
        elif key == "ingest":
            if not isinstance(v, Mapping):
                raise ConfigError(f"{where}: ingest must be a table ([ingest])")
            table = dict(v)
            if isinstance(table.get("mapping"), str) and table["mapping"]:
                table["mapping"] = str(_path(table["mapping"], "ingest.mapping", where, base))
            values[key] = IngestOptions.from_dict(table, where=f"{where}: [ingest]")
    return values


def load_batch_config(path: str | PathLike[str]) -> tuple[BatchConfig, frozenset[str]]:
    """Read a batch configuration file (format in the module docstring).

    Returns
    -------
    (BatchConfig, frozenset of str)
        The configuration (defaults where the file says nothing; relative paths made relative
        to the file's directory, then absolute) and the keys the file gave.

    Raises
    ------
    ConfigError
        Missing or unreadable file, not TOML, an unknown key, a value of the wrong type.
    """
    p = Path(path)
    where = str(p)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{where}: configuration file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{where}: is a directory, expected a TOML file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{where}: cannot read the configuration file: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from None
    values = _check(doc, where, p.resolve().parent)
    return BatchConfig(**values, source=p.resolve()), frozenset(values)
