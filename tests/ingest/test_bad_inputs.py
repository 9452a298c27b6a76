"""Every kind of bad input gives one clear error (or, lenient, a recorded problem)."""

from __future__ import annotations

import hashlib
import os
import re
import struct
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from axlebox.errors import AxleboxError, ConfigError, DataError
from axlebox.ingest import (
    CorruptRecordError,
    CrcMismatchError,
    DecodeError,
    EmptyFileError,
    IndexMismatchError,
    IngestWarning,
    MissingTopicError,
    NoSignalsError,
    NotMcapError,
    SchemaError,
    TruncatedFileError,
    UnknownEncodingError,
    read_ride,
)
from axlebox.ingest.records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    parse_channel,
    parse_chunk_header,
)

from .conftest import (
    KINDS,
    _encoder,
    footer,
    make_messages,
    records,
    summary_records,
    table_differences,
    with_summary_crc,
    write_ros2,
)


def first_chunk(data: bytes) -> tuple[int, int]:
    return next((off, n) for op, off, n in records(data) if op == OP_CHUNK)


# -- mutations of a good file -------------------------------------------------------------------
def truncate(data: bytes) -> bytes:
    return data[: int(len(data) * 0.6)]


def flip_in_chunk(data: bytes) -> bytes:
    off, n = first_chunk(data)
    ch = parse_chunk_header(data[off + 9 : off + 9 + n])
    at = off + 9 + ch.data_start + ch.data_length // 2
    return data[:at] + bytes([data[at] ^ 0x01]) + data[at + 1 :]


def absurd_record_length(data: bytes) -> bytes:
    off, _ = first_chunk(data)
    return data[: off + 1] + struct.pack("<Q", 2**62) + data[off + 9 :]


def absurd_chunk_size(data: bytes) -> bytes:
    off, _ = first_chunk(data)
    at = off + 9 + 16  # start time, end time, then uncompressed size
    return data[:at] + struct.pack("<Q", 2**40) + data[at + 8 :]


def absurd_inner_length(data: bytes) -> bytes:
    """The first Message record inside an uncompressed chunk claims 2^40 bytes (CRC zeroed)."""
    off, n = first_chunk(data)
    ch = parse_chunk_header(data[off + 9 : off + 9 + n])
    start = off + 9 + ch.data_start
    pos = start
    while data[pos] != OP_MESSAGE:
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    out = bytearray(data)
    out[pos + 1 : pos + 9] = struct.pack("<Q", 2**40)
    out[off + 9 + 24 : off + 9 + 28] = b"\0\0\0\0"  # no CRC: reach the walker
    return bytes(out)


def _write_channel(
    path: Path,
    *,
    schema_id: int | None,
    encoding: str = "cdr",
    schema_text: str | None = None,
    compression: str = "none",
) -> Path:
    msgs = make_messages(0.2, seed=4, topics={"/frame/imu": ("imu", 150.0)})
    name, text, _ = KINDS["imu"]
    comp = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}[compression]
    with open(path, "wb") as f:
        w = Writer(f, compression=comp)
        w.start("ros2", "test")
        sid = w.register_schema(name, "ros2msg", (schema_text or text).encode())
        cid = w.register_channel("/frame/imu", encoding, sid if schema_id is None else schema_id)
        for m in msgs:
            w.add_message(cid, m.log_time, _encoder("imu")(m.body), m.log_time)
        w.finish()
    return path


@pytest.fixture(scope="module")
def small_bytes(small_ride: Path) -> bytes:
    return small_ride.read_bytes()


Maker = Callable[[Path, bytes], Path]


def _from(mutate: Callable[[bytes], bytes]) -> Maker:
    def make(tmp: Path, good: bytes) -> Path:
        p = tmp / "bad.mcap"
        p.write_bytes(mutate(good))
        return p

    return make


def _raw(content: bytes) -> Maker:
    def make(tmp: Path, good: bytes) -> Path:
        p = tmp / "bad.mcap"
        p.write_bytes(content)
        return p

    return make


def _zstd_unknown_compression(tmp: Path, good: bytes) -> Path:
    p = _write_channel(tmp / "z.mcap", schema_id=None, compression="zstd")
    # the first chunk only: the summary (its chunk index) is CRC-protected
    data = p.read_bytes().replace(b"\x04\x00\x00\x00zstd", b"\x04\x00\x00\x00zzzz", 1)
    p.write_bytes(data)
    return p


def _empty_complete(tmp: Path, good: bytes) -> Path:
    """A whole MCAP file (Header, DataEnd, summary, Footer) without a channel or message."""
    p = tmp / "bad.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start("ros2", "test")
        w.finish()
    return p


