"""rosbag2 files through rosbags: writing raw CDR messages in splits, reading them back. No rclpy.

Bags are rosbag2 version 9 (the format of Jazzy and Kilted), mcap by default or sqlite3,
with the message definitions of the Jazzy typestore (common_interfaces), so ``ros2 bag``
and any rosbags reader open them.

Splits (rosbag2's ``--max-bag-duration`` / ``--max-bag-size``): a :class:`BagWriter` with
limits writes the bag as consecutive storage files ``<name>_0.mcap``, ``<name>_1.mcap``, ...
Each is written in ``<name>_<k>.open/`` and moved into the bag when complete (its index
written), and ``metadata.yaml`` is written again, atomically, after every split. So a
recorder killed with SIGKILL leaves a readable bag of its complete splits and, in
``*.open/``, the split it was writing; ``python -m uarm_ros.bag reindex`` (:mod:`.reindex`)
recovers what that one holds.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import Connection, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
"""Storage plugins by their ``ros2 bag`` names."""
SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}
"""The storage file's suffix of each plugin."""
OPEN_SUFFIX = ".open"
"""The directory a split is written in until it is complete."""
_NS = 1_000_000_000


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which and why."""


@cache
def typestore() -> Typestore:
    """The message types a bag here may hold (ROS 2 Jazzy's common_interfaces)."""
    return get_typestore(Stores.ROS2_JAZZY)


def known_type(msgtype: str) -> bool:
    return msgtype in typestore().fielddefs


@dataclass
class TopicRecord:
    """A topic of a bag: its type, the QoS offered by its publishers, its type hash."""

    msgtype: str
    qos: list[Qos] = field(default_factory=list)
    digest: str = ""


@dataclass
class FileRecord:
    """One storage file of a bag: its name, message times (ns) and counts per topic."""

    name: str
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return sum(self.counts.values())

    def add(self, topic: str, t_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = min(self.start_ns, t_ns)
        self.end_ns = max(self.end_ns, t_ns)


def write_metadata(path: Path, storage: str, topics: Mapping[str, TopicRecord],
                   files: Sequence[FileRecord]) -> None:
    """``metadata.yaml`` of a bag of ``files`` (in order), written atomically."""
    count = sum(f.count for f in files)
    start = min((f.start_ns for f in files if f.count), default=0)
    end = max((f.end_ns for f in files if f.count), default=0)
    totals: dict[str, int] = {}
    for f in files:
        for topic, c in f.counts.items():
            totals[topic] = totals.get(topic, 0) + c
    info = {
        "version": 9,
        "storage_identifier": storage,
        "relative_file_paths": [f.name for f in files],
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": t.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": dump_qos_v9(t.qos),
                                "type_description_hash": t.digest},
             "message_count": totals.get(name, 0)}
            for name, t in topics.items()],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f.name,
                   "starting_time": {"nanoseconds_since_epoch": f.start_ns if f.count else 0},
                   "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns) if f.count else 0},
                   "message_count": f.count} for f in files],
        "custom_data": None,
        "ros_distro": "rosbags",
    }
    tmp = path / "metadata.yaml.tmp"
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    os.replace(tmp, path / "metadata.yaml")


@dataclass
class _Split:
    record: FileRecord
    directory: Path
    writer: Writer
    connections: dict[str, Connection]
    bytes: int = 0


