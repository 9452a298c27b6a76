"""Discovery: files, directories, globs; identities from metadata or path (sanitised by
axlebox.paths.safe_name, tested in tests/test_paths.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from axlebox.batch import BatchError, discover, find_logs, ride_identity
from axlebox.paths import safe_name


def test_find_logs_dirs_globs_files(logs: Path) -> None:
    day = logs / "day"
    everything = find_logs([logs])
    assert len(everything) == 6 and everything == sorted(everything)
    assert all(p.is_absolute() for p in everything)
    assert find_logs([str(day / "*.mcap")]) == sorted(p.resolve() for p in day.glob("*.mcap"))
    assert len(find_logs([str(logs / "**" / "*.mcap")])) == 6
    one = next(iter(day.glob("*.mcap")))
    assert find_logs([one, logs]) == everything  # each file once


@pytest.mark.parametrize(
    ("inputs", "match"),
    [
        (["nowhere"], "nowhere: no such file or directory"),
        (
            ["nowhere/*.mcap"],
            r"no ride logs \(\.mcap, \.db3, \.bag files or rosbag2 bag directories\) found in "
            "nowhere/",
        ),
        ([], "no ride logs .* found in no inputs"),
    ],
)
def test_find_logs_errors(
    inputs: list[str], match: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(BatchError, match=match):
        find_logs(inputs)


def test_identity_from_metadata_and_path(logs: Path, tmp_path: Path) -> None:
    good = sorted((logs / "day").glob("fals-01-*.mcap"))[0]
    assert good.stem.endswith("-r000")
    assert ride_identity(good) == ("fals-01", "2026-01-01", good.stem)
    odd = tmp_path / "vehicle=wag on 7" / "2026-03-04" / "my ride.mcap"
    odd.parent.mkdir(parents=True)
    odd.write_bytes(b"not mcap")
    assert ride_identity(odd) == (
        safe_name("wag on 7", what="v"),
        "2026-03-04",
        safe_name("my ride", what="r"),
    )
    assert ride_identity(odd)[0].startswith("wag_on_7-")
    flat = tmp_path / "20260305" / "x.mcap"
    flat.parent.mkdir()
    flat.write_bytes(b"")
    assert ride_identity(flat) == ("unknown", "2026-03-05", "x")


def test_discover_uses_the_hash_cache(logs: Path) -> None:
    rides, bad = discover([logs])
    assert not bad and len(rides) == 6
    first = rides[0]
    later = first.mtime_ns + 3_000_000_000  # hashed 3 s after the last change
    cache = {str(first.path): (first.size, first.mtime_ns, "f" * 64, later)}
    again, _ = discover([logs], hash_cache=cache)
    assert again[0].sha256 == "f" * 64  # unchanged stat: not read again
    assert again[0].hashed_ns == later
    assert again[1].sha256 == rides[1].sha256
    verified, _ = discover([logs], hash_cache=cache, verify=True)
    assert verified[0].sha256 == first.sha256  # --verify: read again


@pytest.mark.parametrize("after_s", [1.0, 0.0, -60.0])
def test_a_hash_taken_within_a_clock_tick_of_the_last_change_is_not_trusted(
    logs: Path, after_s: float
) -> None:
    """Git's "racily clean": mtime unchanged, but the file may have changed in the same tick
    (or its mtime is in the future: it is younger than the hash, and than the manifest)."""
    (first, *_), _ = discover([logs])
    hashed = first.mtime_ns + int(after_s * 1e9)
    cache = {str(first.path): (first.size, first.mtime_ns, "f" * 64, hashed)}
    again, _ = discover([logs], hash_cache=cache)
    assert again[0].sha256 == first.sha256 and again[0].hashed_ns != hashed  # read again


def test_a_bag_directory_is_one_ride(tmp_path: Path) -> None:
    """A rosbag2 directory (split in 3, written by rosbags) is one ride wherever it is named."""
    import shutil

    from axlebox.ingest import read_ride, source_sha256
    from axlebox.sim import simulate_fleet
    from tests.ingest.bags import read_raw, write_ros1, write_split

    ride = next(iter(simulate_fleet(tmp_path / "sim", rides=1, duration_s=1.0)))
    raws, schemas = read_raw(ride)
    day = tmp_path / "logs" / "day"
    day.mkdir(parents=True)
    bag = write_split(day / "ride-7", raws, schemas, parts=3, storage="mcap").resolve()
    plain = day / "plain.mcap"
    shutil.copy(ride, plain)
    ros1 = write_ros1(tmp_path / "logs" / "old.bag", raws, schemas).resolve()
    assert find_logs([tmp_path / "logs"]) == sorted([bag, plain.resolve(), ros1])
    assert find_logs([bag]) == [bag]
    assert find_logs([str(bag / "*.mcap")]) == [bag]  # a glob of its splits: the bag, once
    assert find_logs([str(day / "**" / "*.mcap")]) == sorted([bag, plain.resolve()])
    rides, bad = discover([tmp_path / "logs"])
    assert not bad and len(rides) == 3
    found = next(r for r in rides if r.path == bag)
    assert found.sha256 == source_sha256(bag) == read_ride(bag).meta["source"]["sha256"]
    assert found.size == sum(f.stat().st_size for f in bag.iterdir())
    assert (found.vehicle, found.date, found.ride_id) == ("unknown", "unknown", "ride-7")
    # the hash cache holds for a bag as for a file; a changed split changes the hash
    again, _ = discover([bag], hash_cache={str(bag): (found.size, found.mtime_ns, "cached", 0)})
    assert again[0].sha256 == found.sha256  # racy (hashed_ns 0): hashed anew
    (bag / "ride-7_1.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert discover([bag])[0][0].sha256 != found.sha256
