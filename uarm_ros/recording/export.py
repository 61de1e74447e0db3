"""``bag export --csv``: one CSV file per topic.

Columns: ``bag_time_ns`` (the bag's receive time, integer ns), then the message's fields
flattened: nested fields joined with ``.``, array elements as ``[i]``, stamps
(builtin_interfaces/Time) as one column in seconds. JointState topics get one column per
joint name instead of per index (``position.joint1``), and the graph's own topics get the
names of what they carry (uarm_msgs_py.names): ``torque.jointK`` and ``brake.jointK`` (1/0)
on the actuation topics, ``counts.jointK`` on the encoder counts, ``rho_tau`` on the
coupling topic. Units are those of the topic (rad, rad/s, N m, m, s).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from uarm_msgs_py.names import ACTUATOR_ACTUATION, CONTROLLER_ACTUATION, COUPLING, ENCODER_COUNTS
from uarm_ros.recording.bagfile import BagError, open_reader, read_messages

_JOINT_STATE = "sensor_msgs/msg/JointState"
_TIME = "builtin_interfaces/msg/Time"
_RENAME = {
    CONTROLLER_ACTUATION: {"position": "brake", "effort": "torque"},
    ACTUATOR_ACTUATION: {"position": "brake", "effort": "torque"},
    ENCODER_COUNTS: {"position": "counts"},
}


def _flatten(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if getattr(obj, "__msgtype__", "") == _TIME:
            out[prefix] = getattr(obj, "sec") + getattr(obj, "nanosec") * 1e-9  # noqa: B009
            return
        for f in dataclasses.fields(obj):
            if f.name.startswith("__"):
                continue
            _flatten(getattr(obj, f.name), f"{prefix}.{f.name}" if prefix else f.name, out)
    elif isinstance(obj, np.ndarray):
        for i, v in enumerate(obj.tolist()):
            out[f"{prefix}[{i}]"] = v
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            _flatten(v, f"{prefix}[{i}]", out)
    else:
        out[prefix] = obj


def flatten_message(topic: str, msgtype: str, msg: Any) -> dict[str, Any]:
    """One CSV row's fields of a message (see the module docstring)."""
    out: dict[str, Any] = {}
    if msgtype != _JOINT_STATE:
        _flatten(msg, "", out)
        return out
    out["header.stamp"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    if topic == COUPLING and list(msg.name) == ["rho_tau"] and len(msg.position) == 1:
        out["rho_tau"] = float(msg.position[0])
        return out
    rename = _RENAME.get(topic, {})
    for field in ("position", "velocity", "effort"):
        values = getattr(msg, field)
        label = rename.get(field, field)
        for name, v in zip(msg.name, values.tolist(), strict=False):
            out[f"{label}.{name}"] = v
    return out


def _file_name(topic: str, used: set[str]) -> str:
    stem = topic.strip("/").replace("/", "_") or "root"
    name, k = f"{stem}.csv", 2
    while name in used:
        name, k = f"{stem}_{k}.csv", k + 1
    used.add(name)
    return name


def export_csv(bag: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Write one CSV per topic of ``bag`` into ``out_dir`` (default: ``<bag>_csv`` next to the
    bag); returns the files written, in topic order."""
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else bag.with_name(bag.name + "_csv")
    reader = open_reader(bag)
    topics = sorted({c.topic for c in reader.connections})
    reader.close()
    rows: dict[str, list[dict[str, Any]]] = {t: [] for t in topics}
    for m in read_messages(bag):
        row = {"bag_time_ns": m.t_ns}
        row.update(flatten_message(m.topic, m.msgtype, m.msg))
        rows[m.topic].append(row)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BagError(f"{out}: cannot create the output directory ({exc.strerror})") from None
    used: set[str] = set()
    written = []
    for topic in topics:
        columns: dict[str, None] = {}
        for row in rows[topic]:
            columns.update(dict.fromkeys(row))
        path = out / _file_name(topic, used)
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(columns) or ["bag_time_ns"])
            writer.writeheader()
            writer.writerows(rows[topic])
        written.append(path)
    return written