BAD_INPUTS: list[tuple[str, Maker, dict[str, object], type[AxleboxError], str]] = [
    ("zero-length", _raw(b""), {}, EmptyFileError, r"file is empty \(0 bytes\)"),
    ("non-MCAP", _raw(b"PAR1" + bytes(100)), {}, NotMcapError, "not an MCAP file"),
    ("magic only, short", _raw(MAGIC[:5]), {}, TruncatedFileError, "only 5 bytes"),
    ("magic only", _raw(MAGIC), {}, EmptyFileError, "no messages: the file is only the 8-byte"),
    (
        "magic and Header only",
        _from(lambda d: d[: records(d)[0][1] + 9 + records(d)[0][2]]),
        {"lenient": True},
        EmptyFileError,
        "no messages: only the MCAP magic and a Header record",
    ),
    (
        "whole file without messages",
        _empty_complete,
        {},
        EmptyFileError,
        "no messages: only the MCAP magic and a Header record",
    ),
    (
        "truncated, strict",
        _from(truncate),
        {"strict": True},
        TruncatedFileError,
        r"truncated at byte \d+ of \d+",
    ),
    (
        "CRC mismatch",
        _from(flip_in_chunk),
        {},
        CrcMismatchError,
        r"CRC mismatch in chunk at byte \d+: stored 0x[0-9a-f]{8}, computed",
    ),
    (
        "missing schema",
        lambda t, g: _write_channel(t / "m.mcap", schema_id=7),
        {},
        SchemaError,
        "refers to schema id 7, which no Schema record",
    ),
    (
        "schemaless cdr",
        lambda t, g: _write_channel(t / "m.mcap", schema_id=0),
        {},
        SchemaError,
        "has no schema, but 'cdr' needs one",
    ),
    (
        "unparsable schema",
        lambda t, g: _write_channel(t / "m.mcap", schema_id=None, schema_text="float64[ x\n"),
        {},
        SchemaError,
        "cannot parse schema 'sensor_msgs/msg/Imu'",
    ),
    (
        "unknown encoding",
        lambda t, g: _write_channel(t / "m.mcap", schema_id=None, encoding="cbor"),
        {},
        UnknownEncodingError,
        "no decoder for message encoding 'cbor'",
    ),
    (
        "unknown compression",
        _zstd_unknown_compression,
        {},
        UnknownEncodingError,
        "unknown compression 'zzzz'",
    ),
    (
        "required topic missing",
        _from(lambda d: d),
        {"require": ["/vehicle/odometer"]},
        MissingTopicError,
        "required topic '/vehicle/odometer' has no decodable messages",
    ),
    (
        "absurd record length",
        _from(absurd_record_length),
        {},
        CorruptRecordError,
        r"claims 4611686018427387904 bytes, \d+ remain",
    ),
    (
        "absurd chunk size",
        _from(absurd_chunk_size),
        {},
        CorruptRecordError,
        "declares 1099511627776 uncompressed bytes",
    ),
    (
        "absurd length inside a chunk",
        _from(absurd_inner_length),
        {},
        CorruptRecordError,
        r"inside chunk, at byte \d+ of the chunk: a record length points past",
    ),
]


@pytest.mark.parametrize(
    ("case", "make", "options", "error", "match"), BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS]
)
def test_bad_input_raises_one_clear_error(
    tmp_path: Path,
    small_bytes: bytes,
    case: str,
    make: Maker,
    options: dict[str, object],
    error: type[AxleboxError],
    match: str,
) -> None:
    path = make(tmp_path, small_bytes)
    tracemalloc.start()
    try:
        with pytest.raises(error, match=match) as info:
            read_ride(path, **options)  # type: ignore[arg-type]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg
    assert isinstance(info.value, DataError | ConfigError)
    assert peak < 64 * 2**20, f"{case}: peak {peak / 2**20:.0f} MiB"


def test_truncated_file_is_salvaged_and_reported(
    tmp_path: Path, small_bytes: bytes, small_ride: Path
) -> None:
    whole = read_ride(small_ride)
    path = _from(truncate)(tmp_path, small_bytes)
    with pytest.warns(IngestWarning, match="truncated at byte"):
        ride = read_ride(path)
    rep = ride.report
    assert rep["truncated"] and rep["bytes_lost"] > 0
    assert rep["problems"][0]["kind"] == "TruncatedFileError"
    assert 0 < len(ride) < len(whole)
    n = len(ride)
    for name in ("axlebox_fl.acc.z", "frame.gyro.x"):
        same = ride.valid[name] & whole.valid[name][:n]
        assert same.sum() > 0.5 * n
        assert (ride.signals[name][same] == whole.signals[name][:n][same]).all()


