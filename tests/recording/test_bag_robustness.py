"""Bags that survive a kill and exports that stream (issue 13, reproduction 6 and 10; issue
15, items 2 and 3): splits, ``bag reindex`` of what a killed writer left (mcap salvaged
chunk by chunk, sqlite3's uncommitted split dropped), ``bag export`` with memory bounded
whatever the bag's size, the wide resampled CSV, and no message constants as columns.
No ROS (the recorder killed with SIGKILL is in test_record.py)."""

from __future__ import annotations

import csv
import os
import tracemalloc
from pathlib import Path

import pytest
import yaml

from tests.recording.bags import STORE, STRING, T0_NS, cdr, joint_state, ptp_motion, write_run
from uarm_msgs_py import names as N
from uarm_ros.recording import BagError, BagWriter, read_messages
from uarm_ros.recording.bagtool import main as bag_main
from uarm_ros.recording.export import GrowingCsv, export_csv, export_wide
from uarm_ros.recording.reindex import reindex

KEY_VALUE = STORE.types["diagnostic_msgs/msg/KeyValue"]
STATUS = STORE.types["diagnostic_msgs/msg/DiagnosticStatus"]
ARRAY = STORE.types["diagnostic_msgs/msg/DiagnosticArray"]
HEADER = STORE.types["std_msgs/msg/Header"]


def killed_writer(path: Path, storage: str, n: int, payload: int = 0, split_s: float = 10.0):
    """A writer of ``n`` numbered messages (1 ms apart) left as a SIGKILL leaves it: never
    closed (what Python had not written out is lost with the process)."""
    w = BagWriter(path, storage, max_duration_s=split_s)
    w.add_topic("/uarm/x", "std_msgs/msg/String")
    for k in range(n):
        w.write("/uarm/x", T0_NS + k * 1_000_000, cdr(STRING(data=f"{k:08d}" + "y" * payload)))
    return w


def numbers(path: Path) -> list[int]:
    return [int(m.msg.data[:8]) for m in read_messages(path)]


