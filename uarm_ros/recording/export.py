"""``bag export``: a bag as CSV, streamed (memory bounded whatever the bag's size).

Two formats:

- ``--csv`` (the default): one CSV file per topic. Columns: ``bag_time_ns`` (the bag's
  receive time, integer ns), then the message's fields flattened: nested fields joined with
  ``.``, array elements as ``[i]``, stamps (builtin_interfaces/Time) as one column in
  seconds; a message type's constants (DiagnosticStatus.OK, ...) are not fields and are not
  exported. JointState topics get one column per joint name instead of per index
  (``position.joint1``), and the graph's own topics get the names of what they carry
  (uarm_msgs_py.names): ``torque.jointK`` and ``brake.jointK`` (1/0) on the actuation topics,
  ``counts.jointK`` on the encoder counts, ``rho_tau`` on the coupling topic.
- ``--wide``: one CSV on a common time base for a spreadsheet: ``t_s`` (seconds from the
  bag's first message) every ``1 / rate`` s, then one column ``<topic>/<field>`` per numeric
  field of every topic (the per-topic columns above; text fields such as JSON strings are
  left out), each holding the topic's latest sample at or before ``t_s`` (zero-order hold:
  the value a node reading the topic at that instant had), empty before its first sample.

Units are those of the topic (rad, rad/s, N m, m, s). Rows are written as messages are
read; the set of columns grows as topics and fields appear, and a file whose columns grew
after its first row is rewritten once at the end with the full header (row by row).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import IO, Any

import numpy as np

from uarm_msgs_py.names import ACTUATOR_ACTUATION, CONTROLLER_ACTUATION, COUPLING, ENCODER_COUNTS
from uarm_ros.recording.bagfile import BagError, open_reader, read_messages, typestore

_JOINT_STATE = "sensor_msgs/msg/JointState"
_TIME = "builtin_interfaces/msg/Time"
_RENAME = {
    CONTROLLER_ACTUATION: {"position": "brake", "effort": "torque"},
    ACTUATOR_ACTUATION: {"position": "brake", "effort": "torque"},
    ENCODER_COUNTS: {"position": "counts"},
}
DEFAULT_RATE_HZ = 100.0
"""Default time base of ``--wide`` (Hz)."""
MAX_RATE_HZ = 10_000.0


def _fields(msgtype: str) -> list[str]:
    """The field names of a message type (its constants are not fields)."""
    return [name for name, _ in typestore().fielddefs[msgtype][1]]


def _flatten(obj: Any, prefix: str, out: dict[str, Any]) -> None:
    msgtype = getattr(obj, "__msgtype__", None)
    if msgtype is not None:
        if msgtype == _TIME:
            out[prefix] = getattr(obj, "sec") + getattr(obj, "nanosec") * 1e-9  # noqa: B009
            return
        for name in _fields(msgtype):
            _flatten(getattr(obj, name), f"{prefix}.{name}" if prefix else name, out)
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


class GrowingCsv:
    """A CSV file written row by row whose columns may grow: rows are written at once in
    the columns known so far; if columns were added after the first row, :meth:`close`
    rewrites the file once with the full header (streaming, row by row)."""

    def __init__(self, path: Path, first: tuple[str, ...] = ()) -> None:
        self.path = path
        self.columns: dict[str, int] = {c: i for i, c in enumerate(first)}
        self._header = 0                 # columns in the header as written
        self._fh: IO[str] = path.open("w", newline="")
        self._out = csv.writer(self._fh)
        self.rows = 0

    def write(self, values: dict[str, Any]) -> None:
        cols = self.columns
        for key in values:
            if key not in cols:
                cols[key] = len(cols)
        if self.rows == 0:
            self._out.writerow(list(cols))
            self._header = len(cols)
        row: list[Any] = [""] * len(cols)
        for key, v in values.items():
            row[cols[key]] = v
        self._out.writerow(row)
        self.rows += 1

    def close(self) -> None:
        self._fh.close()
        if self.rows == 0:
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(list(self.columns))
            return
        if len(self.columns) == self._header:
            return
        tmp = self.path.with_name(self.path.name + ".tmp")
        width = len(self.columns)
        with self.path.open(newline="") as src, tmp.open("w", newline="") as dst:
            rows, out = csv.reader(src), csv.writer(dst)
            next(rows)
            out.writerow(list(self.columns))
            for row in rows:
                out.writerow(row + [""] * (width - len(row)))
        os.replace(tmp, self.path)


def _file_name(topic: str, used: set[str]) -> str:
    stem = topic.strip("/").replace("/", "_") or "root"
    name, k = f"{stem}.csv", 2
    while name in used:
        name, k = f"{stem}_{k}.csv", k + 1
    used.add(name)
    return name


def _topics(bag: Path) -> list[str]:
    reader = open_reader(bag)
    try:
        return sorted({c.topic for c in reader.connections})
    finally:
        reader.close()


def _mkdir(directory: Path) -> None:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BagError(f"{directory}: cannot create the output directory ({exc.strerror})") from None


def export_csv(bag: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Write one CSV per topic of ``bag`` into ``out_dir`` (default: ``<bag>_csv`` next to the
    bag); returns the files written, in topic order."""
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else bag.with_name(bag.name + "_csv")
    topics = _topics(bag)
    _mkdir(out)
    used: set[str] = set()
    files = {t: GrowingCsv(out / _file_name(t, used), ("bag_time_ns",)) for t in topics}
    try:
        for m in read_messages(bag):
            row: dict[str, Any] = {"bag_time_ns": m.t_ns}
            row.update(flatten_message(m.topic, m.msgtype, m.msg))
            files[m.topic].write(row)
    finally:
        for f in files.values():
            f.close()
    return [files[t].path for t in topics]


def export_wide(bag: str | Path, out_file: str | Path | None = None,
                rate_hz: float = DEFAULT_RATE_HZ) -> Path:
    """Write ``bag`` as one CSV resampled at ``rate_hz`` (see the module docstring) to
    ``out_file`` (default: ``<bag>.csv`` next to the bag); returns its path."""
    if not (isinstance(rate_hz, int | float) and 0 < rate_hz <= MAX_RATE_HZ):
        raise BagError(f"rate {rate_hz!r} Hz; allowed: 0 < rate <= {MAX_RATE_HZ:g} Hz")
    bag = Path(bag)
    out = Path(out_file) if out_file is not None else bag.with_name(bag.name + ".csv")
    _mkdir(out.parent)
    period_ns = 1e9 / rate_hz
    held: dict[str, Any] = {}
    csvf = GrowingCsv(out, ("t_s",))
    t0: int | None = None
    k = 0

    def emit(until_ns: int, inclusive: bool = False) -> None:
        """The rows of the grid times before ``until_ns`` (ns after t0), or at it too."""
        nonlocal k
        while k * period_ns < until_ns or (inclusive and k * period_ns <= until_ns):
            csvf.write({"t_s": round(k * period_ns * 1e-9, 9), **held})
            k += 1

    last = 0
    try:
        for m in read_messages(bag):
            if t0 is None:
                t0 = m.t_ns
            emit(m.t_ns - t0)
            for key, v in flatten_message(m.topic, m.msgtype, m.msg).items():
                if isinstance(v, int | float):          # bool too; text is left out
                    held[f"{m.topic}/{key}"] = v
            last = max(last, m.t_ns - t0)
        if t0 is not None:
            emit(last, inclusive=True)
    finally:
        csvf.close()
    return out