@pytest.mark.parametrize("cut", [9000, 20000, -40, -9, -1])
def test_truncation_anywhere_salvages_or_refuses(
    tmp_path: Path, small_bytes: bytes, cut: int
) -> None:
    path = tmp_path / "cut.mcap"
    path.write_bytes(small_bytes[:cut])
    with pytest.raises(TruncatedFileError):
        read_ride(path, strict=True)
    with pytest.warns(IngestWarning, match="truncated"):
        ride = read_ride(path)
    assert ride.report["truncated"] and len(ride) > 0
    assert ride.meta["source"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("cut", [9, 30, 100, 1000, 5000])
def test_truncation_before_any_message_is_an_error(
    tmp_path: Path, small_bytes: bytes, cut: int
) -> None:
    """Nothing to salvage: not a 0-row table (issue 13, item 9)."""
    path = tmp_path / "cut.mcap"
    path.write_bytes(small_bytes[:cut])
    for strict in (True, False):
        with pytest.raises(
            EmptyFileError, match=rf"no messages: only (the MCAP magic and a Header|{cut} bytes)"
        ):
            read_ride(path, strict=strict)


def test_lenient_skips_a_bad_chunk_and_records_it(
    tmp_path: Path, small_bytes: bytes, small_ride: Path
) -> None:
    path = _from(flip_in_chunk)(tmp_path, small_bytes)
    with pytest.warns(IngestWarning) as caught:
        ride = read_ride(path, lenient=True)
    assert "CRC mismatch" in str(caught[0].message)
    rep = ride.report
    assert rep["chunks_skipped"] == 1
    kinds = [p["kind"] for p in rep["problems"]]
    assert kinds[0] == "CrcMismatchError" and set(kinds[1:]) == {"IndexMismatchError"}
    assert any("in the statistics" in p["message"] for p in rep["problems"])  # what was lost
    assert len(ride.signals) == len(read_ride(small_ride).signals)


def test_lenient_skips_a_channel_without_schema(tmp_path: Path) -> None:
    path = _write_channel(tmp_path / "m.mcap", schema_id=7)
    # the only channel skipped: nothing left to make a table of (issue 15, item 4)
    with (
        pytest.warns(IngestWarning, match="schema id 7"),
        pytest.raises(
            NoSignalsError,
            match=r"m\.mcap: no topic matched a signal rule; unmapped: /frame/imu \(cdr\); 1 "
            r"problem\(s\), the first: SchemaError: .*m\.mcap: topic '/frame/imu' \(channel 1\) "
            "refers to schema id 7",
        ),
    ):
        read_ride(path, lenient=True)


def test_strict_and_lenient_exclude_each_other(small_ride: Path) -> None:
    with pytest.raises(ValueError, match="strict and lenient exclude each other"):
        read_ride(small_ride, strict=True, lenient=True)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"time_source": "gps"}, "time_source must be one of"),
        ({"rate_hz": 0.0}, "rate_hz must be a positive number"),
        ({"max_gap_s": -1.0}, "max_gap_s must be a non-negative number"),
    ],
)
def test_bad_options(small_ride: Path, options: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        read_ride(small_ride, **options)  # type: ignore[arg-type]


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="file not found"):
        read_ride(tmp_path / "nope.mcap")
    with pytest.raises(DataError, match="is a directory"):
        read_ride(tmp_path)
    locked = tmp_path / "locked.mcap"
    locked.write_bytes(b"x")
    locked.chmod(0)
    if os.access(locked, os.R_OK):  # running as root: permissions do not apply
        return
    with pytest.raises(DataError, match="cannot read the file"):
        read_ride(locked)


def test_clock_far_off_is_refused(tmp_path: Path) -> None:
    """One channel stamped in 1970 and one now: a wrong clock, not a 54-year ride."""
    msgs = make_messages(
        0.2, seed=1, topics={"/frame/imu": ("imu", 150.0), "/axlebox_fl/imu": ("imu", 150.0)}
    )
    for m in msgs:
        if m.topic == "/frame/imu":
            m.body["header"]["stamp"]["sec"] = 5
    path = write_ros2(tmp_path / "clock.mcap", msgs)
    with pytest.raises(DataError, match="a clock is wrong; try time_source='log_time'"):
        read_ride(path)
    assert len(read_ride(path, time_source="log_time")) > 0


