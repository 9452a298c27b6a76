"""rosbag2 bag directories (mcap and sqlite3 storage, split or not) and ROS 1 bags as one ride:
the same table as the MCAP file of the same messages; metadata.yaml checks; real rosbag2 bags.

The bags are written by the ``rosbags`` package (tests/ingest/bags.py) from the messages of a
simulator ride; the simulator's MCAP file, read by our MCAP path, is the reference.
"""

from __future__ import annotations

import re
import shutil
import sqlite3
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from axlebox.cli import cli
from axlebox.ingest import (
    BagError,
    BagMismatchError,
    EmptyFileError,
    IngestWarning,
    NoSignalsError,
    RideTable,
    SchemaError,
    TruncatedFileError,
    load_ride,
    read_ride,
    read_ride_table,
    source_sha256,
)
from axlebox.ingest.bag import decode_bag
from axlebox.ingest.policy import Policy

from .bags import (
    Raw,
    load_metadata,
    read_raw,
    save_metadata,
    write_ros1,
    write_rosbag2,
    write_split,
)
from .conftest import SHARED, requires_shared

sim = pytest.importorskip("axlebox.sim")


@pytest.fixture(scope="module")
def ride_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim")
    return next(iter(sim.simulate_fleet(out, rides=1, duration_s=2.0, encoding="ros2")))


@pytest.fixture(scope="module")
def raw(ride_mcap: Path) -> tuple[list[Raw], dict[str, str]]:
    return read_raw(ride_mcap)


@pytest.fixture(scope="module")
def reference(ride_mcap: Path) -> RideTable:
    return read_ride(ride_mcap)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory, raw: tuple[list[Raw], dict[str, str]]) -> Path:
    """One directory with every kind of bag of the ride's messages."""
    out = tmp_path_factory.mktemp("bags")
    raws, schemas = raw
    for storage in ("sqlite3", "mcap"):
        write_rosbag2(out / f"whole-{storage}", raws, schemas, storage=storage)
        write_split(out / f"split-{storage}", raws, schemas, parts=3, storage=storage)
    write_ros1(out / "ride.bag", raws, schemas)
    return out


def assert_same_table(a: RideTable, b: RideTable) -> None:
    """Same grid, distance, signals, validity, units and per-signal provenance."""
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.distance, b.distance)
    assert list(a.signals) == list(b.signals) and len(a.signals) > 20
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
        np.testing.assert_array_equal(a.valid[name], b.valid[name], err_msg=name)
    assert dict(a.units) == dict(b.units)
    assert a.meta["signals"] == b.meta["signals"]


def _copy(bags: Path, name: str, tmp_path: Path) -> Path:
    dst = tmp_path / name
    shutil.copytree(bags / name, dst)
    return dst


