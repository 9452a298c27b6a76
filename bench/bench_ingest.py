"""Ingest benchmark: fast path vs per-message path vs a plain mcap-ros2-support loop.

Usage::

    .venv/bin/python -m bench.bench_ingest [--messages 1000000] [--slow-messages 100000] [--full]

Writes ``bench/out/imu_<n>.mcap`` (4 axle-box Imu topics at 150 Hz, zstd chunks of 1 MiB, frame_id
lengths 2..22 varying per message) once, then times, each in a fresh process after a warm-up:

- ``fast``: :func:`axlebox.ingest.read_ride` end to end (file → aligned 150 Hz arrays, SHA-256,
  report), vectorised CDR decoding, chunk CRCs checked; ``fast-no-crc`` the same without;
- ``per-message``: the same with ``fast=False`` (mcap-ros2-support decoder per message);
- ``mcap-ros2``: ``mcap.reader`` + ``mcap_ros2.decoder.DecoderFactory``, reading
  linear_acceleration per message into lists (no alignment): the baseline of the issue.

The two slow paths run on the first ``--slow-messages`` messages (a file written by the same
generator) unless ``--full``; the fast path runs on both files, so the ratios compare like with
like. Fast rows run ``--repeat`` times, slow rows up to 3 (best and median shown). Peak memory
is the child's peak RSS (VmHWM, reset after the warm-up) minus its RSS then.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "out"
TOPICS = ("/axlebox_fl/imu", "/axlebox_fr/imu", "/axlebox_rl/imu", "/axlebox_rr/imu")
FRAME_IDS = ("fl", "imu_front_right", "rear_left_axlebox_imu", "rr_imu_1")
IMU_DEF = (
    "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n"
    + "=" * 80
    + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + "=" * 80
    + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    + "=" * 80
    + "\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    + "=" * 80
    + "\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
)
T0 = 1_750_000_000_000_000_000
#: float64 fields of sensor_msgs/Imu: orientation 4 + 9, angular velocity 3 + 9, accel 3 + 9
N_FLOATS = 37


def _payloads(stamps: np.ndarray, frame_id: str, values: np.ndarray) -> list[bytes]:
    """Little-endian CDR Imu payloads, built with numpy."""
    name = frame_id.encode() + b"\0"
    head = 12 + len(name)
    pad = -head % 8
    n = stamps.shape[0]
    size = 4 + head + pad + 8 * N_FLOATS
    buf = np.zeros((n, size), np.uint8)
    buf[:, 1] = 1
    buf[:, 4:8] = (stamps // 1_000_000_000).astype("<i4")[:, None].view(np.uint8)
    buf[:, 8:12] = (stamps % 1_000_000_000).astype("<u4")[:, None].view(np.uint8)
    buf[:, 12:16] = np.frombuffer(np.uint32(len(name)).astype("<u4").tobytes(), np.uint8)
    buf[:, 16 : 16 + len(name)] = np.frombuffer(name, np.uint8)
    start = 4 + head + pad
    buf[:, start:] = np.ascontiguousarray(values, "<f8").view(np.uint8).reshape(n, 8 * N_FLOATS)
    flat = buf.tobytes()
    return [flat[i * size : (i + 1) * size] for i in range(n)]


def make_file(n: int, topics: int = len(TOPICS), out: Path = OUT) -> Path:
    """``n`` Imu messages over the first ``topics`` of :data:`TOPICS` (written once to ``out``,
    then reused)."""
    from mcap.writer import CompressionType, Writer

    path = out / (f"imu37_{n}.mcap" if topics == len(TOPICS) else f"imu{topics}_{n}.mcap")
    if path.exists():
        return path
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    per = n // topics
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as f:
        w = Writer(f, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        w.start("ros2", "axlebox-bench")
        sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", IMU_DEF.encode())
        cids = [w.register_channel(t, "cdr", sid) for t in TOPICS[:topics]]
        block = 15_000
        for b0 in range(0, per, block):
            k = np.arange(b0, min(per, b0 + block))
            batches = []
            for j in range(topics):
                stamps = T0 + np.rint(k * (1e9 / 150) + rng.normal(0, 2e5, k.size)).astype(np.int64)
                vals = np.zeros((k.size, N_FLOATS))
                vals[:, 3] = 1.0
                vals[:, 4] = vals[:, 16] = -1.0  # no orientation, no gyro (axle boxes)
                vals[:, 25:28] = rng.normal(0, 1, (k.size, 3)) + np.array([0.0, 0.0, 9.81])
                vals[:, [28, 32, 36]] = 1e-4
                batches.append((cids[j], stamps, _payloads(stamps, FRAME_IDS[j], vals)))
            for i in range(k.size):
                for cid, stamps, pl in batches:
                    t = int(stamps[i]) + 1_000_000
                    w.add_message(cid, t, pl[i], t)
        w.finish()
    os.replace(tmp, path)
    return path


def _status_mb(key: str) -> float:
    """``VmRSS`` / ``VmHWM`` of this process in MiB (Linux)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _reset_peak() -> None:
    """Reset VmHWM to the current RSS (Linux >= 4.0), so the peak is the measurement's own."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def _child(mode: str, path: Path) -> dict[str, float]:
    """Run one measurement in this process (called in a fresh child)."""
    from axlebox.ingest import read_ride

    warm = make_file(4000)
    read_ride(warm)  # compile / load the numba cache, import everything
    if mode == "mcap-ros2":
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        with open(warm, "rb") as f:
            for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                pass
    gc.collect()
    _reset_peak()
    base = _status_mb("VmRSS")
    cpu = time.process_time()
    t = time.perf_counter()
    if mode == "fast":
        ride = read_ride(path)
        n = sum(c["samples"] for c in ride.report["channels"].values())
    elif mode == "fast-no-crc":
        ride = read_ride(path, verify_crc=False)
        n = sum(c["samples"] for c in ride.report["channels"].values())
    elif mode == "per-message":
        ride = read_ride(path, fast=False)
        n = sum(c["samples"] for c in ride.report["channels"].values())
    else:
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        acc: dict[str, list[tuple[int, float, float, float]]] = {}
        n = 0
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _s, ch, msg, dec in reader.iter_decoded_messages():
                a = dec.linear_acceleration
                acc.setdefault(ch.topic, []).append((msg.log_time, a.x, a.y, a.z))
                n += 1
    dt = time.perf_counter() - t
    cpu = time.process_time() - cpu
    peak = _status_mb("VmHWM")
    return {
        "messages": n,
        "seconds": dt,
        "cpu_s": cpu,
        "msgs_per_s": n / dt,
        "peak_mb": peak - base,
    }


def _run(mode: str, path: Path) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-m", "bench.bench_ingest", "--child", mode, str(path)],
        check=True,
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parent.parent,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--slow-messages", type=int, default=100_000)
    ap.add_argument("--full", action="store_true", help="slow paths on the big file too")
    ap.add_argument("--repeat", type=int, default=3, help="runs per fast row (best reported)")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(_child(args.child[0], Path(args.child[1]))))
        return
    big = make_file(args.messages)
    small = big if args.full else make_file(args.slow_messages)
    with open("/proc/cpuinfo") as f:
        cpu = next(
            (ln.split(":", 1)[1].strip() for ln in f if "model name" in ln), platform.processor()
        )
    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}  {platform.platform()}")
    print(f"# cpu: {cpu}, {os.cpu_count()} logical cores (one used)")
    print(
        f"# big file {big.name}: {big.stat().st_size / 2**20:.1f} MiB; "
        f"small file {small.name}: {small.stat().st_size / 2**20:.1f} MiB"
    )
    print(f"# load average before: {os.getloadavg()[0]:.2f}")
    rows = [
        ("fast", big),
        ("fast-no-crc", big),
        ("fast", small),
        ("per-message", small),
        ("mcap-ros2", small),
    ]
    results = []
    for mode, path in rows:
        repeat = args.repeat if mode.startswith("fast") else min(args.repeat, 3)
        runs = [_run(mode, path) for _ in range(repeat)]
        best = min(runs, key=lambda r: r["seconds"])
        best["median_s"] = float(np.median([r["seconds"] for r in runs]))
        results.append((mode, path, best))
    ref_run = next(r for m, p, r in results if m == "mcap-ros2")
    ref, ref_cpu = ref_run["msgs_per_s"], ref_run["messages"] / ref_run["cpu_s"]
    print(
        "| path | file | messages | best wall s | median wall s | CPU s (best run) "
        "| msg/s (best wall) | msg/s (CPU) | × mcap-ros2 (wall) | × mcap-ros2 (CPU) "
        "| peak MiB |\n|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|"
    )
    for mode, path, r in results:
        cpu_rate = r["messages"] / r["cpu_s"]
        print(
            f"| {mode} | {path.name} | {int(r['messages'])} | {r['seconds']:.3f} "
            f"| {r['median_s']:.3f} | {r['cpu_s']:.3f} | {r['msgs_per_s']:,.0f} "
            f"| {cpu_rate:,.0f} | {r['msgs_per_s'] / ref:.1f} | {cpu_rate / ref_cpu:.1f} "
            f"| {r['peak_mb']:.1f} |"
        )
    print(f"# load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
