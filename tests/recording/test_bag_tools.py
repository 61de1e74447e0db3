"""Bags without ROS: writing and reading back, ``bag info``, ``bag export --csv``, ``bag plot``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.recording.bags import JS, T0_NS, cdr, joint_state, ptp_motion, write_run
from uarm_msgs_py import names as N
from uarm_ros.model import Arm
from uarm_ros.recording import BagError, BagWriter, read_messages
from uarm_ros.recording.bagtool import main as bag_main
from uarm_ros.recording.export import export_csv
from uarm_ros.recording.info import bag_info, format_info
from uarm_ros.recording.plot import lengths_from_urdf, plot_bag

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_written_bag_reads_back_message_for_message(tmp_path, storage):
    counts = write_run(tmp_path / "run", storage, n=21)
    assert counts == {N.JOINT_STATES: 21, N.COUPLING: 21, N.ACTUATOR_ACTUATION: 21,
                      N.REFERENCE: 21, N.ROBOT_DESCRIPTION: 1}
    states = [m for m in read_messages(tmp_path / "run", [N.JOINT_STATES])]
    assert len(states) == 21
    for k, m in enumerate(states):
        q, tau = ptp_motion(k * 0.05)
        assert m.msgtype == "sensor_msgs/msg/JointState" and list(m.msg.name) == list(
            N.joint_names(3))
        assert m.msg.position.tolist() == q and m.msg.effort.tolist() == tau   # exact
        assert m.t_ns == T0_NS + round(k * 0.05 * 1e9) + 1000
    meta = yaml.safe_load((tmp_path / "run/metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["storage_identifier"] == storage


def test_the_writer_refuses_what_it_cannot_write(tmp_path):
    (tmp_path / "old").mkdir()
    with pytest.raises(BagError, match="exists; a bag is always written to a new directory"):
        BagWriter(tmp_path / "old")
    with pytest.raises(BagError, match=r"storage 'rosbag1'; allowed: mcap, sqlite3"):
        BagWriter(tmp_path / "x", "rosbag1")
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(BagError, match="/a: already in the bag"):
            w.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(BagError, match="my_msgs/msg/Thing is not in the Jazzy typestore"):
            w.add_topic("/b", "my_msgs/msg/Thing")
    w.close()                                         # idempotent
    assert (tmp_path / "b/metadata.yaml").exists()


def test_reading_what_is_not_a_bag_says_so(tmp_path):
    with pytest.raises(BagError, match=r"not a rosbag2 directory \(no metadata.yaml\)"):
        list(read_messages(tmp_path))
    assert bag_main(["info", str(tmp_path)]) == 2


def test_info_has_the_fields_of_ros2_bag_info(tmp_path):
    write_run(tmp_path / "run", n=11, dt=0.1)
    info = bag_info(tmp_path / "run")
    assert info.files == ("run_0.mcap",) and info.storage == "mcap"     # rosbag2 naming
    assert info.messages == 4 * 11 + 1
    # start: the description at T0; end: the last sample at T0 + 1 s + 1 us
    assert info.start_ns == T0_NS and info.duration_ns == 1_000_001_000
    assert info.end_ns == info.start_ns + info.duration_ns
    assert info.size_bytes == sum(f.stat().st_size for f in (tmp_path / "run").iterdir())
    by_name = {t.name: t for t in info.topics}
    assert by_name[N.JOINT_STATES].type == "sensor_msgs/msg/JointState"
    assert by_name[N.JOINT_STATES].count == 11 and by_name[N.ROBOT_DESCRIPTION].count == 1
    assert {t.serialization_format for t in info.topics} == {"cdr"}
    text = format_info(info)
    for label in ("Files:", "Bag size:", "Storage id:", "ROS Distro:", "Duration:", "Start:",
                  "End:", "Messages:", "Topic information:"):
        assert label in text
    assert "Duration:          1.000001000s" in text
    assert f"Topic: {N.JOINT_STATES} | Type: sensor_msgs/msg/JointState | Count: 11 | " \
           "Serialization Format: cdr" in text
    assert "(1700000000.000000000)" in text


def test_bag_info_cli_prints_text_and_json(tmp_path, capsys):
    write_run(tmp_path / "run", "sqlite3", n=3)
    assert bag_main(["info", str(tmp_path / "run"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["storage"] == "sqlite3" and data["messages"] == 13
    assert {t["name"]: t["count"] for t in data["topics"]}[N.COUPLING] == 3
    assert bag_main(["info", str(tmp_path / "run")]) == 0
    assert "Storage id:        sqlite3" in capsys.readouterr().out


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_export_writes_one_csv_per_topic_with_named_columns(tmp_path):
    write_run(tmp_path / "run", n=5)
    files = export_csv(tmp_path / "run")
    assert [f.name for f in files] == ["uarm_actuator_actuation.csv", "uarm_controller_coupling.csv",
                                       "uarm_joint_states.csv", "uarm_robot_description.csv",
                                       "uarm_trajectory_reference.csv"]
    assert files[0].parent == tmp_path / "run_csv"
    rows = _read_csv(tmp_path / "run_csv/uarm_joint_states.csv")
    assert len(rows) == 5 and list(rows[0])[:3] == ["bag_time_ns", "header.stamp", "position.joint1"]
    q, tau = ptp_motion(0.2)
    assert float(rows[4]["position.joint2"]) == q[1] and float(rows[4]["effort.joint1"]) == tau[0]
    assert float(rows[4]["header.stamp"]) == pytest.approx(0.2, abs=1e-9)
    act = _read_csv(tmp_path / "run_csv/uarm_actuator_actuation.csv")
    assert [act[0][f"brake.joint{j}"] for j in (1, 2, 3)] == ["0.0", "1.0", "1.0"]
    assert float(act[1]["torque.joint1"]) == math.sin(0.05)
    coupling = _read_csv(tmp_path / "run_csv/uarm_controller_coupling.csv")
    assert list(coupling[0]) == ["bag_time_ns", "header.stamp", "rho_tau"]
    ref = _read_csv(tmp_path / "run_csv/uarm_trajectory_reference.csv")
    assert ref[0]["joint_names[0]"] == "joint2"
    assert float(ref[0]["points[0].positions[0]"]) == math.pi / 2
    assert "<robot" in _read_csv(tmp_path / "run_csv/uarm_robot_description.csv")[0]["data"]


def test_export_cli_with_an_output_directory(tmp_path, capsys):
    write_run(tmp_path / "run", n=2, topics=(N.JOINT_STATES,))
    assert bag_main(["export", str(tmp_path / "run"), "--csv", "--out", str(tmp_path / "o")]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "o/uarm_joint_states.csv")


def test_urdf_lengths_are_the_arm_lengths():
    arm = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")          # Table 4.17
    np.testing.assert_array_equal(lengths_from_urdf(arm.to_urdf()), arm.lengths)
    with pytest.raises(BagError, match="not valid URDF"):
        lengths_from_urdf("<robot")
    with pytest.raises(BagError, match="no links link1..linkN"):
        lengths_from_urdf("<robot name='x'><link name='base'/></robot>")


def test_plot_draws_the_four_axes_of_appendix_b(tmp_path):
    write_run(tmp_path / "run")
    result = plot_bag(tmp_path / "run", tmp_path / "out/run.png")
    assert result.drawn == ("q", "coupling", "tau", "motion") and result.notes == ()
    png = (tmp_path / "out/run.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_plot_is_robust_to_missing_topics(tmp_path):
    write_run(tmp_path / "a", topics=(N.ACTUATOR_ACTUATION,))
    result = plot_bag(tmp_path / "a", tmp_path / "a.png")
    assert result.drawn == ("tau",)                    # torques fall back to the actuation
    assert any("no joint angles" in n for n in result.notes)
    assert any("no coupling index" in n for n in result.notes)
    assert any("no motion" in n for n in result.notes)
    write_run(tmp_path / "b", topics=(N.JOINT_STATES,))
    result = plot_bag(tmp_path / "b", tmp_path / "b.png")
    assert "motion" not in result.drawn
    assert any("no arm description: pass --arm FILE" in n for n in result.notes)
    arm = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
    assert "motion" in plot_bag(tmp_path / "b", tmp_path / "c.png", arm).drawn
    two = Arm.from_yaml(ROOT / "config/arms/uarm2.yaml")
    result = plot_bag(tmp_path / "b", tmp_path / "d.png", two)
    assert any("the arm file has 2 joints, the bag 3" in n for n in result.notes)


def test_plot_of_an_empty_bag_still_writes_a_figure(tmp_path):
    with BagWriter(tmp_path / "empty"):
        pass
    result = plot_bag(tmp_path / "empty", tmp_path / "e.png")
    assert result.drawn == () and len(result.notes) == 4 and (tmp_path / "e.png").exists()


def test_plot_cli(tmp_path, capsys):
    write_run(tmp_path / "run", n=11)
    out = tmp_path / "p.png"
    assert bag_main(["plot", str(tmp_path / "run"), "--out", str(out)]) == 0
    assert out.exists() and capsys.readouterr().out.strip() == str(out)
    assert bag_main(["plot", str(tmp_path / "run"), "--out", str(out), "--snapshots", "1"]) == 2
    assert "--snapshots 1: must be >= 2" in capsys.readouterr().err
    assert bag_main(["plot", str(tmp_path / "run"), "--out", str(out), "--arm",
                     str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read the arm file" in capsys.readouterr().err


def test_a_joint_state_with_empty_arrays_is_exported_by_name(tmp_path):
    with BagWriter(tmp_path / "c") as w:
        w.add_topic(N.ENCODER_COUNTS, JS.__msgtype__)
        w.write(N.ENCODER_COUNTS, 5, cdr(joint_state(0.0, ["joint1", "joint2"], [4096.0, -3.0])))
    (path,) = export_csv(tmp_path / "c")
    row = _read_csv(path)[0]
    assert (row["counts.joint1"], row["counts.joint2"]) == ("4096.0", "-3.0")
    assert "velocity.joint1" not in row
