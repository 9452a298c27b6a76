"""Fuzzing over mutated files: only axlebox errors, no hang, bounded memory."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import tracemalloc
import warnings
from functools import cache
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from axlebox.errors import AxleboxError
from axlebox.ingest import read_ride

from .conftest import make_messages, write_ros1_imu, write_ros2

TOPICS = {
    "/frame/imu": ("imu", 150.0),
    "/vehicle/speed": ("twist", 10.0),
    "/ws1_left/strain": ("strain", 150.0),
}


@cache
def seeds() -> dict[str, bytes]:
    """Small valid files (a module-level cache, not a fixture: hypothesis prints arguments)."""
    d = Path(tempfile.mkdtemp(prefix="axlebox-fuzz-"))
    msgs = make_messages(0.15, seed=11, topics=TOPICS)
    out = {
        "none": write_ros2(d / "n.mcap", msgs, compression="none", chunk_size=2048).read_bytes(),
        "zstd": write_ros2(d / "z.mcap", msgs, compression="zstd", chunk_size=4096).read_bytes(),
        "lz4": write_ros2(d / "l.mcap", msgs, compression="lz4", chunk_size=4096).read_bytes(),
        "ros1": write_ros1_imu(
            d / "r1.mcap", [m for m in msgs if m.topic == "/frame/imu"]
        ).read_bytes(),
        "flat": write_ros2(
            d / "f.mcap", msgs, compression="none", chunked=False, indexed=False
        ).read_bytes(),
    }
    shutil.rmtree(d)
    return out


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10**9), st.integers(1, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10**9), st.just(0)),
    st.tuples(
        st.just("u64"),
        st.integers(0, 10**9),
        st.sampled_from([0, 1, 2**31, 2**40, 2**63 - 1, 2**64 - 1]),
    ),
    st.tuples(st.just("insert"), st.integers(0, 10**9), st.integers(0, 255)),
)


def mutate(data: bytes, ops: list[tuple[str, int, int]]) -> bytes:
    buf = bytearray(data)
    for op, at, value in ops:
        if not buf:
            break
        i = at % len(buf)
        if op == "flip":
            buf[i] ^= value
        elif op == "cut":
            del buf[i:]
        elif op == "u64":
            buf[i : i + 8] = value.to_bytes(8, "little")
        else:
            buf[i:i] = bytes([value])
    return bytes(buf)


#: FUZZ_EXAMPLES=5000 for a longer, random run; the default is a fixed 150-example run.
@settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", "150")),
    deadline=None,
    derandomize="FUZZ_EXAMPLES" not in os.environ,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    which=st.sampled_from(["none", "zstd", "lz4", "flat"]),
    ops=st.lists(mutation, min_size=1, max_size=4),
    mode=st.sampled_from(["default", "strict", "lenient"]),
)
def test_mutated_files_raise_only_axlebox_errors(
    tmp_path: Path, which: str, ops: list[tuple[str, int, int]], mode: str
) -> None:
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(mutate(seeds()[which], ops))
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            read_ride(path, strict=mode == "strict", lenient=mode == "lenient")
    except AxleboxError:
        pass
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 5.0
    assert peak < 64 * 2**20
