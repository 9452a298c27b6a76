"""Bags written by the ``rosbags`` package (not by our own writers) from the messages of an MCAP
file: rosbag2 directories (sqlite3 or mcap storage, whole or split) and ROS 1 bags.

``rosbags`` writes one storage file per bag; a split bag is made as ``ros2 bag record`` makes
one: consecutive runs of messages, each written by rosbags' Writer, the files gathered in one
directory (``<bag>_0.<ext>``, ``<bag>_1.<ext>``, …) and the per-file ``metadata.yaml`` entries
combined into one (``relative_file_paths``, ``files``, the counts and the time range).
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

STORAGES = {"sqlite3": (StoragePlugin.SQLITE3, ".db3"), "mcap": (StoragePlugin.MCAP, ".mcap")}


@dataclass(frozen=True)
class Raw:
    """One message as stored: topic, type, log time (ns), serialized bytes (ROS 2 CDR)."""

    topic: str
    msgtype: str
    log_time: int
    data: bytes


def read_raw(path: Path) -> tuple[list[Raw], dict[str, str]]:
    """The messages of an MCAP file in file order (mcap's own reader), and the ``ros2msg``
    schema text of each type."""
    raws: list[Raw] = []
    schemas: dict[str, str] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert schema is not None
            schemas[schema.name] = schema.data.decode()
            raws.append(Raw(channel.topic, schema.name, message.log_time, bytes(message.data)))
    return raws, schemas


def typestore(schemas: dict[str, str], *, ros1: bool = False) -> Any:
    """rosbags' type store of ROS 2 Humble (or ROS 1 Noetic) with the types it lacks added from
    the root section of their schema text (our axlebox_msgs/msg/AxleStrain)."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    for name, text in schemas.items():
        if name not in store.fielddefs:
            store.register(get_types_from_msg(text.split("\n=")[0], name))
    return store


def write_rosbag2(
    bag: Path, raws: list[Raw], schemas: dict[str, str], *, storage: str = "sqlite3"
) -> Path:
    """One rosbag2 directory (one storage file) written by rosbags' Writer."""
    store = typestore(schemas)
    with Ros2Writer(bag, version=9, storage_plugin=STORAGES[storage][0]) as writer:
        conns: dict[str, Any] = {}
        for r in raws:
            if r.topic not in conns:
                conns[r.topic] = writer.add_connection(r.topic, r.msgtype, typestore=store)
            writer.write(conns[r.topic], r.log_time, r.data)
    return bag


def _yaml() -> YAML:
    y = YAML(typ="safe", pure=True)
    y.default_flow_style = False
    return y


def load_metadata(bag: Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a bag's ``metadata.yaml``."""
    info: dict[str, Any] = _yaml().load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    return info


def save_metadata(bag: Path, info: dict[str, Any]) -> None:
    """Write ``metadata.yaml`` of ``bag``."""
    with open(bag / "metadata.yaml", "w") as f:
        _yaml().dump({"rosbag2_bagfile_information": info}, f)


def write_split(
    bag: Path, raws: list[Raw], schemas: dict[str, str], *, parts: int = 3, storage: str = "sqlite3"
) -> Path:
    """A rosbag2 directory of ``parts`` split files (module docstring)."""
    cuts = [round(k * len(raws) / parts) for k in range(parts + 1)]
    ext = STORAGES[storage][1]
    infos = []
    with tempfile.TemporaryDirectory(dir=bag.parent) as tmp:
        for k in range(parts):
            part = Path(tmp) / f"{bag.name}_{k}"
            write_rosbag2(part, raws[cuts[k] : cuts[k + 1]], schemas, storage=storage)
            infos.append(load_metadata(part))
        bag.mkdir()
        for k in range(parts):
            name = f"{bag.name}_{k}{ext}"
            shutil.move(Path(tmp) / f"{bag.name}_{k}" / name, bag / name)
    topics: dict[str, dict[str, Any]] = {}
    for info in infos:
        for t in info["topics_with_message_count"]:
            name = t["topic_metadata"]["name"]
            if name in topics:
                topics[name]["message_count"] += t["message_count"]
            else:
                topics[name] = dict(t)
    start = min(i["starting_time"]["nanoseconds_since_epoch"] for i in infos)
    end = max(
        i["starting_time"]["nanoseconds_since_epoch"] + i["duration"]["nanoseconds"] for i in infos
    )
    merged = dict(infos[0])
    merged.update(
        relative_file_paths=[i["relative_file_paths"][0] for i in infos],
        files=[i["files"][0] for i in infos],
        message_count=sum(i["message_count"] for i in infos),
        topics_with_message_count=list(topics.values()),
        starting_time={"nanoseconds_since_epoch": start},
        duration={"nanoseconds": end - start},
    )
    save_metadata(bag, merged)
    return bag


def write_ros1(path: Path, raws: list[Raw], schemas: dict[str, str]) -> Path:
    """A ROS 1 bag written by rosbags' rosbag1 Writer: each message converted from ROS 2 CDR by
    rosbags (``cdr_to_ros1``; the ROS 1 header gains ``seq`` = 0)."""
    ros2 = typestore(schemas)
    ros1 = typestore(schemas, ros1=True)
    with Ros1Writer(path) as writer:
        conns: dict[str, Any] = {}
        for r in raws:
            if r.topic not in conns:
                conns[r.topic] = writer.add_connection(r.topic, r.msgtype, typestore=ros1)
            writer.write(conns[r.topic], r.log_time, bytes(ros2.cdr_to_ros1(r.data, r.msgtype)))
    return path
