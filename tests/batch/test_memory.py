"""The batch's memory plan: each ride's estimated peak, and rides waiting for room."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from axlebox.batch import RideTask
from axlebox.batch.memory import (
    BYTES_PER_FILE_BYTE,
    BYTES_PER_MESSAGE,
    WORKER_BASE,
    available_memory,
    cgroup_room,
    ride_memory,
)

GB = 10**9


def _messages(path: Path) -> int:
    """Messages in the file, counted one by one (not from its summary)."""
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def test_a_ride_s_estimate_counts_its_messages(fleet: dict[str, Path], tmp_path: Path) -> None:
    log = sorted(fleet["rides"].glob("*.mcap"))[0]
    n = _messages(log)
    assert ride_memory(log, log.stat().st_size) == WORKER_BASE + BYTES_PER_MESSAGE * n
    bag = tmp_path / "bag"  # a rosbag2-like directory of split MCAP files: their sum
    bag.mkdir()
    for i in range(2):
        shutil.copy(log, bag / f"bag_{i}.mcap")
    assert ride_memory(bag, 2 * log.stat().st_size) == WORKER_BASE + 2 * BYTES_PER_MESSAGE * n


def test_without_a_summary_the_estimate_is_the_file_s_size(
    fleet: dict[str, Path], tmp_path: Path
) -> None:
    log = sorted(fleet["rides"].glob("*.mcap"))[0]
    cut = tmp_path / "cut.mcap"  # truncated: no footer, no summary
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    size = cut.stat().st_size
    assert ride_memory(cut, size) == WORKER_BASE + int(BYTES_PER_FILE_BYTE * size)
    garbage = tmp_path / "noise.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 1000)
    assert ride_memory(garbage, 1008) == WORKER_BASE + int(BYTES_PER_FILE_BYTE * 1008)


def test_the_available_memory_is_a_share_of_the_kernel_s_figure() -> None:
    meminfo = Path("/proc/meminfo")
    if not meminfo.exists():
        pytest.skip("not Linux")
    avail = next(
        int(line.split()[1]) * 1024
        for line in meminfo.read_text().splitlines()
        if line.startswith("MemAvailable:")
    )
    got = available_memory()
    assert got is not None and 0 < got <= avail


def _tree(root: Path, files: dict[str, object]) -> Path:
    for rel, value in files.items():
        f = root / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(f"{value}\n")
    return root


def test_the_cgroup_s_room_is_its_tightest_limit_less_what_cannot_be_dropped(
    tmp_path: Path,
) -> None:
    # v2: 8 GB, 7.9 GB charged of which 7 GB is page cache the kernel drops first
    v2 = _tree(
        tmp_path / "v2",
        {"memory.max": 8 * GB, "memory.current": int(7.9 * GB), "memory.stat": "x"},
    )
    (v2 / "memory.stat").write_text(f"anon {GB}\ninactive_file {7 * GB}\nactive_file 1\n")
    assert cgroup_room("0::/\n", v2) == 8 * GB - int(0.9 * GB)
    # v2: the limit on a parent (a systemd slice, a pod), the ride's own group unlimited
    nested = _tree(
        tmp_path / "nested",
        {
            "batch.slice/memory.max": 4 * GB,
            "batch.slice/memory.current": GB,
            "batch.slice/run.service/memory.max": "max",
            "batch.slice/run.service/memory.current": GB,
        },
    )
    assert cgroup_room("0::/batch.slice/run.service\n", nested) == 3 * GB
    # v1 in a container without a cgroup namespace: the host's path, the container's root
    v1 = _tree(
        tmp_path / "v1",
        {"memory/memory.limit_in_bytes": 4 * GB, "memory/memory.usage_in_bytes": GB},
    )
    assert cgroup_room("4:memory:/docker/abc123\n0::/\n", v1) == 3 * GB
    # no limit: v2's "max", v1's huge number; unreadable or odd lines
    free = _tree(
        tmp_path / "free",
        {
            "memory.max": "max",
            "memory.current": GB,
            "memory/memory.limit_in_bytes": 9223372036854771712,
            "memory/memory.usage_in_bytes": GB,
        },
    )
    assert cgroup_room("4:memory:/\n0::/\n", free) is None
    assert cgroup_room("garbage\n7:cpu:/\n", free) is None
    assert cgroup_room("0::/\n", tmp_path / "nowhere") is None


def _overlaps(times: Path) -> list[set[str]]:
    """The sets of rides running together, at each start."""
    events = sorted(
        (float(t), kind, key)
        for kind, key, t in (line.split() for line in times.read_text().splitlines())
    )
    running: set[str] = set()
    together = []
    for _, kind, key in events:
        if kind == "start":
            running.add(key)
            together.append(set(running))
        else:
            running.discard(key)
    return together


def _tasks(tmp_path: Path, keys: str) -> list[RideTask]:
    return [
        RideTask(
            source=f"/nowhere/{k}.mcap",
            sha256="0" * 64,
            key=k,
            vehicle="v",
            date="d",
            ride_id=k,
            name=f"vehicle=v/date=d/{k}",
            out_dir=str(tmp_path),
            model_path="/nowhere/model.json",
            model_sha256="0" * 64,
        )
        for k in keys
    ]


def test_rides_wait_until_those_in_flight_leave_room(tmp_path: Path) -> None:
    """Three workers, a budget of 10: rides of 6 never run together, two of 3 may with one of
    4 or a 6, the 12 (larger than the budget) runs alone; every ride is done, none overtaken."""
    from axlebox.batch.run import _pool_results
    from tests.batch.helpers import hold_a_while

    needs = {"a": 6, "b": 6, "c": 3, "d": 3, "e": 12, "f": 4, "g": 3}
    tasks = _tasks(tmp_path, "abcdefg")
    got = list(_pool_results(tasks, 3, 0, hold_a_while, needs=list(needs.values()), budget=10))
    assert sorted(r.key for r in got) == sorted(needs)
    together = _overlaps(tmp_path / "times")
    assert together, "no ride ran"
    for group in together:
        assert len(group) <= 3
        assert group == {"e"} or sum(needs[k] for k in group) <= 10, group
    assert {"e"} in together
    assert any(len(g) > 1 for g in together)  # the budget did not serialise everything
    # c (3) would have fitted beside a (6) while b (6) waited for room: it must not overtake b
    assert not any({"a", "c"} <= g for g in together)


def test_without_a_budget_the_pool_takes_every_ride_at_once(tmp_path: Path) -> None:
    from axlebox.batch.run import _pool_results
    from tests.batch.helpers import hold_a_while

    tasks = _tasks(tmp_path, "abcd")
    assert len(list(_pool_results(tasks, 4, 0, hold_a_while))) == 4
    assert max(len(g) for g in _overlaps(tmp_path / "times")) == 4


def test_a_batch_under_a_tight_budget_gives_the_same_outputs(
    logs: Path, fleet: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A budget smaller than any ride: the pool gets each ride's estimate and the room, the
    report says each runs alone, and the datasets are the same bytes as without a budget."""
    from axlebox.batch import run, run_batch

    plans: list[tuple[object, object]] = []
    hand_back: list[set[bool]] = []
    pool = run._pool_results

    def spy(tasks, *args, **kw):  # type: ignore[no-untyped-def]
        plans.append((kw.get("needs"), kw.get("budget")))
        hand_back.append({t.hand_back for t in tasks})
        return pool(tasks, *args, **kw)

    monkeypatch.setattr(run, "_pool_results", spy)
    day = [str(logs / "day" / "*.mcap")]
    free = run_batch(day, fleet["model"], tmp_path / "free", workers=2, max_memory_gb=1e5)
    tight = run_batch(day, fleet["model"], tmp_path / "tight", workers=2, max_memory_gb=0.7)
    assert free.exit_code == tight.exit_code == 0 and len(tight.ok) == len(free.ok) > 1
    assert plans[0] == (None, None)  # the plan cannot bind: the pool is fed as before
    assert hand_back == [{False}, {True}]  # workers give memory back only under the plan
    needs, room = plans[1]
    assert room == int(0.7e9) - 2 * WORKER_BASE
    assert isinstance(needs, list) and len(needs) == len(tight.ok)
    assert all(n > room for n in needs)  # 0.3 GB + the messages each
    assert not any(n.startswith("memory:") for n in free.notes)
    note = next(n for n in tight.notes if n.startswith("memory:"))
    assert note.endswith(f"; {len(tight.ok)} larger than that run alone"), note
    assert tight.config["max_memory_gb"] == 0.7
    for r in free.ok:
        out = r.outputs[0]
        assert (tmp_path / "tight" / out).read_bytes() == (tmp_path / "free" / out).read_bytes()


def test_a_worker_hands_freed_memory_back(monkeypatch: pytest.MonkeyPatch) -> None:
    """What a ride freed goes back to the system (the allocator would keep it for the next
    ride: an idle worker after a 1 h ride held 577 MB resident, 296 MB after this)."""
    import ctypes

    import numpy as np

    from axlebox.batch import work

    if not Path("/proc/self/statm").exists() or not hasattr(ctypes.CDLL(None), "malloc_trim"):
        pytest.skip("no /proc or no malloc_trim (not glibc)")
    monkeypatch.setattr(work, "_BASELINE", [work._resident()])
    # 300 MB in 32 KB blocks (the heap's, not mmap's), then a block above them that keeps
    # the heap's top: free() alone returns none of it, as after a ride
    blocks = [np.ones(4096) for _ in range(9600)]
    pin = np.ones(4096)
    grown = work._resident()
    del blocks
    work._hand_back_memory()
    assert work._resident() < grown - 200 * 2**20
    assert abs(work._BASELINE[0] - work._resident()) < 16 * 2**20
    del pin
