"""Vectorised decoding of fixed-layout ROS 2 CDR messages, a whole chunk at a time.

A message type is *fixed-layout* when it has no sequences (``T[]``, ``T[<=N]``): then every
field sits at an offset that depends only on the lengths of the strings before it (the
``header.frame_id``). :func:`compile_program` turns the schema into a short list of steps
(align, size, type, output column); :func:`decode_batch` runs it over every message of a chunk
in compiled code and returns an ``(n_fields, n_messages)`` float64 array.

CDR rules followed (as ROS 2 / Fast-CDR and mcap-ros2-support): a 4-byte encapsulation header
whose second byte is the kind (0 big endian, 1 little endian; parameter-list kinds are not
fixed-layout and go to the per-message decoder); every primitive aligned to its own size, counted
from the end of the encapsulation header (so 8-byte values sit at multiples of 8 from byte 4);
strings as uint32 length (including the terminating NUL) then the bytes. The same kernel reads
ROS 1 serialization (``plain``: little endian, packed, no encapsulation header).

Each message is bounds-checked; a message that does not fit its declared length gets
``status != 0`` and is left to the per-message decoder. A message with bytes left over after its
last field (more than CDR's final padding to 4 bytes; any for ROS 1) is not of this type at all
(:data:`STATUS_TOO_LONG`): no decoder should read it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from axlebox.ingest.ros2msg import PRIMITIVE_SIZES, MsgDefs, normalize_type

__all__ = ["STATUS_TOO_LONG", "CdrProgram", "compile_program", "decode_batch", "decode_into"]

_DTYPE_CODES = {
    "bool": 0,
    "byte": 0,
    "char": 0,
    "uint8": 0,
    "int8": 1,
    "uint16": 2,
    "int16": 3,
    "uint32": 4,
    "int32": 5,
    "uint64": 6,
    "int64": 7,
    "float32": 8,
    "float64": 9,
}
#: Types with more leaves than this are left to the per-message decoder.
MAX_LEAVES = 100_000
#: decode status: the payload is longer than the type (plus CDR's final padding to 4 bytes)
STATUS_TOO_LONG = 4


@dataclass(frozen=True)
class CdrProgram:
    """Compiled layout of one message type; ``fields[j]`` is output row ``j``.

    The type's leaves are cut into *segments* at its strings. Inside a segment every offset is
    fixed once the segment's start is known modulo 8 (the largest alignment), so for each
    segment ``s`` and residue ``r`` the tables hold the segment length ``seg_len[s, r]`` and the
    offsets ``rel[s, r, j]`` of its wanted fields; a string follows every segment but the last.
    """

    type_name: str
    fields: tuple[str, ...]
    seg_len: np.ndarray  # (n_seg, 8)
    rel: np.ndarray  # (n_seg, 8, max_reads)
    n_reads: np.ndarray  # (n_seg,)
    read_out: np.ndarray  # (n_seg, max_reads)
    read_dtype: np.ndarray  # (n_seg, max_reads)
    read_size: np.ndarray  # (n_seg, max_reads)
    plain: bool = False  # ROS 1 serialization: no encapsulation header, no alignment


def _steps(defs: MsgDefs, tname: str, prefix: str, depth: int) -> list[tuple[str, str]]:
    """Flatten to (path, primitive type or 'string') in wire order; raise on sequences."""
    if depth > 16:
        raise ValueError("message nesting deeper than 16")
    out: list[tuple[str, str]] = []
    for f in defs[tname]:
        if f.array == -1:
            raise ValueError(f"{prefix}{f.name} is a sequence")
        if f.array is not None and f.array > MAX_LEAVES:
            raise ValueError(f"{prefix}{f.name} is too long an array")
        names = [f.name] if f.array is None else [f"{f.name}[{i}]" for i in range(f.array)]
        for n in names:
            if f.is_string:
                out.append((prefix + n, "string"))
            elif f.is_primitive:
                out.append((prefix + n, f.type))
            else:
                out.extend(_steps(defs, f.type, prefix + n + ".", depth + 1))
        if len(out) > MAX_LEAVES:
            raise ValueError("too many fields")
    return out


def compile_program(
    defs: MsgDefs, root: str, wanted: Sequence[str], *, plain: bool = False
) -> CdrProgram | None:
    """Build the decoding program of ``root`` for the numeric fields ``wanted``.

    ``plain=True`` compiles for ROS 1 serialization (little endian, packed, no encapsulation
    header; strings without alignment), the same layout machinery without padding.

    Returns None when the type is not fixed-layout (has sequences) or a wanted field is not a
    numeric leaf, i.e. when the per-message decoder must be used.
    """
    root = normalize_type(root)
    try:
        flat = _steps(defs, root, "", 0)
    except (ValueError, KeyError):
        return None
    col = {name: j for j, name in enumerate(wanted)}
    segments: list[list[tuple[str, str]]] = [[]]
    for path, ptype in flat:
        if ptype == "string":
            segments.append([])
        else:
            segments[-1].append((path, ptype))
    found = {path for path, _ in flat if path in col}
    if found != set(col):
        return None
    n_seg = len(segments)
    width = max(1, max(sum(p in col for p, _ in seg) for seg in segments))
    seg_len = np.zeros((n_seg, 8), np.int64)
    rel = np.zeros((n_seg, 8, width), np.int64)
    n_reads = np.zeros(n_seg, np.int64)
    read_out = np.full((n_seg, width), -1, np.int64)
    read_dtype = np.full((n_seg, width), -1, np.int64)
    read_size = np.zeros((n_seg, width), np.int64)
    for s, seg in enumerate(segments):
        reads = [(p, t) for p, t in seg if p in col]
        n_reads[s] = len(reads)
        for j, (p, t) in enumerate(reads):
            read_out[s, j] = col[p]
            read_dtype[s, j] = _DTYPE_CODES[t]
            read_size[s, j] = PRIMITIVE_SIZES[t]
        for r in range(8):
            pos = r
            j = 0
            for p, t in seg:
                size = PRIMITIVE_SIZES[t]
                if not plain:
                    pos += -pos % size
                if p in col:
                    rel[s, r, j] = pos - r
                    j += 1
                pos += size
            seg_len[s, r] = pos - r
    return CdrProgram(
        root, tuple(wanted), seg_len, rel, n_reads, read_out, read_dtype, read_size, plain
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _load(buf, p, size, le):  # type: ignore[no-untyped-def]
    """Unsigned integer of ``size`` bytes at ``buf[p]`` (written out so LLVM merges the loads)."""
    if size == 8:
        if le:
            return (
                np.uint64(buf[p])
                | (np.uint64(buf[p + 1]) << np.uint64(8))
                | (np.uint64(buf[p + 2]) << np.uint64(16))
                | (np.uint64(buf[p + 3]) << np.uint64(24))
                | (np.uint64(buf[p + 4]) << np.uint64(32))
                | (np.uint64(buf[p + 5]) << np.uint64(40))
                | (np.uint64(buf[p + 6]) << np.uint64(48))
                | (np.uint64(buf[p + 7]) << np.uint64(56))
            )
        return (
            np.uint64(buf[p + 7])
            | (np.uint64(buf[p + 6]) << np.uint64(8))
            | (np.uint64(buf[p + 5]) << np.uint64(16))
            | (np.uint64(buf[p + 4]) << np.uint64(24))
            | (np.uint64(buf[p + 3]) << np.uint64(32))
            | (np.uint64(buf[p + 2]) << np.uint64(40))
            | (np.uint64(buf[p + 1]) << np.uint64(48))
            | (np.uint64(buf[p]) << np.uint64(56))
        )
    if size == 4:
        if le:
            return (
                np.uint64(buf[p])
                | (np.uint64(buf[p + 1]) << np.uint64(8))
                | (np.uint64(buf[p + 2]) << np.uint64(16))
                | (np.uint64(buf[p + 3]) << np.uint64(24))
            )
        return (
            np.uint64(buf[p + 3])
            | (np.uint64(buf[p + 2]) << np.uint64(8))
            | (np.uint64(buf[p + 1]) << np.uint64(16))
            | (np.uint64(buf[p]) << np.uint64(24))
        )
    if size == 2:
        if le:
            return np.uint64(buf[p]) | (np.uint64(buf[p + 1]) << np.uint64(8))
        return np.uint64(buf[p + 1]) | (np.uint64(buf[p]) << np.uint64(8))
    return np.uint64(buf[p])


@numba.njit(cache=True, nogil=True)
def _decode(  # type: ignore[no-untyped-def]
    buf,
    d_start,
    d_len,
    seg_len,
    rel,
    n_reads,
    read_out,
    read_dtype,
    read_size,
    res,
    aux,
    at,
    plain,
    stamp_row,
    hdr,
):
    """Decode message ``i`` into column ``at + i`` of ``res`` and column ``i`` of ``aux`` (output
    rows past ``res``'s go to ``aux``; every row written; NaN if bad); with ``stamp_row >= 0``,
    rows ``stamp_row`` and ``stamp_row + 1`` (seconds, nanoseconds; in ``aux``) also give
    ``hdr[at + i]``, the stamp in ns (-1 if bad)."""
    n = d_start.shape[0]
    n_out = res.shape[0]
    n_aux = aux.shape[0]
    status = np.zeros(n, np.int8)
    u8 = np.zeros(1, np.uint64)
    f8 = u8.view(np.float64)
    u4 = np.zeros(1, np.uint32)
    f4 = u4.view(np.float32)
    n_seg = seg_len.shape[0]
    for i in range(n):
        base = d_start[i]
        length = d_len[i]
        if plain:  # ROS 1: little endian, no header, no padding
            le = True
            origin = 0
        else:
            if length < 4:
                status[i] = 1
                res[:, at + i] = np.nan
                aux[:, i] = np.nan
                if stamp_row >= 0:
                    hdr[at + i] = -1
                continue
            enc = buf[base + 1]
            if enc > 1 or buf[base] != 0:
                status[i] = 2
                res[:, at + i] = np.nan
                aux[:, i] = np.nan
                if stamp_row >= 0:
                    hdr[at + i] = -1
                continue
            le = enc == 1
            origin = 4  # offsets count from the end of the encapsulation header
        pos = origin
        ok = True
        for s in range(n_seg):
            r = (pos - origin) & 7
            seg = seg_len[s, r]
            if pos + seg > length:
                ok = False
                break
            for j in range(n_reads[s]):
                p = base + pos + rel[s, r, j]
                d = read_dtype[s, j]
                sz = read_size[s, j]
                u = _load(buf, p, sz, le)
                if d == 9:
                    u8[0] = u
                    v = f8[0]
                elif d == 8:
                    u4[0] = np.uint32(u)
                    v = np.float64(f4[0])
                elif d == 1 or d == 3 or d == 5 or d == 7:
                    bits = 8 * sz
                    iv = np.int64(u)
                    if bits < 64 and (iv >> (bits - 1)) & 1:
                        iv -= np.int64(1) << bits
                    v = np.float64(iv)
                else:
                    v = np.float64(u)
                row = read_out[s, j]
                if row < n_out:
                    res[row, at + i] = v
                else:
                    aux[row - n_out, i] = v
            pos += seg
            if s < n_seg - 1:  # a string: uint32 length (incl. NUL) aligned to 4, then bytes
                if not plain:
                    pos += -(pos - origin) % 4
                if pos + 4 > length:
                    ok = False
                    break
                slen = np.int64(_load(buf, base + pos, 4, le))
                pos += 4
                if slen > length - pos:
                    ok = False
                    break
                pos += slen
        if ok and length - pos > (0 if plain else 3):
            status[i] = 4
            ok = False
        elif not ok:
            status[i] = 3
        if not ok:
            for j in range(n_out):
                res[j, at + i] = np.nan
            for j in range(n_aux):
                aux[j, i] = np.nan
        if stamp_row >= 0:
            sec, nsec = aux[stamp_row - n_out, i], aux[stamp_row - n_out + 1, i]
            if ok and np.isfinite(sec) and np.isfinite(nsec):  # a float stamp may be NaN
                hdr[at + i] = np.int64(sec) * 1_000_000_000 + np.int64(nsec)
            else:
                hdr[at + i] = -1
    return status


def decode_into(
    program: CdrProgram,
    buf: np.ndarray,
    data_start: np.ndarray,
    data_length: np.ndarray,
    out: np.ndarray,
    at: int,
    aux: np.ndarray | None = None,
    stamp: tuple[int, np.ndarray] | None = None,
) -> np.ndarray:
    """Decode the messages at ``buf[data_start[i]:][:data_length[i]]`` into ``out[:, at + i]``.

    ``out`` has one row per field of ``program`` (float64, C order) and at least
    ``at + len(data_start)`` columns; or, with ``aux``, one row per leading field, the fields
    after them going to ``aux[:, i]`` (shape ``(the rest, len(data_start))``: fields read but
    not kept, such as the header stamp). Returns the status per message: 0 decoded; 1 shorter
    than the encapsulation header; 2 encapsulation kind not plain CDR; 3 the message ends before
    its fields do; 4 (:data:`STATUS_TOO_LONG`) bytes are left after its last field (the columns
    are NaN for status != 0). ``stamp = (row, hdr)``: fields ``row`` and ``row + 1`` (rows of
    ``aux``) are the header stamp's seconds and nanoseconds, and ``hdr[at + i]`` (int64) gets
    the stamp in ns (-1 for status != 0).
    """
    m = data_start.shape[0]
    if aux is None:
        aux = np.empty((0, m))
    if (
        out.shape[0] + aux.shape[0] != len(program.fields)
        or out.shape[1] < at + m
        or aux.shape[1] != m
    ):
        raise ValueError(
            f"out and aux have shapes {out.shape} and {aux.shape}, need "
            f"({len(program.fields)} rows together, >= {at + m} and {m} columns)"
        )
    stamp_row, hdr = stamp if stamp is not None else (-1, np.empty(0, np.int64))
    if stamp is not None and not (
        out.shape[0] <= stamp_row < len(program.fields) - 1 and hdr.shape[0] >= at + m
    ):
        raise ValueError(f"stamp row {stamp_row} or its {hdr.shape[0]} times do not fit")
    status: np.ndarray = _decode(
        buf,
        data_start,
        data_length,
        program.seg_len,
        program.rel,
        program.n_reads,
        program.read_out,
        program.read_dtype,
        program.read_size,
        out,
        aux,
        at,
        program.plain,
        stamp_row,
        hdr,
    )
    return status


def decode_batch(
    program: CdrProgram, buf: np.ndarray, data_start: np.ndarray, data_length: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Decode messages into a new ``(len(program.fields), n_messages)`` array.

    Returns ``(values, status)``; see :func:`decode_into`.
    """
    out = np.empty((len(program.fields), data_start.shape[0]))
    return out, decode_into(program, buf, data_start, data_length, out, 0)