def _warned(path: Path, **options: Any) -> tuple[RideTable, list[str]]:
    """read_ride, and the IngestWarnings it gave (each recorded problem gives one)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IngestWarning)
        table = read_ride(path, **options)
    return table, [str(w.message) for w in caught if issubclass(w.category, IngestWarning)]


def _kinds(table: RideTable) -> list[str]:
    return [p["kind"] for p in table.report["problems"]]


# -- the same table from every kind of bag -----------------------------------------------------
@pytest.mark.parametrize(
    "name", ["whole-sqlite3", "whole-mcap", "split-sqlite3", "split-mcap", "ride.bag"]
)
def test_a_bag_gives_the_table_of_the_mcap_file(
    name: str, bags: Path, reference: RideTable
) -> None:
    table = read_ride(bags / name)
    assert_same_table(table, reference)
    assert table.meta["source"]["name"] == name
    assert table.meta["source"]["sha256"] == source_sha256(bags / name)
    assert not [k for k in _kinds(table) if k.endswith("Error")]


def test_a_single_storage_file_is_a_ride_of_its_own(bags: Path, reference: RideTable) -> None:
    whole = read_ride(bags / "whole-sqlite3" / "whole-sqlite3.db3")
    assert_same_table(whole, reference)
    assert "PartOfBag" not in _kinds(whole)
    part = bags / "split-sqlite3" / "split-sqlite3_1.db3"
    table = read_ride(part)
    note = next(p for p in table.report["problems"] if p["kind"] == "PartOfBag")
    assert note["message"] == (
        f"{part}: one of the 3 files of the bag {part.parent}; only this file is read (give the "
        "directory to read the whole bag)"
    )
    assert reference.time[0] < table.time[0] and table.time[-1] < reference.time[-1]


def test_a_split_bag_reports_its_files_in_metadata_order(bags: Path) -> None:
    table = read_ride(bags / "split-sqlite3")
    bag = table.report["bag"]
    names = [f["name"] for f in bag["files"]]
    assert names == ["split-sqlite3_0.db3", "split-sqlite3_1.db3", "split-sqlite3_2.db3"]
    info = load_metadata(bags / "split-sqlite3")
    assert [f["messages"] for f in bag["files"]] == [f["message_count"] for f in info["files"]]
    assert bag["storage"] == "sqlite3" and bag["metadata"] is True
    lasts = [f["last_time"] for f in bag["files"]]
    firsts = [f["first_time"] for f in bag["files"]]
    assert all(a <= b for a, b in zip(lasts, firsts[1:], strict=False))


def test_the_bag_digest_covers_every_file(bags: Path, tmp_path: Path) -> None:
    bag = _copy(bags, "split-mcap", tmp_path)
    before = source_sha256(bag)
    assert before == source_sha256(bags / "split-mcap")
    info = load_metadata(bag)
    info["custom_data"] = {"note": "edited"}
    save_metadata(bag, info)
    assert source_sha256(bag) != before


# -- metadata.yaml checks ----------------------------------------------------------------------
def test_a_count_shortfall_is_reported_and_strict_refuses(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "split-sqlite3", tmp_path)
    info = load_metadata(bag)
    imu = next(
        t
        for t in info["topics_with_message_count"]
        if t["topic_metadata"]["name"] == ("/axlebox_fl/imu")
    )
    said = imu["message_count"]
    imu["message_count"] = said + 5
    info["message_count"] += 5
    save_metadata(bag, info)
    table, warned = _warned(bag)
    assert any(re.search("message counts of 1 topic", w) for w in warned)
    assert_same_table(table, reference)  # the data is what the files hold
    problems = [p for p in table.report["problems"] if p["kind"] == "BagMismatchError"]
    assert [p["message"] for p in problems] == [
        f"{bag / 'metadata.yaml'}: message counts of 1 topic(s) differ from the files: "
        f"/axlebox_fl/imu {said} (says {said + 5})",
        f"{bag / 'metadata.yaml'}: message_count is {info['message_count']}, the files hold "
        f"{info['message_count'] - 5} (5 missing)",
    ]
    with pytest.raises(BagMismatchError, match=r"/axlebox_fl/imu \d+ \(says \d+\)"):
        read_ride(bag, strict=True)


def test_a_surplus_is_reported(bags: Path, tmp_path: Path) -> None:
    bag = _copy(bags, "whole-mcap", tmp_path)
    info = load_metadata(bag)
    info["files"][0]["message_count"] -= 2
    save_metadata(bag, info)
    table, warned = _warned(bag)
    assert any(re.search(r"whole-mcap\.mcap: \d+ messages, metadata\.yaml says", w) for w in warned)
    msg = next(p["message"] for p in table.report["problems"] if p["kind"] == "BagMismatchError")
    assert msg.endswith("(2 more than listed)")


def test_a_time_range_that_differs_is_reported(bags: Path, tmp_path: Path) -> None:
    bag = _copy(bags, "whole-sqlite3", tmp_path)
    info = load_metadata(bag)
    info["duration"]["nanoseconds"] += 1000
    save_metadata(bag, info)
    table, warned = _warned(bag)
    assert any(re.search(r"metadata\.yaml: messages from \d+ to \d+ ns", w) for w in warned)
    assert "BagMismatchError" in _kinds(table)


def test_a_truncated_split_file_is_salvaged_and_its_shortfall_reported(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "split-mcap", tmp_path)
    last = bag / "split-mcap_2.mcap"
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    table, warned = _warned(bag)
    assert warned
    kinds = _kinds(table)
    assert kinds.count("TruncatedFileError") == 1 and "BagMismatchError" in kinds
    shortfall = [
        p["message"]
        for p in table.report["problems"]
        if p["message"].startswith(f"{last}: ") and "metadata.yaml says" in p["message"]
    ]
    assert len(shortfall) == 1 and shortfall[0].endswith("missing)")
    # the scan found no whole message in the last split: it adds nothing
    assert [f["name"] for f in table.report["bag"]["files"]] == [
        "split-mcap_0.mcap",
        "split-mcap_1.mcap",
    ]
    assert len(table) < len(reference)  # the end of the ride is lost, the rest is the same
    n = len(table)
    np.testing.assert_array_equal(table.time, reference.time[:n])
    with pytest.raises(TruncatedFileError, match=r"split-mcap_2\.mcap: .*: cut off, no message"):
        read_ride(bag, strict=True)


def test_a_truncated_sqlite3_file_is_refused(bags: Path, tmp_path: Path) -> None:
    bag = _copy(bags, "split-sqlite3", tmp_path)
    part = bag / "split-sqlite3_1.db3"
    part.write_bytes(part.read_bytes()[:4096])
    with pytest.raises(BagError, match=r"split-sqlite3_1\.db3: cannot read it: "):
        read_ride(bag)


def test_a_cut_off_ros1_bag_is_refused_with_the_hint(bags: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.bag"
    data = (bags / "ride.bag").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(
        BagError,
        match=r"cut\.bag: cannot read it: .*; a bag cut off while recording: `rosbag "
        "reindex` rebuilds its index$",
    ):
        read_ride(cut)


def test_files_out_of_order_are_refused_and_lenient_puts_them_in_time_order(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "split-sqlite3", tmp_path)
    info = load_metadata(bag)
    info["relative_file_paths"] = [info["relative_file_paths"][k] for k in (1, 0, 2)]
    save_metadata(bag, info)
    with pytest.raises(
        BagError,
        match=r"split-sqlite3_0\.db3: topic '/[a-z0-9_/]+' goes back in "
        r"time: its first message here \(\d+ ns\) is older than its last in "
        r"split-sqlite3_1\.db3",
    ):
        read_ride(bag)
    table, warned = _warned(bag, lenient=True)
    assert any(re.search("goes back in time", w) for w in warned)
    assert_same_table(table, reference)


def test_a_listed_file_that_is_missing_is_refused(bags: Path, tmp_path: Path) -> None:
    bag = _copy(bags, "split-mcap", tmp_path)
    (bag / "split-mcap_1.mcap").unlink()
    with pytest.raises(
        BagError, match=r"split-mcap_1\.mcap: listed in metadata\.yaml, but the file is not there"
    ):
        read_ride(bag)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("rosbag2_bagfile_information: [1, 2", "not readable YAML"),
        ("other: 1\n", "no 'rosbag2_bagfile_information' mapping"),
        (
            "rosbag2_bagfile_information:\n  storage_identifier: hdf5\n",
            "storage_identifier 'hdf5' is not supported",
        ),
        (
            "rosbag2_bagfile_information:\n  storage_identifier: mcap\n",
            "relative_file_paths must list the storage files, got None",
        ),
    ],
)
def test_bad_metadata_is_refused(text: str, match: str, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=match):
        read_ride(bag)


# -- directories without metadata.yaml -----------------------------------------------------------
def test_split_files_without_metadata_are_one_ride_with_a_problem(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "split-mcap", tmp_path)
    (bag / "metadata.yaml").unlink()
    table, warned = _warned(bag)
    assert any(re.search("no metadata.yaml", w) for w in warned)
    assert_same_table(table, reference)
    assert table.report["problems"][0] == {
        "kind": "BagMismatchError",
        "message": f"{bag}: no metadata.yaml: read as one bag of 3 file(s) in split order "
        "(split-mcap_0.mcap, split-mcap_1.mcap, split-mcap_2.mcap); message counts and times "
        "cannot be checked (`ros2 bag reindex` rebuilds it)",
    }
    with pytest.raises(BagMismatchError, match=r"no metadata\.yaml"):
        read_ride(bag, strict=True)


def test_unrelated_mcap_files_in_a_directory_are_not_joined(
    bags: Path, tmp_path: Path, ride_mcap: Path
) -> None:
    d = tmp_path / "logs"
    d.mkdir()
    shutil.copy(ride_mcap, d / "monday.mcap")
    shutil.copy(bags / "whole-mcap" / "whole-mcap.mcap", d / "tuesday.mcap")
    with pytest.raises(
        BagError, match=r"2 \.mcap files and no metadata\.yaml, and they are not the "
    ):
        read_ride(d)
    (d / "monday.mcap").unlink()
    (d / "tuesday.mcap").unlink()
    with pytest.raises(BagError, match="neither a rosbag2 bag"):
        read_ride(d)


@requires_shared
def test_real_split_bag_without_metadata(tmp_path: Path) -> None:
    bag = SHARED / "mcap-rosbag2" / "multiple_files_no_metadata"
    policy = Policy(bag, strict=False, lenient=False)
    with pytest.warns(IngestWarning, match="no metadata.yaml"):
        decoded = decode_bag(bag, policy=policy)
    assert dict(decoded.topic_counts) == {"/chatter": 1324 + 1324 + 529}  # README.txt
    assert [f["messages"] for f in decoded.bag["files"]] == [1324, 1324, 529]
    with (
        pytest.warns(IngestWarning),
        pytest.raises(
            NoSignalsError,
            match=r"multiple_files_no_metadata: no topic matched a signal rule; unmapped: /chatter "
            r"\(std_msgs/msg/String\); 1 problem\(s\), the first: BagMismatchError",
        ),
    ):
        read_ride(bag)


@requires_shared
@pytest.mark.parametrize(
    ("name", "counts"),
    [
        ("cdr_test", {"/test_topic": 3, "/array_topic": 4}),
        ("talker", {"/topic": 10, "/rosout": 10}),
        ("test_bag_for_seek", {"topic1": 5}),
    ],
)
def test_real_rosbag2_bags_agree_with_their_metadata(name: str, counts: dict[str, int]) -> None:
    """Written by rosbag2 itself: counts and time ranges check out, nothing is reported."""
    bag = SHARED / "mcap-rosbag2" / name
    policy = Policy(bag, strict=True, lenient=False)
    decoded = decode_bag(bag, policy=policy)  # strict: any disagreement would raise
    assert dict(decoded.topic_counts) == counts
    assert not [p for p in policy.problems if p.kind.startswith("Bag")]


@requires_shared
def test_real_bag_of_strings_and_logs_is_refused_naming_its_topics(tmp_path: Path) -> None:
    bag = SHARED / "mcap-rosbag2" / "talker"
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["ingest", str(bag), "--out", str(out)])
    assert res.exit_code == 1
    assert res.stderr == (
        f"axlebox: error: {bag}: no topic matched a signal rule; unmapped: /rosout "
        "(rcl_interfaces/msg/Log), /topic (std_msgs/msg/String)\n"
    )
    assert not out.exists()


@requires_shared
def test_real_rosbags_written_bag_directory_reads_its_imu() -> None:
    table = read_ride(SHARED / "mcap-rosbags-rs")
    # values from the directory's README.txt (decoded there independently)
    acc = [table.signals[f"test.sensor_msgs.acc.{a}"] for a in "xyz"]
    valid = table.valid["test.sensor_msgs.acc.x"]
    assert valid.any()
    np.testing.assert_allclose([a[valid][0] for a in acc], [0.1, 0.2, 9.8])
    assert table.report["bag"]["files"][0]["messages"] == 188


# -- sqlite3 without message definitions (rosbag2 before Iron) -----------------------------------
def _strip_definitions(bag: Path) -> None:
    """Make a bag look like one of ROS 2 Humble: no message_definitions table."""
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE message_definitions")
        con.execute("UPDATE schema SET schema_version = 3")


def test_old_sqlite3_bags_use_the_standard_definitions(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "whole-sqlite3", tmp_path)
    _strip_definitions(bag)
    # axlebox_msgs/msg/AxleStrain is no standard type: refused by default ...
    with pytest.raises(
        SchemaError,
        match=r"topic '/ws1_left/strain' \(axlebox_msgs/msg/AxleStrain"
        r"\): the file has no message definition for it",
    ):
        read_ride(bag)
    # ... read past in lenient mode: every other signal as from the MCAP file
    table, warned = _warned(bag, lenient=True)
    assert any(re.search("no message definition", w) for w in warned)
    strain = {n for n in reference.signals if ".strain." in n}
    assert strain and set(table.signals) == set(reference.signals) - strain
    for name in table.signals:
        np.testing.assert_array_equal(table.signals[name], reference.signals[name], err_msg=name)
    note = next(p for p in table.report["problems"] if p["kind"] == "AssumedDefinitions")
    assert (
        "Ros2 Humble were used for " in note["message"]
        and "sensor_msgs/msg/Imu" in (note["message"])
    )


def test_an_empty_bag_is_refused(tmp_path: Path, raw: tuple[list[Raw], dict[str, str]]) -> None:
    bag = write_rosbag2(tmp_path / "empty", [], raw[1], storage="sqlite3")
    with pytest.raises(EmptyFileError, match="no messages"):
        read_ride(bag)


# -- where a ride path is taken ----------------------------------------------------------------
def test_load_ride_and_viz_take_a_bag_directory(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    assert_same_table(load_ride(bags / "split-sqlite3"), reference)
    res = CliRunner().invoke(cli, ["viz", str(bags / "split-mcap"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "split-mcap.rrd").stat().st_size > 0


def test_cli_ingest_of_a_bag_directory_names_its_problems(
    bags: Path, tmp_path: Path, reference: RideTable
) -> None:
    bag = _copy(bags, "split-sqlite3", tmp_path)
    info = load_metadata(bag)
    info["message_count"] += 1
    save_metadata(bag, info)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["ingest", str(bag), str(bags / "ride.bag"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    table = read_ride_table(out / "split-sqlite3.parquet")
    assert_same_table(table, reference)
    assert_same_table(read_ride_table(out / "ride.parquet"), reference)
    lines = res.stdout.splitlines()
    first = f"{bag} -> {out / 'split-sqlite3.parquet'}: {len(reference)} rows, "
    assert lines[0].startswith(first) and "1 problems" in lines[0]
    assert lines[1] == (
        f"  problem: BagMismatchError: {bag / 'metadata.yaml'}: message_count is "
        f"{info['message_count']}, the files hold {info['message_count'] - 1} (1 missing)"
    )


def test_cli_ingest_that_maps_nothing_exits_1_with_the_reason(tmp_path: Path) -> None:
    """A bag of String and diagnostics topics (issue 15, item 4): refused, nothing written."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    t = store.types
    bag = tmp_path / "chatter"
    with Writer(bag, version=9) as w:
        a = w.add_connection("/a", "std_msgs/msg/String", typestore=store)
        diag = w.add_connection(
            "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", typestore=store
        )
        for k in range(20):
            stamp = t["builtin_interfaces/msg/Time"](sec=100 + k, nanosec=0)
            head = t["std_msgs/msg/Header"](stamp=stamp, frame_id="")
            array = t["diagnostic_msgs/msg/DiagnosticArray"](header=head, status=[])
            text = t["std_msgs/msg/String"](data=f"hello {k}")
            w.write(a, (100 + k) * 10**9, store.serialize_cdr(text, "std_msgs/msg/String"))
            w.write(diag, (100 + k) * 10**9 + 1, store.serialize_cdr(array, array.__msgtype__))
    out = tmp_path / "out"
    for extra in ([], ["--json"]):
        res = CliRunner().invoke(cli, ["ingest", str(bag), "--out", str(out), *extra])
        assert res.exit_code == 1
        assert res.stderr == (
            f"axlebox: error: {bag}: no topic matched a signal rule; unmapped: "
            "/a (std_msgs/msg/String), /diagnostics (diagnostic_msgs/msg/DiagnosticArray)\n"
        )
        assert res.stdout == "" and not out.exists()
