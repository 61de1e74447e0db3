"""``bag reindex``: rebuild a bag a killed recorder left (the ``ros2 bag reindex`` role).

``python -m uarm_ros.bag reindex DIR`` looks at every storage file of the bag directory,
complete splits and the ``*.open/`` split a recorder was writing when it died:

- a complete file (its index written) is taken as it is, its topics and counts read from it;
- an incomplete mcap file (no summary, cut anywhere) is salvaged: every complete record is
  read in order -- the chunks rosbags flushed (1 MiB of messages each) and what lies outside
  them -- and written again as a complete split; the chunk it was filling is lost;
- an incomplete sqlite3 file has committed nothing (rosbags commits when a split closes):
  it is dropped, and said so.

Then ``metadata.yaml`` is written again for the files in split order. Reindexing a complete
bag changes nothing but metadata.yaml (rebuilt from the files). No rclpy.
"""

from __future__ import annotations

import re
import shutil
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, NamedTuple

from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.metadata import parse_qos

from uarm_ros.recording.bagfile import (
    OPEN_SUFFIX,
    STORAGES,
    SUFFIXES,
    BagError,
    FileRecord,
    TopicRecord,
    known_type,
    typestore,
    write_metadata,
)

_MAGIC = b"\x89MCAP0\r\n"
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x03, 0x04, 0x05, 0x06
_MAX_RECORD = 1 << 31
"""A record length beyond this is garbage (rosbags' chunks are ~1 MiB)."""
_INDEX = re.compile(r"_(\d+)$")


@dataclass(frozen=True)
class ReindexResult:
    """What reindex did: the bag's files in order, messages per file, and one line per
    file it salvaged or dropped."""

    path: Path
    storage: str
    files: tuple[FileRecord, ...]
    notes: tuple[str, ...]

    @property
    def messages(self) -> int:
        return sum(f.count for f in self.files)


class _Salvaged(NamedTuple):
    topic: str
    msgtype: str
    qos_text: str
    t_ns: int
    data: bytes


# ---------------------------------------------------------------- reading a cut mcap file
def _read_exact(bio: BinaryIO, n: int) -> bytes | None:
    data = bio.read(n)
    return data if len(data) == n else None


class _Fields:
    """Little-endian fields of one record's body."""

    def __init__(self, body: bytes) -> None:
        self.body, self.i = body, 0

    def take(self, fmt: str) -> int:
        (v,) = struct.unpack_from(fmt, self.body, self.i)
        self.i += struct.calcsize(fmt)
        return int(v)

    def bytes(self, size_fmt: str = "<I") -> bytes:
        n = self.take(size_fmt)
        out = self.body[self.i:self.i + n]
        if len(out) != n:
            raise struct.error("short field")
        self.i += n
        return out

    def string(self) -> str:
        return self.bytes().decode("utf-8")


def _decompress(data: bytes, compression: str) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        from backports import zstd

        return zstd.decompress(data)
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise ValueError(f"chunk compression {compression!r}")


def _records(bio: BinaryIO) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of every complete record from the current position; stops at the
    first one cut short."""
    while True:
        head = _read_exact(bio, 9)
        if head is None:
            return
        op, length = head[0], struct.unpack_from("<Q", head, 1)[0]
        if length > _MAX_RECORD:
            return
        body = _read_exact(bio, length)
        if body is None:
            return
        yield op, body


def salvage_mcap(path: Path) -> Iterator[_Salvaged]:
    """Every message of the complete records of an mcap file, in file order (a file cut by
    a SIGKILL has no summary; rosbags' reader refuses it)."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str, str]] = {}     # id -> topic, msgtype, qos yaml

    def inner(op: int, body: bytes) -> Iterator[_Salvaged]:
        f = _Fields(body)
        if op == _SCHEMA:
            sid = f.take("<H")
            schemas[sid] = f.string()
        elif op == _CHANNEL:
            cid, sid = f.take("<H"), f.take("<H")
            topic = f.string()
            f.string()                                   # message encoding (cdr)
            meta = _Fields(f.bytes())
            qos = ""
            while meta.i < len(meta.body):
                key, value = meta.string(), meta.string()
                if key == "offered_qos_profiles":
                    qos = value
            channels[cid] = (topic, schemas.get(sid, ""), qos)
        elif op == _MESSAGE:
            cid = f.take("<H")
            f.take("<I")                                 # sequence
            t_ns = f.take("<Q")
            f.take("<Q")                                 # publish time
            if cid in channels:
                topic, msgtype, qos = channels[cid]
                yield _Salvaged(topic, msgtype, qos, t_ns, body[f.i:])

    with path.open("rb") as bio:
        if bio.read(8) != _MAGIC:
            return
        for op, body in _records(bio):
            try:
                if op == _CHUNK:
                    f = _Fields(body)
                    f.take("<Q"), f.take("<Q")           # message start and end times
                    f.take("<Q"), f.take("<I")           # uncompressed size, crc
                    compression = f.string()
                    data = _decompress(f.bytes("<Q"), compression)
                    for rec in _records_of(data):
                        yield from inner(*rec)
                else:
                    yield from inner(op, body)
            except (struct.error, UnicodeDecodeError, ValueError):
                return                                  # garbage where the file was cut


def _records_of(data: bytes) -> Iterator[tuple[int, bytes]]:
    i = 0
    while i + 9 <= len(data):
        op, length = data[i], struct.unpack_from("<Q", data, i + 1)[0]
        body = data[i + 9:i + 9 + length]
        if len(body) != length:
            return
        yield op, body
        i += 9 + length


# ---------------------------------------------------------------- files
def _file_record(path: Path, topics: dict[str, TopicRecord]) -> FileRecord:
    """The record of a complete storage file (rosbags' reader); its topics join ``topics``."""
    rec = FileRecord(path.name)
    with Reader(path) as reader:
        for c in reader.connections:
            topics.setdefault(c.topic, TopicRecord(c.msgtype, list(
                getattr(c.ext, "offered_qos_profiles", [])), c.digest or (
                    typestore().hash_rihs01(c.msgtype) if known_type(c.msgtype) else "")))
            if c.msgcount:
                rec.counts[c.topic] = rec.counts.get(c.topic, 0) + c.msgcount
        if reader.message_count:
            rec.start_ns, rec.end_ns = reader.start_time, reader.end_time - 1
    return rec


def _rewrite(bag: Path, storage: str, name: str, messages: Iterator[_Salvaged],
             topics: dict[str, TopicRecord], notes: list[str]) -> FileRecord:
    """Write ``messages`` as the complete storage file ``name`` of the bag."""
    rec = FileRecord(name)
    work = bag / f"{Path(name).stem}.reindex"
    if work.exists():
        shutil.rmtree(work)
    writer = Writer(work, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage])
    writer.open()
    conns = {}
    skipped: set[str] = set()
    try:
        for m in messages:
            if m.topic not in conns:
                if not known_type(m.msgtype):
                    if m.topic not in skipped:
                        skipped.add(m.topic)
                        notes.append(f"{name}: {m.topic} skipped: {m.msgtype} is not in the "
                                     "typestore")
                    continue
                qos = parse_qos(m.qos_text) if m.qos_text else []
                topics.setdefault(m.topic, TopicRecord(m.msgtype, qos,
                                                       typestore().hash_rihs01(m.msgtype)))
                conns[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=typestore(),
                                                       offered_qos_profiles=qos)
            writer.write(conns[m.topic], m.t_ns, m.data)
            rec.add(m.topic, m.t_ns)
    finally:
        writer.close()
    (work / f"{work.name}{SUFFIXES[storage]}").replace(bag / name)
    shutil.rmtree(work)
    return rec


