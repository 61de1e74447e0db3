"""``bag info``: the fields of ``ros2 bag info`` for a rosbag2 directory."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from uarm_ros.recording.bagfile import BagError, open_reader


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    count: int
    serialization_format: str


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` prints; times in ns (since the epoch, or simulated time)."""

    path: str
    files: tuple[str, ...]
    size_bytes: int
    storage: str
    ros_distro: str
    duration_ns: int
    start_ns: int
    end_ns: int
    messages: int
    topics: tuple[TopicInfo, ...]

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["files"] = list(self.files)
        out["topics"] = [asdict(t) for t in self.topics]
        return out


def bag_info(path: str | Path) -> BagInfo:
    p = Path(path)
    reader = open_reader(p)
    try:
        meta = yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = tuple(Path(f).name for f in meta.get("relative_file_paths", []))
        duration = int(meta["duration"]["nanoseconds"])
        start = int(meta["starting_time"]["nanoseconds_since_epoch"])
        count = int(meta["message_count"])
        topics = tuple(sorted(
            (TopicInfo(c.topic, c.msgtype, c.msgcount, c.ext.serialization_format)  # type: ignore[union-attr]
             for c in reader.connections), key=lambda t: t.name))
    except (KeyError, TypeError, ValueError) as exc:
        raise BagError(f"{p}: metadata.yaml lacks {exc}") from None
    finally:
        reader.close()
    size = sum(f.stat().st_size for f in p.iterdir() if f.is_file())
    return BagInfo(str(p), files, size, str(meta.get("storage_identifier", "")),
                   str(meta.get("ros_distro") or ""), duration, start if count else 0,
                   start + duration if count else 0, count, topics)


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.1f} {unit}" if unit != "B" else f"{n} B"
        value /= 1024
    return f"{n} B"  # pragma: no cover


def _stamp(ns: int) -> str:
    sec, frac = divmod(ns, 1_000_000_000)
    when = time.strftime("%b %e %Y %H:%M:%S", time.localtime(sec))
    return f"{when}.{frac:09d} ({sec}.{frac:09d})"


def format_info(info: BagInfo) -> str:
    """The text ``ros2 bag info`` prints."""
    sec, frac = divmod(info.duration_ns, 1_000_000_000)
    lines = [
        f"Files:             {', '.join(info.files)}",
        f"Bag size:          {_size(info.size_bytes)}",
        f"Storage id:        {info.storage}",
        f"ROS Distro:        {info.ros_distro}",
        f"Duration:          {sec}.{frac:09d}s",
        f"Start:             {_stamp(info.start_ns)}",
        f"End:               {_stamp(info.end_ns)}",
        f"Messages:          {info.messages}",
    ]
    label = "Topic information: "
    if not info.topics:
        lines.append(label)
    for k, t in enumerate(info.topics):
        lines.append(f"{label if k == 0 else ' ' * len(label)}Topic: {t.name} | Type: {t.type} | "
                     f"Count: {t.count} | Serialization Format: {t.serialization_format}")
    return "\n".join(lines)
