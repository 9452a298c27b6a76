"""Vectorised decoding of fixed-layout ROS 2 CDR messages, a whole chunk at a time.

A message type is *fixed-layout* when it has no sequences (``T[]``, ``T[<=N]``): then every
field sits at an offset that depends only on the lengths of the strings before it (the
``header.frame_id``). :func:`compile_program` turns the schema into a short list of steps
(align, size, type, output column); :func:`decode_batch` runs it over every message of a chunk
in compiled code and returns an ``(n_messages, n_fields)`` float64 array.

CDR rules followed (as ROS 2 / Fast-CDR and mcap-ros2-support): a 4-byte encapsulation header
whose second byte is the kind (0 big endian, 1 little endian; parameter-list kinds are not
fixed-layout and go to the per-message decoder); every primitive aligned to its own size, counted
from the end of the encapsulation header (so 8-byte values sit at multiples of 8 from byte 4);
strings as uint32 length (including the terminating NUL) then the bytes.

Each message is bounds-checked; a message that does not fit its declared length gets
``status != 0`` and is left to the per-message decoder.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from axlebox.ingest.ros2msg import PRIMITIVE_SIZES, MsgDefs, normalize_type

__all__ = ["CdrProgram", "compile_program", "decode_batch"]

# step kinds
_K_READ = 0
_K_SKIP = 1
_K_STRING = 2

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
_SIGNED = {1: 8, 3: 16, 5: 32, 7: 64}


@dataclass(frozen=True)
class CdrProgram:
    """Compiled layout of one message type; ``fields[j]`` is output column ``j``."""

    type_name: str
    fields: tuple[str, ...]
    kind: np.ndarray
    align: np.ndarray
    size: np.ndarray
    dtype: np.ndarray
    out: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.kind.shape[0])


def _steps(defs: MsgDefs, tname: str, prefix: str, depth: int) -> list[tuple[str, str, int]]:
    """Flatten to (path, primitive-or-'string', count) in wire order; raise on sequences."""
    if depth > 16:
        raise ValueError("message nesting deeper than 16")
    out: list[tuple[str, str, int]] = []
    for f in defs[tname]:
        if f.array == -1:
            raise ValueError(f"{prefix}{f.name} is a sequence")
        names = [f.name] if f.array is None else [f"{f.name}[{i}]" for i in range(f.array)]
        for n in names:
            if f.is_string:
                out.append((prefix + n, "string", 1))
            elif f.is_primitive:
                out.append((prefix + n, f.type, 1))
            else:
                out.extend(_steps(defs, f.type, prefix + n + ".", depth + 1))
    return out


def compile_program(defs: MsgDefs, root: str, wanted: Sequence[str]) -> CdrProgram | None:
    """Build the decoding program of ``root`` for the numeric fields ``wanted``.

    Returns None when the type is not fixed-layout or a wanted field is not a numeric leaf,
    i.e. when the per-message decoder must be used.
    """
    root = normalize_type(root)
    try:
        flat = _steps(defs, root, "", 0)
    except (ValueError, KeyError):
        return None
    col = {name: j for j, name in enumerate(wanted)}
    found: set[str] = set()
    kind: list[int] = []
    align: list[int] = []
    size: list[int] = []
    dtype: list[int] = []
    out: list[int] = []
    for path, ptype, _ in flat:
        if ptype == "string":
            kind.append(_K_STRING)
            align.append(4)
            size.append(4)
            dtype.append(-1)
            out.append(-1)
            continue
        s = PRIMITIVE_SIZES[ptype]
        if path in col:
            found.add(path)
            kind.append(_K_READ)
            align.append(s)
            size.append(s)
            dtype.append(_DTYPE_CODES[ptype])
            out.append(col[path])
        elif kind and kind[-1] == _K_SKIP and align[-1] == s:
            size[-1] += s  # same alignment, contiguous: no padding in between
        else:
            kind.append(_K_SKIP)
            align.append(s)
            size.append(s)
            dtype.append(-1)
            out.append(-1)
    if found != set(col):
        return None
    a = np.asarray
    return CdrProgram(
        root,
        tuple(wanted),
        a(kind, np.int64),
        a(align, np.int64),
        a(size, np.int64),
        a(dtype, np.int64),
        a(out, np.int64),
    )


@numba.njit(cache=True, nogil=True)
def _decode(buf, d_start, d_len, kind, align, size, dtype, out, n_out):  # type: ignore[no-untyped-def]
    n = d_start.shape[0]
    res = np.full((n, n_out), np.nan)
    status = np.zeros(n, np.int8)
    s8 = np.empty(8, np.uint8)
    s4 = np.empty(4, np.uint8)
    f8 = s8.view(np.float64)
    f4 = s4.view(np.float32)
    for i in range(n):
        base = d_start[i]
        length = d_len[i]
        if length < 4:
            status[i] = 1
            continue
        enc = buf[base + 1]
        if enc > 1 or buf[base] != 0:
            status[i] = 2
            continue
        le = enc == 1
        pos = 4
        ok = True
        for k in range(kind.shape[0]):
            a = align[k]
            pad = (pos - 4) % a
            if pad:
                pos += a - pad
            if pos + size[k] > length:
                ok = False
                break
            p = base + pos
            if kind[k] == 2:  # string: uint32 length incl. NUL, then bytes
                if le:
                    slen = (
                        np.int64(buf[p])
                        | (np.int64(buf[p + 1]) << 8)
                        | (np.int64(buf[p + 2]) << 16)
                        | (np.int64(buf[p + 3]) << 24)
                    )
                else:
                    slen = (
                        np.int64(buf[p + 3])
                        | (np.int64(buf[p + 2]) << 8)
                        | (np.int64(buf[p + 1]) << 16)
                        | (np.int64(buf[p]) << 24)
                    )
                pos += 4
                if slen > length - pos:
                    ok = False
                    break
                pos += slen
                continue
            if kind[k] == 0:
                d = dtype[k]
                s = size[k]
                if d == 9:
                    for b in range(8):
                        s8[b] = buf[p + b] if le else buf[p + 7 - b]
                    v = f8[0]
                elif d == 8:
                    for b in range(4):
                        s4[b] = buf[p + b] if le else buf[p + 3 - b]
                    v = np.float64(f4[0])
                else:
                    u = np.uint64(0)
                    for b in range(s):
                        byte = np.uint64(buf[p + b] if le else buf[p + s - 1 - b])
                        u |= byte << np.uint64(8 * b)
                    if d == 1 or d == 3 or d == 5 or d == 7:
                        bits = 8 * s
                        iv = np.int64(u)
                        if bits < 64 and (iv >> (bits - 1)) & 1:
                            iv -= np.int64(1) << bits
                        v = np.float64(iv)
                    else:
                        v = np.float64(u)
                res[i, out[k]] = v
            pos += size[k]
        if not ok:
            status[i] = 3
            for j in range(n_out):
                res[i, j] = np.nan
    return res, status


def decode_batch(
    program: CdrProgram, buf: np.ndarray, data_start: np.ndarray, data_length: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Decode the messages at ``buf[data_start[i]:][:data_length[i]]`` with ``program``.

    Returns
    -------
    values : ndarray, shape (n_messages, len(program.fields)), float64
        NaN rows where ``status != 0``.
    status : ndarray, shape (n_messages,), int8
        0 decoded; 1 shorter than the encapsulation header; 2 encapsulation kind not plain
        CDR; 3 the message ends before its fields do.
    """
    return _decode(
        buf,
        data_start,
        data_length,
        program.kind,
        program.align,
        program.size,
        program.dtype,
        program.out,
        len(program.fields),
    )