def _split_index(path: Path) -> tuple[int, str]:
    stem = path.name[:-len(OPEN_SUFFIX)] if path.name.endswith(OPEN_SUFFIX) else path.stem
    m = _INDEX.search(stem)
    return (int(m.group(1)) if m else -1, stem)


def _storage_of(bag: Path) -> str:
    found = {st for st, suffix in SUFFIXES.items()
             if any(bag.glob(f"*{suffix}")) or any(bag.glob(f"*{OPEN_SUFFIX}/*{suffix}"))}
    if len(found) != 1:
        what = "no storage file" if not found else f"files of several storages {sorted(found)}"
        raise BagError(f"{bag}: {what} (*.mcap or *.db3); nothing to reindex")
    return found.pop()


def reindex(path: str | Path) -> ReindexResult:
    """Rebuild the bag at ``path`` (see the module docstring)."""
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f"{bag}: not a directory; reindex takes a bag directory")
    storage = _storage_of(bag)
    suffix = SUFFIXES[storage]
    candidates = [f for f in bag.glob(f"*{suffix}")] + [d for d in bag.glob(f"*{OPEN_SUFFIX}")]
    topics: dict[str, TopicRecord] = {}
    files: list[FileRecord] = []
    notes: list[str] = []
    for item in sorted(candidates, key=_split_index):
        is_open = item.is_dir()
        name = f"{_split_index(item)[1]}{suffix}"
        storage_file = item / f"{item.name}{suffix}" if is_open else item
        if not storage_file.exists():
            shutil.rmtree(item)
            notes.append(f"{name}: the recorder had not created it yet; removed")
            continue
        try:
            found: dict[str, TopicRecord] = {}
            rec = _file_record(storage_file, found)
        except Exception:  # rosbags' reader: no summary, a cut or empty file
            rec = None
        if rec is not None and (rec.count or not is_open):
            for topic, t in found.items():
                topics.setdefault(topic, t)
            rec.name = name
            if is_open:
                storage_file.replace(bag / name)
                shutil.rmtree(item)
                notes.append(f"{name}: complete, moved into the bag")
            files.append(rec)
            continue
        if rec is not None:
            shutil.rmtree(item)
            notes.append(f"{name}: the split being written holds no message it committed: "
                         "dropped")
            continue
        if storage == "mcap":
            rec = _rewrite(bag, storage, name, salvage_mcap(storage_file), topics, notes)
            notes.append(f"{name}: incomplete; salvaged {rec.count} message(s) of its complete "
                         "chunks (the chunk being filled when the recorder died is lost)")
            if is_open:
                shutil.rmtree(item)
            if rec.count:
                files.append(rec)
            else:
                (bag / name).unlink()
        else:
            notes.append(f"{name}: incomplete sqlite3 file (nothing committed): dropped")
            if is_open:
                shutil.rmtree(item)
            else:
                item.unlink()
    write_metadata(bag, storage, topics, files)
    return ReindexResult(bag, storage, tuple(files), tuple(notes))
