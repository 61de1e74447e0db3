"""rosbag2 files through rosbags: writing raw CDR messages, reading them back. No rclpy.

Bags are rosbag2 version 9 (the format of Jazzy and Kilted), mcap by default or sqlite3,
with the message definitions of the Jazzy typestore (common_interfaces), so ``ros2 bag``
and any rosbags reader open them.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from rosbags.interfaces import Connection, MessageDefinitionFormat, Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
"""Storage plugins by their ``ros2 bag`` names."""


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which and why."""


@cache
def typestore() -> Typestore:
    """The message types a bag here may hold (ROS 2 Jazzy's common_interfaces)."""
    return get_typestore(Stores.ROS2_JAZZY)


def known_type(msgtype: str) -> bool:
    return msgtype in typestore().fielddefs


class BagWriter:
    """Writes serialized (CDR) messages to a new bag; ``close()`` writes the metadata.

    Not thread-safe: call it from one thread (the recorder's executor thread).
    """

    def __init__(self, path: str | Path, storage: str = "mcap") -> None:
        if storage not in STORAGES:
            raise BagError(f"storage {storage!r}; allowed: {', '.join(STORAGES)}")
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists; a bag is always written to a new directory")
        self._writer = Writer(self.path, version=Writer.VERSION_LATEST,
                              storage_plugin=STORAGES[storage])
        try:
            self._writer.open()
        except WriterError as exc:
            raise BagError(f"{self.path}: {exc}") from None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self._closed = False

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(self._connections)

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare a topic before writing to it (once per topic)."""
        if topic in self._connections:
            raise BagError(f"{topic}: already in the bag")
        if not known_type(msgtype):
            raise BagError(f"{topic}: type {msgtype} is not in the Jazzy typestore")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=list(qos))
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """One serialized message received at ``t_ns`` (ns since the epoch, or sim time)."""
        self._writer.write(self._connections[topic], t_ns, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Write the index and metadata.yaml; the bag is complete after this (idempotent)."""
        if not self._closed:
            self._closed = True
            self._writer.close()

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
        raise BagError(f"{p}: not a rosbag2 directory (no metadata.yaml); was the recording "
                       "stopped cleanly?")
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