def test_splits_by_duration_and_size(tmp_path):
    w = killed_writer(tmp_path / "d", "mcap", 25_000)           # 25 s at 1 kHz, 10 s splits
    assert [f.count for f in w.files] == [10_000, 10_000]
    w.close()
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == [
        "d_0.mcap", "d_1.mcap", "d_2.mcap", "metadata.yaml"]
    assert numbers(tmp_path / "d") == list(range(25_000))
    meta = yaml.safe_load((tmp_path / "d/metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 25_000 and len(meta["files"]) == 3
    assert meta["files"][1]["starting_time"]["nanoseconds_since_epoch"] == T0_NS + 10 * 10**9
    by_size = BagWriter(tmp_path / "s", "mcap", max_size_bytes=100_000)
    by_size.add_topic("/uarm/x", "std_msgs/msg/String")
    for k in range(50):
        by_size.write("/uarm/x", T0_NS + k, cdr(STRING(data=f"{k:08d}" + "y" * 9_992)))
    by_size.close()
    assert len(by_size.files) == 5 and numbers(tmp_path / "s") == list(range(50))
    with pytest.raises(BagError, match=r"each must be >= 0 \(0: no limit\)"):
        BagWriter(tmp_path / "bad", max_duration_s=-1)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_killed_writer_leaves_a_readable_bag_of_its_complete_splits(tmp_path, storage):
    killed_writer(tmp_path / "k", storage, 25_000)
    assert numbers(tmp_path / "k") == list(range(20_000))        # metadata of 2 splits
    result = reindex(tmp_path / "k")
    got = numbers(tmp_path / "k")
    assert got == list(range(len(got))) and len(got) >= 20_000  # a prefix, in order
    assert result.messages == len(got)
    assert not any(p.name.endswith(".open") for p in (tmp_path / "k").iterdir())
    if storage == "sqlite3":
        assert result.notes == ("k_2.db3: the split being written holds no message it "
                                "committed: dropped",)


def test_reindex_salvages_the_complete_chunks_of_a_cut_mcap_file(tmp_path):
    """1 kB messages: rosbags flushes a chunk every ~1 MiB (about 1000 of them), so the
    killed split's complete chunks are recovered and only the one being filled is lost;
    a complete split cut in half (a disk full) keeps its first chunks too."""
    killed_writer(tmp_path / "c", "mcap", 25_000, payload=1000)
    middle = tmp_path / "c/c_1.mcap"
    os.truncate(middle, middle.stat().st_size // 2)
    result = reindex(tmp_path / "c")
    got = numbers(tmp_path / "c")
    assert got == sorted(got) and len(got) == len(set(got)) == result.messages
    missing = sorted(set(range(25_000)) - set(got))
    assert got[:10_000] == list(range(10_000))                   # the first split, whole
    lost_middle = [k for k in missing if 10_000 <= k < 20_000]
    lost_last = [k for k in missing if k >= 20_000]
    assert 0 < len(lost_middle) < 6_000                          # about half, chunk-aligned
    assert 0 < len(lost_last) <= 1_100                           # at most the open chunk
    assert lost_last == list(range(lost_last[0], 25_000))        # ... at the end
    assert [n for n in result.notes if "salvaged" in n] == [
        f"c_1.mcap: incomplete; salvaged {10_000 - len(lost_middle)} message(s) of its complete "
        "chunks (the chunk being filled when the recorder died is lost)",
        f"c_2.mcap: incomplete; salvaged {5_000 - len(lost_last)} message(s) of its complete "
        "chunks (the chunk being filled when the recorder died is lost)"]
    assert reindex(tmp_path / "c").messages == result.messages   # again: nothing changes


def test_reindex_cli_and_its_refusals(tmp_path, capsys):
    killed_writer(tmp_path / "r", "mcap", 12_000)
    assert bag_main(["reindex", str(tmp_path / "r")]) == 0
    out = capsys.readouterr()
    assert out.out.strip() == f"{tmp_path / 'r'}: 1 file(s), 10000 message(s)"
    assert "r_1.mcap: incomplete; salvaged 0 message(s)" in out.err
    assert bag_main(["reindex", str(tmp_path / "nothing")]) == 2
    assert "not a directory; reindex takes a bag directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert bag_main(["reindex", str(tmp_path / "empty")]) == 2
    assert "no storage file (*.mcap or *.db3); nothing to reindex" in capsys.readouterr().err
    (tmp_path / "open_only").mkdir()
    (tmp_path / "open_only/open_only_0.open").mkdir()
    with pytest.raises(BagError):
        list(read_messages(tmp_path / "open_only"))
    with pytest.raises(BagError, match=r"a recorder was killed while writing it: python -m "
                                       r"uarm_ros.bag reindex"):
        (tmp_path / "open_only/open_only_0.open/open_only_0.open.mcap").write_bytes(b"")
        list(read_messages(tmp_path / "open_only"))


# ---------------------------------------------------------------- export
def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_the_diagnostics_csv_has_fields_not_the_messages_constants(tmp_path):
    """Issue 15, item 3: DiagnosticStatus.OK/WARN/ERROR/STALE were exported as columns."""
    with BagWriter(tmp_path / "d") as w:
        w.add_topic(N.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray")
        for k, (level, values) in enumerate([(0, [("rate_hz", "500")]),
                                             (2, [("rate_hz", "500"), ("late", "3")])]):
            msg = ARRAY(header=HEADER(stamp=joint_state(k, []).header.stamp, frame_id=""),
                        status=[STATUS(level=level, name="encoder", message="real time",
                                       hardware_id="", values=[KEY_VALUE(key=a, value=b)
                                                               for a, b in values])])
            w.write(N.DIAGNOSTICS, T0_NS + k, cdr(msg))
    (path,) = export_csv(tmp_path / "d")
    rows = _rows(path)
    assert list(rows[0]) == ["bag_time_ns", "header.stamp", "header.frame_id", "status[0].level",
                             "status[0].name",
                             "status[0].message", "status[0].hardware_id",
                             "status[0].values[0].key", "status[0].values[0].value",
                             "status[0].values[1].key", "status[0].values[1].value"]
    assert [r["status[0].level"] for r in rows] == ["0", "2"]
    assert rows[0]["status[0].values[1].key"] == "" and rows[1]["status[0].values[1].value"] == "3"
    assert not any(c.endswith((".OK", ".WARN", ".ERROR", ".STALE")) for c in rows[0])


def test_the_wide_csv_holds_every_topics_latest_sample_on_a_common_time_base(tmp_path):
    """write_run: the description at T0, samples every 50 ms from T0 + 1 us. At 10 Hz the
    row at t_s = 0.1 holds the sample of 0.05 s (the one of 0.1 s comes 1 us later)."""
    write_run(tmp_path / "run", n=101, dt=0.05)
    out = export_wide(tmp_path / "run", rate_hz=10.0)
    assert out == tmp_path / "run.csv"
    rows = _rows(out)
    assert [float(r["t_s"]) for r in rows] == pytest.approx([k * 0.1 for k in range(51)])
    cols = list(rows[0])
    assert cols[0] == "t_s" and f"{N.JOINT_STATES}/position.joint2" in cols
    assert f"{N.COUPLING}/rho_tau" in cols and f"{N.ACTUATOR_ACTUATION}/brake.joint3" in cols
    assert not any(c.startswith(N.ROBOT_DESCRIPTION) for c in cols)      # text: left out
    assert rows[0][f"{N.JOINT_STATES}/position.joint1"] == ""            # before any sample
    for k in (1, 10, 37):
        q, tau = ptp_motion((2 * k - 1) * 0.05)
        assert float(rows[k][f"{N.JOINT_STATES}/position.joint1"]) == q[0]
        assert float(rows[k][f"{N.ACTUATOR_ACTUATION}/torque.joint1"]) == tau[0]
    q, _ = ptp_motion(5.0)
    assert float(rows[-1][f"{N.JOINT_STATES}/position.joint1"]) == q[0]    # the last sample


def test_export_cli_formats(tmp_path, capsys):
    write_run(tmp_path / "run", n=21)
    assert bag_main(["export", str(tmp_path / "run"), "--wide", "--rate", "20", "--out",
                     str(tmp_path / "w.csv")]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "w.csv")
    assert len(_rows(tmp_path / "w.csv")) == 21
    assert bag_main(["export", str(tmp_path / "run"), "--csv", "--rate", "20"]) == 2
    assert "--rate is an option of --wide" in capsys.readouterr().err
    assert bag_main(["export", str(tmp_path / "run"), "--wide", "--rate", "0"]) == 2
    assert "rate 0.0 Hz; allowed: 0 < rate <= 10000 Hz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bag_main(["export", str(tmp_path / "run"), "--csv", "--wide"])


def test_a_csv_whose_columns_grow_is_rewritten_once_with_the_full_header(tmp_path):
    f = GrowingCsv(tmp_path / "g.csv", ("a",))
    f.write({"a": 1})
    f.write({"a": 2, "b": "x"})
    f.write({"b": "y"})
    f.close()
    assert (tmp_path / "g.csv").read_text().splitlines() == ["a,b", "1,", "2,x", ",y"]


def _peak_export(tmp_path: Path, n: int) -> int:
    """Python's peak allocations while exporting a bag of ``n`` 1 kB messages (both
    formats); JointStates at 1 kHz beside them, one per 10 messages."""
    path = tmp_path / f"b{n}"
    with BagWriter(path) as w:
        w.add_topic("/uarm/x", "std_msgs/msg/String")
        w.add_topic(N.JOINT_STATES, "sensor_msgs/msg/JointState")
        for k in range(n):
            t_ns = T0_NS + k * 1_000_000
            w.write("/uarm/x", t_ns, cdr(STRING(data=f"{k:08d}" + "y" * 1000)))
            if k % 10 == 0:
                w.write(N.JOINT_STATES, t_ns, cdr(joint_state(k * 1e-3, ["joint1"], [k])))
    tracemalloc.start()
    try:
        export_csv(path)
        export_wide(path, rate_hz=100.0)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_export_streams_its_memory_does_not_grow_with_the_bag(tmp_path):
    """Issue 13: a 479 MB bag took 3.0 GB to export (every row in memory). Python's peak
    allocations while exporting bags of 3000 and 15000 messages of 1 kB (3 and 15 chunks of
    1 MiB): observed 2.8 and 2.6 MB, rosbags' chunks decompressed two at a time. Asserted:
    the five times larger bag's peak within 1.2 times the smaller's, and under 16 MB."""
    small, large = _peak_export(tmp_path, 3_000), _peak_export(tmp_path, 15_000)
    assert large < 1.2 * small and large < 16 * 2**20, (small, large)