class BagWriter:
    """Writes serialized (CDR) messages to a new bag; ``close()`` completes it.

    ``max_duration_s`` / ``max_size_bytes`` (0: no limit): start a new split when the
    current one spans that long (receive times) or holds that many message bytes.
    Messages must then come in time order (a recorder's do). Not thread-safe: call it from
    one thread (the recorder's executor thread).
    """

    def __init__(self, path: str | Path, storage: str = "mcap", *, max_duration_s: float = 0.0,
                 max_size_bytes: int = 0) -> None:
        if storage not in STORAGES:
            raise BagError(f"storage {storage!r}; allowed: {', '.join(STORAGES)}")
        if not max_duration_s >= 0 or not max_size_bytes >= 0:
            raise BagError(f"split limits: max duration {max_duration_s} s, max size "
                           f"{max_size_bytes} bytes; each must be >= 0 (0: no limit)")
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists; a bag is always written to a new directory")
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create the bag ({exc.strerror})") from None
        self.storage = storage
        self._max_ns = round(max_duration_s * _NS)
        self._max_bytes = int(max_size_bytes)
        self._topics: dict[str, TopicRecord] = {}
        self.files: list[FileRecord] = []
        self.counts: dict[str, int] = {}
        self._closed = False
        self._split = self._open_split()

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(self._topics)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def _open_split(self) -> _Split:
        name = f"{self.path.name}_{len(self.files)}"
        directory = self.path / f"{name}{OPEN_SUFFIX}"
        writer = Writer(directory, version=Writer.VERSION_LATEST,
                        storage_plugin=STORAGES[self.storage])
        try:
            writer.open()
        except WriterError as exc:
            raise BagError(f"{directory}: {exc}") from None
        split = _Split(FileRecord(name + SUFFIXES[self.storage]), directory, writer, {})
        for topic, rec in self._topics.items():
            split.connections[topic] = self._connect(writer, topic, rec)
        return split

    @staticmethod
    def _connect(writer: Writer, topic: str, rec: TopicRecord) -> Connection:
        return writer.add_connection(topic, rec.msgtype, typestore=typestore(),
                                     offered_qos_profiles=list(rec.qos))

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it (once per topic)."""
        if topic in self._topics:
            raise BagError(f"{topic}: already in the bag")
        if not known_type(msgtype):
            raise BagError(f"{topic}: type {msgtype} is not in the Jazzy typestore")
        rec = self._topics[topic] = TopicRecord(msgtype, list(qos),
                                                typestore().hash_rihs01(msgtype))
        self._split.connections[topic] = self._connect(self._split.writer, topic, rec)
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """One serialized message received at ``t_ns`` (ns since the epoch, or sim time)."""
        if self._due(t_ns):
            self.split()
        sp = self._split
        sp.writer.write(sp.connections[topic], t_ns, data)
        sp.record.add(topic, t_ns)
        sp.bytes += len(data)
        self.counts[topic] += 1

    def _due(self, now_ns: int) -> bool:
        rec = self._split.record
        if not rec.counts:
            return False
        return bool((self._max_ns and now_ns - rec.start_ns >= self._max_ns)
                    or (self._max_bytes and self._split.bytes >= self._max_bytes))

    def split_if_due(self, now_ns: int) -> None:
        """Close the current split when its duration is up at ``now_ns`` (a recorder calls
        it from a timer, so that a quiet split does not stay open)."""
        if not self._closed and self._due(now_ns):
            self.split()

    def split(self) -> None:
        """Complete the current split and start the next one."""
        self._finish()
        self._split = self._open_split()

    def _finish(self) -> None:
        sp = self._split
        sp.writer.close()
        src = sp.directory / f"{sp.directory.name}{SUFFIXES[self.storage]}"
        os.replace(src, self.path / sp.record.name)
        shutil.rmtree(sp.directory)
        self.files.append(sp.record)
        write_metadata(self.path, self.storage, self._topics, self.files)

    def close(self) -> None:
        """Complete the last split (dropped when empty, unless it is the only one) and
        write metadata.yaml; the bag is complete after this (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._split.record.counts or not self.files:
            self._finish()
        else:
            self._split.writer.close()
            shutil.rmtree(self._split.directory)
            write_metadata(self.path, self.storage, self._topics, self.files)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    t_ns: int           # the bag's receive timestamp
    msg: Any            # the rosbags message object (dataclass; float arrays as numpy)


def open_reader(path: str | Path) -> Reader:
    p = Path(path)
    if not (p / "metadata.yaml").exists():
        hint = (f"; a recorder was killed while writing it: python -m uarm_ros.bag reindex {p}"
                if any(p.glob(f"*{OPEN_SUFFIX}")) else "; was the recording stopped cleanly?")
        raise BagError(f"{p}: not a rosbag2 directory (no metadata.yaml){hint}")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags raises several kinds for a broken bag
        raise BagError(f"{p}: cannot read the bag ({exc})") from None
    return reader


def _ensure_type(conn: Connection) -> bool:
    """Register a type the typestore lacks from the bag's own definition; False if impossible."""
    store = typestore()
    if conn.msgtype in store.fielddefs:
        return True
    fmt, text = conn.msgdef.format, conn.msgdef.data
    try:
        if fmt is MessageDefinitionFormat.MSG:
            store.register(get_types_from_msg(text, conn.msgtype))
        elif fmt is MessageDefinitionFormat.IDL:
            store.register(get_types_from_idl(text))
    except Exception:  # an unparsable definition: the topic is skipped, not the bag
        return False
    return conn.msgtype in store.fielddefs


def read_messages(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Every message of ``topics`` (all by default) in time order, deserialized; topics whose
    type cannot be known are skipped."""
    reader = open_reader(path)
    store = typestore()
    try:
        conns = [c for c in reader.connections if (topics is None or c.topic in topics)
                 and _ensure_type(c)]
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield BagMessage(conn.topic, conn.msgtype, t_ns,
                             store.deserialize_cdr(raw, conn.msgtype))
    finally:
        reader.close()
