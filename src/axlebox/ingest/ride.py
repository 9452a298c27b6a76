"""Ride log → ride table: decode, map, align, report. The functions the CLI and batch call.

A ride log is an MCAP file, a rosbag2 bag directory, a rosbag2 ``.db3`` file or a ROS 1 ``.bag``
(:mod:`axlebox.ingest.source`); every kind goes through the same mapping and alignment.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, replace
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from axlebox import __version__
from axlebox.errors import InputError
from axlebox.ingest.align import (
    GAP_PERIODS,
    choose_times,
    integrate_distance,
    interpolate_many,
    make_grid,
    timing,
)
from axlebox.ingest.digest import file_sha256
from axlebox.ingest.errors import (
    IngestError,
    MissingTopicError,
    NoSignalsError,
    TimeBaseError,
)
from axlebox.ingest.extract import ChannelData, DecodedFile
from axlebox.ingest.mapping import Mapping, SignalSpec, default_mapping, load_mapping
from axlebox.ingest.options import DEFAULT_MAX_GAP_S, TIME_SOURCES
from axlebox.ingest.policy import Policy
from axlebox.ingest.source import decode_source, ride_stem
from axlebox.ingest.table import SCHEMA_NAME, SCHEMA_VERSION, TIME_UNIT, RideTable
from axlebox.ingest.write import write_ride_table
from axlebox.signals import SPEED

__all__ = ["IngestedFile", "file_sha256", "ingest_file", "read_ride"]

#: Longest ride accepted (s); beyond this the clocks are wrong, not the ride long.
DEFAULT_MAX_SPAN_S = 2 * 86400.0


def _mapping(mapping: Mapping | str | PathLike[str] | None) -> Mapping:
    if mapping is None:
        return default_mapping()
    if isinstance(mapping, Mapping):
        return mapping
    return load_mapping(mapping)


def read_ride(
    path: str | PathLike[str],
    *,
    mapping: Mapping | str | PathLike[str] | None = None,
    rate_hz: float = 150.0,
    time_source: str = "header",
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    strict: bool = False,
    lenient: bool = False,
    require: Iterable[str] = (),
    fast: bool = True,
    verify_crc: bool = True,
    max_span_s: float = DEFAULT_MAX_SPAN_S,
    progress: Callable[[int, int], None] | None = None,
) -> RideTable:
    """Read one ride log into a :class:`RideTable` on a uniform grid.

    Parameters
    ----------
    path : path-like
        An MCAP file, a rosbag2 bag directory (``metadata.yaml`` and its split files, storage
        mcap or sqlite3: one ride, :mod:`axlebox.ingest.bag`), a rosbag2 ``.db3`` file or a
        ROS 1 ``.bag`` file (read through ``rosbags``).
    mapping : Mapping or path-like, optional
        Topic → signal rules, or a TOML mapping file (:mod:`axlebox.ingest.mapping`);
        default: the built-in rules (standard types and the simulator's topics).
    rate_hz : float
        Grid rate (150 Hz, the sensors' nominal rate).
    time_source : {"header", "publish_time", "log_time"}
        Which time stamps the samples (:mod:`axlebox.ingest.align`).
    max_gap_s : float
        Gaps longer than ``max(max_gap_s, 2.5 periods)`` stay NaN (mask False).
    strict, lenient : bool
        Problem handling (:mod:`axlebox.ingest.policy`): strict refuses truncated files too;
        lenient records every recoverable problem in the report instead of raising.
    require : iterable of str
        Topics that must have messages (added to the mapping's ``require``).
    fast : bool
        Use the vectorised CDR decoder where possible (False: per-message decoders only).
    verify_crc : bool
        Check chunk CRCs.
    max_span_s : float
        Refuse grids longer than this (a wrong clock, not a long ride).
    progress : callable, optional
        ``progress(bytes_read, file_size)``, called as the scan goes, after each chunk.

    Returns
    -------
    RideTable

    Raises
    ------
    axlebox.ingest.errors.IngestError
        Subclasses name the problem: EmptyFileError, NotMcapError, TruncatedFileError,
        CorruptRecordError, CrcMismatchError, SchemaError, UnknownEncodingError, DecodeError,
        MissingTopicError, NoSignalsError (no topic gave a signal: nothing to ingest),
        TimeBaseError, BagError and BagMismatchError (bags).

    Examples
    --------
    >>> ride = read_ride("ride.mcap")                          # doctest: +SKIP
    >>> ride.signals["axlebox_fl.acc.z"], ride.valid["axlebox_fl.acc.z"]  # doctest: +SKIP
    """
    if time_source not in TIME_SOURCES:
        raise InputError(f"time_source must be one of {TIME_SOURCES}, got {time_source!r}")
    if not (isinstance(rate_hz, int | float) and rate_hz > 0 and np.isfinite(rate_hz)):
        raise InputError(f"rate_hz must be a positive number, got {rate_hz!r}")
    if not (max_gap_s >= 0 and np.isfinite(max_gap_s)):
        raise InputError(f"max_gap_s must be a non-negative number, got {max_gap_s!r}")
    p = Path(path)
    rules = _mapping(mapping)
    policy = Policy(p, strict=strict, lenient=lenient)
    decoded = decode_source(
        p, mapping=rules, fast=fast, verify_crc=verify_crc, policy=policy, progress=progress
    )
    required = set(rules.require) | set(require)
    missing = sorted(t for t in required if t not in decoded.channels)
    if missing:
        have = sorted(decoded.channels)
        raise MissingTopicError(
            p,
            f"required topic {missing[0]!r} has no decodable messages"
            + (f" ({len(missing)} missing)" if len(missing) > 1 else "")
            + f"; mapped topics in the file: {', '.join(have[:8]) or 'none'}"
            + (" ..." if len(have) > 8 else ""),
        )
    channels = dict(decoded.channels)  # emptied topic by topic as each is timed
    mapped = sorted(channels)
    head = replace(decoded, channels=MappingProxyType({}))  # the file's facts, not its samples
    del decoded
    timed, channel_reports = _timings(channels, time_source, max_gap_s)
    grid = _grid(timed, head, mapped, policy, rate_hz, max_span_s)
    return _assemble(head, timed, channel_reports, grid, policy, rate_hz, time_source, max_gap_s)


class _Timed(NamedTuple):
    """One topic, timed: the order of its kept samples (None: as they are), their sorted
    times, its gap threshold (ns), its signal specs and its decoded values (field → array)."""

    topic: str
    order: np.ndarray | None
    times: np.ndarray
    gap_ns: float
    specs: list[SignalSpec]
    fields: MappingProxyType[str, np.ndarray]


def _timings(
    channels: dict[str, ChannelData], time_source: str, max_gap_s: float
) -> tuple[list[_Timed], dict[str, dict[str, Any]]]:
    """Per channel: times, order, timing and the signals it gives (and the channel reports);
    the values are scaled and ordered later, one topic at a time (:func:`_assemble`).
    ``channels`` is emptied as it goes: a channel's log and publish times are released once it
    is timed (only its sorted times and values are kept for the grid)."""
    timed: list[_Timed] = []
    channel_reports: dict[str, dict[str, Any]] = {}
    while channels:
        topic = next(iter(channels))  # in file order
        ch = channels.pop(topic)
        t, used = choose_times(ch.header_time, ch.publish_time, ch.log_time, time_source)
        reference = ch.log_time if used != "log_time" else ch.publish_time
        order, tim = timing(t, reference, used)
        in_order = not (tim.outliers or tim.out_of_order or tim.duplicates)  # order = arange
        specs = [
            spec
            for spec in _expand(ch.topic_map.signals, ch.fields)
            if spec.omit_if is None or not ch.flags.get(spec.omit_if[0], False)
        ]
        gap_ns = max(max_gap_s * 1e9, GAP_PERIODS * tim.median_period_s * 1e9)
        ts = t if in_order else t[order]
        timed.append(_Timed(topic, None if in_order else order, ts, gap_ns, specs, ch.fields))
        channel_reports[topic] = {
            "schema": ch.schema_name,
            "encoding": ch.message_encoding,
            "rule": ch.topic_map.rule,
            **asdict(tim),
            "fast_messages": ch.fast_messages,
            "slow_messages": ch.slow_messages,
            "failed_messages": ch.failed_messages,
            "signals": [s.name for s in specs],
        }
        del ch, t, reference  # the record times: only the sorted times stay
    return timed, channel_reports


def _grid(
    timed: list[_Timed],
    decoded: DecodedFile,
    mapped: list[str],
    policy: Policy,
    rate_hz: float,
    max_span_s: float,
) -> np.ndarray:
    """The grid over every channel that yields signals (``mapped``: the decoded topics)."""
    p = decoded.path
    spans = [(t.times[0], t.times[-1]) for t in timed if t.specs and t.times.size]
    if not spans:
        raise NoSignalsError(p, _nothing_mapped(decoded, mapped, policy))
    start = int(min(s for s, _ in spans))
    stop = int(max(e for _, e in spans))
    if (stop - start) * 1e-9 > max_span_s:
        raise TimeBaseError(
            p,
            f"the mapped channels span {(stop - start) * 1e-9:.0f} s "
            f"(limit {max_span_s:.0f} s): a clock is wrong; try time_source='log_time'",
        )
    return make_grid(start, stop, rate_hz, max_samples=int(max_span_s * rate_hz) + 2).time


def _assemble(
    decoded: DecodedFile,
    timed: list[_Timed],
    channel_reports: dict[str, dict[str, Any]],
    grid: np.ndarray,
    policy: Policy,
    rate_hz: float,
    time_source: str,
    max_gap_s: float,
) -> RideTable:
    """The ride table: each topic of ``timed`` scaled, ordered, interpolated onto ``grid``
    and released before the next (the peak is not samples + grid), then distance and metadata
    (``decoded``: the file's facts; its channels are not read)."""
    p = decoded.path
    # 3. interpolate
    signals: dict[str, np.ndarray] = {}
    valid: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    sig_meta: dict[str, dict[str, Any]] = {}
    timed.reverse()  # pop() from the end, in file order
    while timed:
        topic, order, ts, gap_ns, specs, fields = timed.pop()
        fresh: list[tuple[SignalSpec, np.ndarray]] = []
        for spec in specs:
            if spec.name in signals or any(spec.name == f.name for f, _ in fresh):
                first = sig_meta[spec.name]["topic"] if spec.name in sig_meta else topic
                policy.note(
                    "DuplicateSignal",
                    f"signal {spec.name!r} from topic {topic!r} is also made by topic "
                    f"{first!r}; the first is kept",
                )
                continue
            raw = fields[spec.field] if order is None else fields[spec.field][order]
            values = raw * spec.scale + spec.offset if (spec.scale, spec.offset) != (1, 0) else raw
            fresh.append((spec, values))
        aligned = interpolate_many(
            ts, [v for _, v in fresh], [s.interp for s, _ in fresh], grid, gap_ns
        )
        for (spec, _), (v, ok) in zip(fresh, aligned, strict=True):
            signals[spec.name], valid[spec.name], units[spec.name] = v, ok, spec.unit
            sig_meta[spec.name] = {
                "unit": spec.unit,
                "topic": topic,
                "field": spec.field,
                "scale": spec.scale,
                "offset": spec.offset,
                "interp": spec.interp,
                "valid_fraction": float(ok.mean()) if ok.size else 0.0,
            }
        del fields, ts, specs, fresh, aligned  # this topic's samples: only the grid's copy stays
    order_names = sorted(signals)
    # 4. distance
    if SPEED in signals:
        distance = integrate_distance(grid, signals[SPEED], valid[SPEED])
    else:
        distance = np.full(grid.shape[0], np.nan)
        if grid.size:
            policy.note("NoSpeed", f"no {SPEED!r} signal: distance is NaN")
    # 5. metadata
    ride_md = dict(decoded.metadata.get("axlebox.ride", {}))
    vehicle_md: Any = decoded.metadata.get("axlebox.vehicle", {})
    report = {
        "file": p.name,
        "file_size": decoded.file_size,
        "profile": decoded.profile,
        "library": decoded.library,
        "chunks": decoded.chunks,
        "chunks_skipped": decoded.chunks_skipped,
        "truncated": decoded.truncated,
        "bytes_lost": decoded.bytes_lost,
        "time_source": time_source,
        "rate_hz": float(rate_hz),
        "max_gap_s": float(max_gap_s),
        "samples": int(grid.shape[0]),
        "start_time": int(grid[0]) if grid.size else None,
        "channels": channel_reports,
        "unmapped_topics": [asdict(u) for u in decoded.unmapped],
        "problems": [pr.to_dict() for pr in policy.problems],
    }
    if decoded.bag is not None:
        report["bag"] = dict(decoded.bag)
    units_all = {"time": TIME_UNIT, "distance": "m", **{n: units[n] for n in order_names}}
    meta: dict[str, Any] = {
        "schema": SCHEMA_NAME,
        "schema_version": SCHEMA_VERSION,
        "software_version": __version__,
        "rate_hz": float(rate_hz),
        "time_source": time_source,
        "units": units_all,
        "vehicle": ride_md.get("vehicle"),
        "ride_id": ride_md.get("ride_id"),
        "route_id": ride_md.get("route_id"),
        "ride": ride_md,
        "vehicle_toml": vehicle_md.get("toml"),
        "vehicle_config": dict(vehicle_md),
        "source": {
            "name": p.name,
            "sha256": decoded.sha256 or file_sha256(p),  # a bag's: its files' together
            "size": decoded.file_size,
            "profile": decoded.profile,
            "library": decoded.library,
        },
        "signals": {n: sig_meta[n] for n in order_names},
        "ingest_report": report,
    }
    return RideTable(
        time=grid,
        distance=distance,
        signals=MappingProxyType({n: signals[n] for n in order_names}),
        valid=MappingProxyType({n: valid[n] for n in order_names}),
        units=MappingProxyType({n: units[n] for n in order_names}),
        rate_hz=float(rate_hz),
        meta=MappingProxyType(meta),
    )


def _nothing_mapped(decoded: DecodedFile, mapped: list[str], policy: Policy, shown: int = 8) -> str:
    """Why no signal came out: the unmapped topics and their types, and the problems."""
    unmapped = [
        f"{u.topic} ({u.schema_name or u.message_encoding or 'no schema'})"
        for u in decoded.unmapped
    ]
    more = f", ... ({len(unmapped) - shown} more)" if len(unmapped) > shown else ""
    if mapped:
        what = f"the mapped topics ({', '.join(mapped)}) gave no sample"
    elif not policy.problems or unmapped:
        what = "no topic matched a signal rule"
    else:
        what = "no mapped topic could be decoded"
    text = what + (f"; unmapped: {', '.join(unmapped[:shown])}{more}" if unmapped else "")
    errors = [pr for pr in policy.problems if pr.kind.endswith("Error")]
    if errors:
        text += f"; {len(errors)} problem(s), the first: {errors[0].kind}: {errors[0].message}"
    return text


def _expand(specs: Iterable[SignalSpec], fields: Any) -> list[SignalSpec]:
    """``data[*]`` specs → one spec per element found (``name.0``, ``name.1``, ...)."""
    out: list[SignalSpec] = []
    for spec in specs:
        if not spec.field.endswith("[*]"):
            out.append(spec)
            continue
        base = spec.field[:-3]
        k = 0
        while f"{base}[{k}]" in fields:
            out.append(replace(spec, name=f"{spec.name}.{k}", field=f"{base}[{k}]"))
            k += 1
    return out


@dataclass(frozen=True)
class IngestedFile:
    """One log written as a ride table by :func:`ingest_file`.

    Usable wherever a path is expected (``os.fspath`` gives ``output``).

    Attributes
    ----------
    source, output : Path
        The log read and the ride table written.
    rows, signals : int
        Grid samples and signals of the table.
    problems : tuple of dict
        The ingest report's problems (``kind``, ``message``).
    unmapped_topics, unmapped_types : tuple of str
        Topics no rule mapped to a signal, and their message types.
    """

    source: Path
    output: Path
    rows: int
    signals: int
    problems: tuple[dict[str, str], ...] = ()
    unmapped_topics: tuple[str, ...] = ()
    unmapped_types: tuple[str, ...] = ()

    def __fspath__(self) -> str:
        return str(self.output)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "source": str(self.source),
            "output": str(self.output),
            "rows": self.rows,
            "signals": self.signals,
            "problems": [dict(p) for p in self.problems],
            "unmapped_topics": list(self.unmapped_topics),
        }


def ingest_file(
    src: str | PathLike[str],
    out_dir: str | PathLike[str],
    **options: Any,
) -> IngestedFile:
    """Read ``src`` with :func:`read_ride` and write ``out_dir/<src stem>.parquet``
    atomically (a bag directory: ``<its name>.parquet``). Nothing is written when reading
    fails.

    Parameters
    ----------
    src : path-like
        The ride log (an MCAP file, a bag directory, a .db3 or ROS 1 .bag file).
    out_dir : path-like
        Directory of the ride table (created if missing).
    **options
        :func:`read_ride`'s keywords, e.g. ``**IngestOptions(...).read_kwargs()``, and
        ``progress``.

    Returns
    -------
    IngestedFile
        What was written (a path-like of the table written).
    """
    src_p = Path(src)
    out = Path(out_dir)
    table = read_ride(src_p, **options)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise IngestError(out, f"cannot create the output directory: {err}") from err
    written = write_ride_table(table, out / f"{ride_stem(src_p)}.parquet")
    report = table.report
    return IngestedFile(
        src_p,
        written,
        len(table),
        len(table.signals),
        tuple(dict(p) for p in report["problems"]),
        tuple(u["topic"] for u in report["unmapped_topics"]),
        tuple(u["schema_name"] for u in report["unmapped_topics"]),
    )
