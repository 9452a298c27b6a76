"""How much memory a ride takes on its worker, and how much this machine can give the batch.

A ride is held whole on its worker (ingest decodes every message before the grid is built), so
its peak grows with the log: measured on the batch's benchmark rides (``bench/RESULTS.md``), a
worker peaks at ~0.2 GB plus ~60 bytes per message (4.4 GB for an 8 h log of 69 M messages).
The local pool starts a ride only when the estimates of the rides in flight and its own fit in
the budget (less the pool's own memory), so a night of shift-long logs on many cores waits
instead of being killed by the kernel; a ride larger than the whole budget runs alone.

The count of messages is read from an MCAP file's summary (its Statistics record), or summed
over the MCAP files of a bag directory. Without one (a truncated file, a ``.db3`` or ROS 1
bag) the estimate is ``BYTES_PER_FILE_BYTE`` per byte of the log, what zstd-compressed CDR
gives: an uncompressed log is overestimated, never under.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["WORKER_BASE", "available_memory", "ride_memory"]

#: A worker's resident memory before its ride (interpreter, libraries, the forkserver's pages)
WORKER_BASE = 200 * 2**20
#: Peak bytes per message of the log (ingest's decoded samples: 59 B measured, 8 h log)
BYTES_PER_MESSAGE = 64
#: Peak bytes per byte of a log whose message count is unknown (8 h log: 4.4 GB / 3.6 GB)
BYTES_PER_FILE_BYTE = 1.25
#: Share of the memory available at the start that the rides in flight may take
SHARE = 0.8


def _mcap_messages(path: Path) -> int | None:
    """Messages in an MCAP file's summary; None without a readable one."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # any damage: the estimate falls back to the size; ingest reports it
        return None
    if summary is None or summary.statistics is None:
        return None
    count = int(summary.statistics.message_count)
    return count if count >= 0 else None


def ride_memory(path: str | os.PathLike[str], size: int) -> int:
    """Estimated peak bytes of one ride's worker (``size``: the log's bytes, as discovered)."""
    p = Path(path)
    files = sorted(p.glob("*.mcap")) if p.is_dir() else [p]
    messages = [_mcap_messages(f) if f.suffix == ".mcap" else None for f in files]
    if files and all(m is not None for m in messages):
        body = BYTES_PER_MESSAGE * sum(m for m in messages if m is not None)
    else:
        body = int(BYTES_PER_FILE_BYTE * size)
    return WORKER_BASE + body


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup memory limit (v2, or v1's memory controller);
    None without a limit."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    root = Path("/sys/fs/cgroup")
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, group = parts
        if controllers == "":  # v2
            where, files = root / group.lstrip("/"), ("memory.max", "memory.current")
        elif "memory" in controllers.split(","):  # v1
            where = root / "memory" / group.lstrip("/")
            files = ("memory.limit_in_bytes", "memory.usage_in_bytes")
        else:
            continue
        try:
            limit = (where / files[0]).read_text().strip()
            used = int((where / files[1]).read_text())
        except (OSError, ValueError):
            continue
        if limit != "max" and int(limit) < 2**60:  # v1 writes a huge number for no limit
            return int(limit) - used
    return None


def available_memory() -> int | None:
    """Bytes the batch's rides may take together: :data:`SHARE` of what the kernel says is
    available (``MemAvailable``, and the cgroup's limit where one is set); None where neither
    can be read (not Linux)."""
    room: list[int] = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                room.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError):
        pass
    cgroup = _cgroup_room()
    if cgroup is not None:
        room.append(cgroup)
    return int(SHARE * min(room)) if room else None
