"""Fuzzing over mutated files: nothing is ever silently changed (issue 13, "the guard").

Mutations of real files (the project's simulator, mcap's writers in several layouts, the real
bags of ``tests.shared_data``): bit flips, byte runs, 64-bit values, inserted bytes, cuts
anywhere and at record boundaries, duplicated, removed and swapped records, ids changed in
summary and chunk records (with the CRC left stale, recomputed or zeroed, as a writer without
CRCs would leave it). For every mutant the result is one of

- a one-line axlebox error naming the file;
- a table identical to the original's (:func:`tests.ingest.conftest.table_differences`);
- a table that differs, with a problem (an error kind, not a note) in its report that the
  original's has not; or, only for a file that stores no CRC at all (its report says
  ``NoCrc``), a table whose message values differ, which nothing in the file can reveal.

Never a silent difference. Also: no hang, bounded memory. ``FUZZ_EXAMPLES=10000`` runs a longer,
random campaign; ``FUZZ_LOG=file`` appends one line per mutant (seed, mode, first mutation,
outcome, new problem kinds) to count the outcomes (bench/RESULTS.md).
"""

from __future__ import annotations

import os
import shutil
import struct
import tempfile
import time
import tracemalloc
import warnings
import zlib
from functools import cache
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from axlebox.errors import AxleboxError
from axlebox.ingest import IngestError, NoSignalsError, RideTable, read_ride
from axlebox.ingest.records import (
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    OP_SCHEMA,
    parse_chunk_header,
)

from .conftest import (
    SHARED,
    make_messages,
    records,
    summary_records,
    table_differences,
    with_summary_crc,
    write_ros1_imu,
    write_ros2,
)

TOPICS = {
    "/frame/imu": ("imu", 150.0),
    "/vehicle/speed": ("twist", 10.0),
    "/ws1_left/strain": ("strain", 150.0),
}
MODES = ("default", "strict", "lenient")


@cache
def seeds() -> dict[str, bytes]:
    """Small valid files (a module-level cache, not a fixture: hypothesis prints arguments).

    The files whose Metadata records the table keeps carry a data-section CRC (the simulator
    writes one): without it nothing in MCAP protects a Metadata record, so no reader could see
    a flipped bit in the ride id. The others are chunked with CRCs, as recorders write them.
    """
    from axlebox.sim import RideSpec, simulate_ride, write_ride
    from axlebox.vehicle import load_vehicle

    d = Path(tempfile.mkdtemp(prefix="axlebox-fuzz-"))
    msgs = make_messages(0.15, seed=11, topics=TOPICS)
    plain = {"metadata": False}
    out = {
        "none": write_ros2(
            d / "n.mcap", msgs, compression="none", chunk_size=2048, **plain
        ).read_bytes(),
        "zstd": write_ros2(
            d / "z.mcap", msgs, compression="zstd", chunk_size=4096, **plain
        ).read_bytes(),
        "lz4": write_ros2(
            d / "l.mcap", msgs, compression="lz4", chunk_size=4096, **plain
        ).read_bytes(),
        "ros1": write_ros1_imu(
            d / "r1.mcap", [m for m in msgs if m.topic == "/frame/imu"]
        ).read_bytes(),
        "flat": write_ros2(
            d / "f.mcap", msgs, compression="none", chunked=False, indexed=False, data_crc=True
        ).read_bytes(),
        "sim": write_ride(
            simulate_ride(RideSpec("fuzz", duration_s=0.2), load_vehicle()), d / "sim.mcap"
        ).read_bytes(),
    }
    shutil.rmtree(d)
    for path in sorted(
        [*SHARED.glob("mcap-rosbag2/*/*.mcap"), *SHARED.glob("mcap-rosbags-rs/*.mcap")]
    ):
        out[f"real:{path.name}"] = path.read_bytes()
    return out


def _read(path: Path, mode: str) -> RideTable:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_ride(path, strict=mode == "strict", lenient=mode == "lenient")


@cache
def original(which: str) -> RideTable | None:
    """The seed's table; None for a seed no topic of which maps to a signal (the rosbag2 bags
    of strings and test types): reading it is an error (NoSignalsError), and so must be every
    mutant's."""
    d = Path(tempfile.mkdtemp(prefix="axlebox-fuzz-"))
    path = d / "orig.mcap"
    path.write_bytes(seeds()[which])
    try:
        return _read(path, "strict")
    except NoSignalsError:
        return None
    finally:
        shutil.rmtree(d)


KINDS = (
    "flip",
    "run",
    "u64",
    "insert",
    "cut",
    "cut_record",
    "dup_record",
    "drop_record",
    "swap_records",
    "summary_id",
    "chunk_id",
)
mutation = st.tuples(st.sampled_from(KINDS), st.integers(0, 10**9), st.integers(0, 2**16))


def _set_id(buf: bytearray, at: int, value: int) -> None:
    buf[at : at + 2] = struct.pack("<H", value % 8)


