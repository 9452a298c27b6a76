"""How much memory a ride takes on its worker, and how much this machine can give the batch.

A ride is held whole on its worker (ingest decodes every message before the grid is built), so
its peak grows with the log: measured on the batch's benchmark rides (``bench/RESULTS.md``), a
worker peaks at ~0.3 GB plus ~60 bytes per message (4.4 GB for an 8 h log of 69 M messages).
The local pool starts a ride only when its estimate and those of the rides in flight fit in
the budget (less the batch process's and the forkserver's own memory), so a night of
shift-long logs on many cores waits instead of being killed by the kernel; a ride larger than
the whole budget runs alone.

The count of messages is read from an MCAP file's summary (its Statistics record), or summed
over the MCAP files of a bag. Without one (a truncated file, a ``.db3`` or ROS 1 bag) the
estimate is ``BYTES_PER_FILE_BYTE`` per byte of the log: right for zstd-compressed CDR (52
bytes per message), an overestimate for an uncompressed log, an underestimate only for a log
that compresses to fewer bytes per message than that.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["WORKER_BASE", "available_memory", "cgroup_room", "ride_memory"]

#: A worker's resident memory between rides (296 MB measured after a 1 h ride and the
#: hand-back of :func:`axlebox.batch.work.process_ride`); also the forkserver's and the batch's
WORKER_BASE = 300 * 2**20
#: Peak bytes per message of the log (ingest's decoded samples: 59 B measured, 8 h log)
BYTES_PER_MESSAGE = 64
#: Peak bytes per byte of a log whose message count is unknown (8 h log: 4.4 GB / 3.6 GB)
BYTES_PER_FILE_BYTE = 1.25
#: Share of the memory available at the start that the batch takes by default
SHARE = 0.8


def _mcap_messages(path: Path) -> int | None:
    """Messages in an MCAP file's summary; None without a readable one (never raises)."""
    from mcap.reader import make_reader

    try:
        if not path.is_file():  # a FIFO or a device would block or never end
            return None
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None:
            return None
        return int(summary.statistics.message_count)
    except Exception:  # any damage: the estimate falls back to the size; ingest reports it
        return None


def ride_memory(path: str | os.PathLike[str], size: int) -> int:
    """Estimated peak bytes of one ride's worker (``size``: the log's bytes, as discovered;
    a bag directory is counted by the files it lists, as ingest reads them)."""
    from axlebox.ingest import source_files

    try:
        files = source_files(path)
    except Exception:  # a bag ingest will refuse: it fails fast, whatever its estimate
        files = []
    messages = [_mcap_messages(f) if f.suffix == ".mcap" else None for f in files]
    if files and all(m is not None for m in messages):
        body = BYTES_PER_MESSAGE * sum(m for m in messages if m is not None)
    else:
        body = int(BYTES_PER_FILE_BYTE * size)
    return WORKER_BASE + body


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def _stat(text: str | None, key: str) -> int:
    """Value of ``key`` in a ``memory.stat`` file (0 if absent)."""
    for line in (text or "").splitlines():
        name, _, value = line.partition(" ")
        if name == key and value.strip().isdigit():
            return int(value)
    return 0


def _room(where: Path, limit_file: str, used_file: str, cache_key: str) -> int | None:
    """Bytes left under the limit in ``where`` (None: no limit there); the page cache the
    kernel would drop first (``inactive_file``) is not counted as used."""
    limit, used = _read(where / limit_file), _read(where / used_file)
    if limit is None or used is None:
        return None
    limit, used = limit.strip(), used.strip()
    if not (limit.isdigit() and used.isdigit()) or int(limit) >= 2**60:  # "max", or v1's
        return None
    cache = _stat(_read(where / "memory.stat"), cache_key)
    return int(limit) - max(int(used) - cache, 0)


def cgroup_room(proc_cgroup: str | None = None, root: Path = Path("/sys/fs/cgroup")) -> int | None:
    """Bytes left under this process's cgroup memory limits: the tightest of its group and
    every group above it (cgroup v2; v1's memory controller, whose group path may be the
    host's, so the controller's root is read too). None without a limit."""
    text = _read(Path("/proc/self/cgroup")) if proc_cgroup is None else proc_cgroup
    rooms: list[int] = []
    for line in (text or "").splitlines():
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, group = parts
        if controllers == "":  # v2: the group and its ancestors up to the root
            where, base, files = root / group.strip("/"), root, ("memory.max", "memory.current")
            key = "inactive_file"
        elif "memory" in controllers.split(","):
            base = root / "memory"
            where, files = (
                base / group.strip("/"),
                ("memory.limit_in_bytes", "memory.usage_in_bytes"),
            )
            key = "total_inactive_file"
        else:
            continue
        levels = [where, *where.parents]
        for level in levels[: levels.index(base) + 1] if base in levels else [base]:
            room = _room(level, *files, key)
            if room is not None:
                rooms.append(room)
    return min(rooms) if rooms else None


def available_memory() -> int | None:
    """Bytes the batch takes by default: :data:`SHARE` of what the kernel says is available
    (``MemAvailable``, and the cgroup's room where a limit is set); None where neither can be
    read (not Linux)."""
    room: list[int] = []
    meminfo = _read(Path("/proc/meminfo")) or ""
    for line in meminfo.splitlines():
        if line.startswith("MemAvailable:") and line.split()[1].isdigit():
            room.append(int(line.split()[1]) * 1024)
    cgroup = cgroup_room()
    if cgroup is not None:
        room.append(cgroup)
    return int(SHARE * max(min(room), 0)) if room else None