def test_io_errors_become_ingest_errors(small_ride: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("axlebox.ingest.scan.open", refuse, raising=False)
    with pytest.raises(DataError, match="cannot read the file: Permission denied"):
        read_ride(small_ride)


# -- the summary is a copy, the data section the truth (issue 13, items 1 and 3) -----------------
def summary_channel_id_flipped(data: bytes) -> bytes:
    """One bit of a summary Channel record's id flipped, so that it claims the id of another
    channel of the same type (before the fix: two IMUs merged, a third dropped, 0 problems)."""
    chans = [
        (off, parse_channel(data[off + 9 : off + 9 + n]))
        for op, off, n in summary_records(data)
        if op == OP_CHANNEL
    ]
    schema = {c.id: c.schema_id for _, c in chans}
    off, _ = next((o, c) for o, c in chans if schema.get(c.id ^ 1) == c.schema_id)
    out = bytearray(data)
    out[off + 9] ^= 1
    return bytes(out)


@pytest.mark.parametrize("crc", ["stored", "none stored"])
def test_summary_that_disagrees_with_the_chunks_is_reported_and_the_chunks_win(
    tmp_path: Path, small_bytes: bytes, small_ride: Path, crc: str
) -> None:
    data = summary_channel_id_flipped(small_bytes)
    if crc == "none stored":  # a writer without CRCs: only the comparison with the chunks tells
        data = with_summary_crc(data, 0)
    path = tmp_path / "summary.mcap"
    path.write_bytes(data)
    match = (
        "summary CRC mismatch"
        if crc == "stored"
        else r"summary defines channel id \d+ twice|differs from the data section's"
    )
    with pytest.warns(IngestWarning) as caught:
        ride = read_ride(path)
    assert any(re.search(match, str(w.message)) for w in caught)
    assert table_differences(read_ride(small_ride), ride) == []
    assert {p["kind"] for p in ride.report["problems"]} == {"IndexMismatchError"}
    with pytest.raises(IndexMismatchError, match=match):
        read_ride(path, strict=True)


def chunk_removed(data: bytes) -> bytes:
    """The second chunk and its message indexes cut out, the Footer moved to the summary's new
    place and its CRC recomputed: only the indexes and statistics can tell what is missing."""
    recs = records(data)
    i = next(k for k, r in enumerate(recs) if r[0] == OP_CHUNK and k > 1)
    j = i + 1
    while recs[j][0] == OP_MESSAGE_INDEX:
        j += 1
    a, b = recs[i][1], recs[j][1]
    out = bytearray(data[:a] + data[b:])
    at, start = footer(bytes(out))
    offsets = struct.unpack_from("<Q", out, at + 17)[0]
    struct.pack_into("<QQ", out, at + 9, start - (b - a), offsets - (b - a))
    return with_summary_crc(bytes(out))


def test_a_removed_chunk_is_reported(tmp_path: Path, small_bytes: bytes, small_ride: Path) -> None:
    path = tmp_path / "removed.mcap"
    path.write_bytes(chunk_removed(small_bytes))
    with pytest.warns(IngestWarning):
        ride = read_ride(path)
    assert table_differences(read_ride(small_ride), ride)  # a part of the ride is missing ...
    messages = [p["message"] for p in ride.report["problems"]]
    assert any("message counts differ" in m for m in messages)  # ... and the report says so
    assert any("listed chunks not found" in m for m in messages)
    with pytest.raises(IndexMismatchError):
        read_ride(path, strict=True)


def message_index_as_message(data: bytes, topic: str) -> bytes:
    """The MessageIndex record of ``topic`` after the first chunk re-typed as a Message record."""
    cid = next(
        parse_channel(data[off + 9 : off + 9 + n]).id
        for op, off, n in summary_records(data)
        if op == OP_CHANNEL and parse_channel(data[off + 9 : off + 9 + n]).topic == topic
    )
    off = next(
        off
        for op, off, n in records(data)
        if op == OP_MESSAGE_INDEX and struct.unpack_from("<H", data, off + 9)[0] == cid
    )
    out = bytearray(data)
    out[off] = OP_MESSAGE
    return bytes(out)


@pytest.mark.parametrize("topic", ["/axlebox_fl/imu", "/frame/imu", "/vehicle/speed"])
def test_a_record_that_is_not_a_message_of_its_channel_never_becomes_a_signal(
    tmp_path: Path, ros2_ride: Path, topic: str
) -> None:
    """Before the fix: three all-zero gyro columns marked valid, 0 problems."""
    path = tmp_path / "retyped.mcap"
    path.write_bytes(message_index_as_message(ros2_ride.read_bytes(), topic))
    with (
        warnings.catch_warnings(),
        pytest.raises(
            DecodeError, match=f"topic '{topic}': .*(not of this type|does not decode as)"
        ),
    ):
        warnings.simplefilter("ignore", IngestWarning)  # the message index disagrees first
        read_ride(path)
    with pytest.warns(IngestWarning) as caught:
        ride = read_ride(path, lenient=True)
    assert any(re.search("not of this type|does not decode as", str(w.message)) for w in caught)
    assert table_differences(read_ride(ros2_ride), ride) == []
    kinds = {p["kind"] for p in ride.report["problems"]}
    # the count and the index disagree; the stray record sits outside any chunk CRC
    assert kinds == {"DecodeError", "IndexMismatchError", "NoCrc"}