def _chunk_id(buf: bytearray, at: int, value: int) -> bool:
    """Change the id of a Schema, Channel or Message record inside an uncompressed chunk; the
    chunk CRC stale or recomputed (then only the indexes and the summary can tell)."""
    chunks = [(off, n) for op, off, n in records(bytes(buf)) if op == OP_CHUNK]
    if not chunks:
        return False
    off, n = chunks[at % len(chunks)]
    body = off + 9
    try:
        ch = parse_chunk_header(bytes(buf[body : body + n]))
    except Exception:
        return False
    if ch.compression:
        return False
    start = body + ch.data_start
    inner = [
        r
        for r in records(bytes(buf), start, start + ch.data_length)
        if r[0] in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE)
    ]
    if not inner:
        return False
    _set_id(buf, inner[(at // 7) % len(inner)][1] + 9, value)
    if (value >> 3) & 1:
        crc = zlib.crc32(bytes(buf[start : start + ch.data_length]))
        buf[body + 24 : body + 28] = struct.pack("<I", crc)
    return True


def mutate(data: bytes, ops: list[tuple[str, int, int]]) -> bytes:
    buf = bytearray(data)
    for op, at, value in ops:
        if not buf:
            break
        i = at % len(buf)
        recs = records(bytes(buf)) if op.endswith(("record", "records")) else []
        if op == "flip":
            buf[i] ^= 1 + value % 255
        elif op == "run":
            buf[i : i + 1 + value % 32] = bytes([value >> 8 & 0xFF]) * (1 + value % 32)
        elif op == "u64":
            buf[i : i + 8] = [0, 1, 2**31, 2**40, 2**63 - 1, 2**64 - 1][value % 6].to_bytes(
                8, "little"
            )
        elif op == "insert":
            buf[i:i] = bytes([value & 0xFF])
        elif op == "cut":
            del buf[i:]
        elif op == "summary_id" and len(buf) > 64:
            defs = [r for r in summary_records(bytes(buf)) if r[0] in (OP_SCHEMA, OP_CHANNEL)]
            if defs:
                _set_id(buf, defs[at % len(defs)][1] + 9, value)
                crc = (value >> 3) % 3  # 0: the stale CRC, 1: recomputed, 2: none stored
                if crc:
                    buf = bytearray(with_summary_crc(bytes(buf), None if crc == 1 else 0))
        elif op == "chunk_id":
            _chunk_id(buf, at, value)
        elif recs:
            _, off, n = recs[at % len(recs)]
            end = off + 9 + n
            if op == "cut_record":
                del buf[off:]
            elif op == "dup_record":
                buf[end:end] = buf[off:end]
            elif op == "drop_record":
                del buf[off:end]
            elif op == "swap_records" and end < len(buf) - 8:
                nxt = [r for r in recs if r[1] == end]
                if nxt:
                    stop = end + 9 + nxt[0][2]
                    buf[off:stop] = buf[end:stop] + buf[off:end]
    return bytes(buf)


def check(path: Path, which: str, mode: str) -> tuple[str, str]:
    """The property for one mutant at ``path``: returns (outcome, detail); fails if silent."""
    try:
        ride = _read(path, mode)
    except AxleboxError as err:
        msg = str(err)
        assert "\n" not in msg, msg
        assert not isinstance(err, IngestError) or msg.startswith(f"{path}: "), msg
        return "error", type(err).__name__
    base = original(which)
    assert base is not None, f"a table from a mutant of {which}, which maps nothing"
    diffs = table_differences(base, ride)
    if not diffs:
        return "identical", ""
    kinds = {p["kind"] for p in ride.report["problems"]}
    before = {p["kind"] for p in base.report["problems"]}
    new = {k for k in kinds - before if k.endswith("Error")}  # notes (NoSpeed) don't count
    if not new and "NoCrc" in before:
        # a file without any CRC (rosbags-rs writes none): a changed payload byte is a valid
        # message with other values, which no reader can tell; the original's report says so
        return "unprotected", ""
    assert new, f"silent difference ({which}, {mode}): {diffs[:4]}"
    return "covered", ",".join(sorted(new))


#: FUZZ_EXAMPLES=10000 for a longer, random run; the default is a fixed run of ~20 s.
@settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", "1500")),
    deadline=None,
    derandomize="FUZZ_EXAMPLES" not in os.environ,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    which=st.sampled_from(sorted(seeds())),
    ops=st.lists(mutation, min_size=1, max_size=3),
    mode=st.sampled_from(MODES),
)
@example(which="lz4", ops=[("run", 51, 2355)], mode="default")  # 151 MB lz4 buffer, found
@example(  # the DataEnd (and its CRC) removed from an unchunked file: found
    which="flat",
    ops=[("drop_record", 9, 0), ("drop_record", 119, 0), ("drop_record", 1024, 0)],
    mode="default",
)
def test_mutated_files_give_an_error_the_same_table_or_a_reported_difference(
    tmp_path: Path, which: str, ops: list[tuple[str, int, int]], mode: str
) -> None:
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(mutate(seeds()[which], ops))
    original(which)  # outside the time and memory measurement
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        outcome, detail = check(path, which, mode)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 5.0
    assert peak < 64 * 2**20
    if log := os.environ.get("FUZZ_LOG"):
        with open(log, "a") as f:
            f.write(f"{which}\t{mode}\t{ops[0][0]}\t{outcome}\t{detail}\n")
