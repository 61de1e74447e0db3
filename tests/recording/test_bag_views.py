"""``bag animate`` and ``bag plot`` read a bag as it streams: the frames show the recorded
arm, its phases, brakes and set-point; the plot keeps every extreme and every reference in
memory that does not grow with the bag."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from tests.recording.bags import write_run
from tests.visualization.test_animation import TIP_PX, tip_pixel
from uarm_msgs_py import names as N
from uarm_ros.control.gains import load_gains
from uarm_ros.model import Arm, JointRoles
from uarm_ros.recording import BagWriter, read_messages
from uarm_ros.recording.animate import bag_frames
from uarm_ros.recording.bagtool import main as bag_main
from uarm_ros.recording.decimate import Envelope, Thinned
from uarm_ros.recording.plot import _load, plot_bag
from uarm_ros.simulation import simulate_ptp
from uarm_ros.simulation.bag import write_ptp_bag
from uarm_ros.visualization import render

ROOT = Path(__file__).resolve().parents[2]
ARM = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")


@pytest.fixture(scope="module")
def ptp_bag(tmp_path_factory):
    """Example 4.3 (ideal plant) as a bag, one cycle in 5 (200 Hz)."""
    result = simulate_ptp(ARM, JointRoles.parse("3APP"), np.zeros(3), np.radians([90, 90, 90]),
                          load_gains(ROOT / "config/gains/table4_11.yaml"), record=True)
    return write_ptp_bag(result, tmp_path_factory.mktemp("bags") / "ex4_3", every=5)


def recorded_angles(bag: Path) -> np.ndarray:
    return np.array([m.msg.position for m in read_messages(bag, [N.JOINT_STATES])])


def test_the_frames_of_a_bag_show_the_recorded_run(ptp_bag):
    frames = bag_frames(ptp_bag, fps=20, speed=4.0)
    q = recorded_angles(ptp_bag)
    np.testing.assert_array_equal(frames.q[0], q[0])
    np.testing.assert_array_equal(frames.q[-1], q[-1])
    assert frames.roles == JointRoles.parse("3APP")           # inferred from modes and brakes
    assert frames.captions == ("P motion: controlled [3], locked [2]",
                               "P motion: controlled [2], locked [3]",
                               "A motion: controlled [1], locked [2, 3]")
    assert frames.phase[0] == 0 and frames.phase[-1] == 2
    # the first phase's reference is joint 3's set-point; the others where they are
    np.testing.assert_allclose(frames.ghost[0], [q[0][0], q[0][1], np.pi / 2])
    np.testing.assert_allclose(frames.ghost[-1], frames.q[-1] * 0 + [np.pi / 2, q[-1][1],
                                                                     q[-1][2]])
    assert frames.brakes[0].tolist() == [0.0, 1.0, 0.0]        # joint 2 locked, 3 moving
    assert frames.brakes[-1].tolist() == [0.0, 1.0, 1.0]


def test_bag_animate_draws_the_recorded_tip(ptp_bag, tmp_path, capsys):
    out = tmp_path / "run.gif"
    assert bag_main(["animate", str(ptp_bag), "--out", str(out), "--speed", "4",
                     "--size", "480x480"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    frames = bag_frames(ptp_bag, fps=20, speed=4.0)
    result = render(frames, tmp_path / "again.gif", size=(480, 480))  # the same projection
    q = recorded_angles(ptp_bag)
    with Image.open(out) as gif:
        assert gif.n_frames == len(frames) and gif.size == (480, 480)
        for k, qk in ((0, q[0]), (gif.n_frames - 1, q[-1])):
            gif.seek(k)
            assert np.linalg.norm(tip_pixel(gif) - result.to_pixel(ARM.tip(qk))[0]) < TIP_PX


def test_bag_animate_says_what_it_cannot_do(ptp_bag, tmp_path, capsys):
    assert bag_main(["animate", str(ptp_bag), "--out", str(tmp_path / "a.png")]) == 2
    assert ".png: the animation is written as .gif or .mp4" in capsys.readouterr().err
    write_run(tmp_path / "nojs", topics=(N.COUPLING,))
    assert bag_main(["animate", str(tmp_path / "nojs"), "--out", str(tmp_path / "b.gif")]) == 2
    assert "no joint angles to animate" in capsys.readouterr().err
    write_run(tmp_path / "noarm", topics=(N.JOINT_STATES,))
    assert bag_main(["animate", str(tmp_path / "noarm"), "--out", str(tmp_path / "c.gif")]) == 2
    assert "no arm description: pass --arm FILE" in capsys.readouterr().err
    assert bag_main(["animate", str(ptp_bag), "--out", str(tmp_path / "d.gif"),
                     "--max-frames", "10"]) == 2
    assert "more than the limit of 10; raise the speed-up" in capsys.readouterr().err


def test_the_plot_draws_every_joint_reference(ptp_bag, tmp_path):
    """Each phase references only its controlled joint; all three are drawn (before, a new
    set of names threw the earlier references away)."""
    result = plot_bag(ptp_bag, tmp_path / "p.png")
    assert result.references == ("joint1", "joint2", "joint3") and result.notes == ()


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=300), st.sampled_from([2, 4, 16]))
def test_an_envelope_keeps_every_extreme(values, capacity):
    env = Envelope(capacity)
    for k, v in enumerate(values):
        env.add(float(k), [v])
    t, v = env.column(0)
    assert len(t) <= 2 * capacity
    assert np.all(np.diff(t) >= 0)
    assert max(v) == max(values) and min(v) == min(values)
    assert set(v.tolist()) <= set(values)             # only values that occurred
    if len(values) < capacity:
        assert v.tolist() == values and t.tolist() == list(range(len(values)))


def test_thinned_rows_are_evenly_spaced_and_end_at_the_last():
    th = Thinned(10)
    for k in range(1000):
        th.add(float(k), [k])
    t, rows = th.arrays()
    assert t[-1] == 999 and len(t) <= 11 and set(np.diff(t[:-1])) == {128.0}


def _peak_load_bytes(bag: Path) -> int:
    tracemalloc.start()
    try:
        _load(bag, capacity=500)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_plot_memory_does_not_grow_with_the_bag(tmp_path):
    """Four times the messages, the same memory (within 25 %, and less than what the
    samples themselves would take). sqlite3 bags: the reader then holds one row at a time
    (an mcap reader holds a whole chunk, whatever size the writer chose; measured: 0.35 MB
    for both bags here)."""
    small = tmp_path / "small"
    big = tmp_path / "big"
    write_run(small, "sqlite3", n=2000, dt=0.001, topics=(N.JOINT_STATES, N.COUPLING))
    write_run(big, "sqlite3", n=8000, dt=0.001, topics=(N.JOINT_STATES, N.COUPLING))
    _peak_load_bytes(small)                            # warm caches (typestore, imports)
    p_small, p_big = _peak_load_bytes(small), _peak_load_bytes(big)
    assert p_big < 1.25 * p_small, (p_small, p_big)
    # 8000 joint states x 3 series x 3 floats, as Python floats in lists (the old reader)
    assert p_big < 8000 * 9 * 32, p_big


def test_an_empty_bag_animates_to_a_clear_error(tmp_path, capsys):
    with BagWriter(tmp_path / "empty"):
        pass
    assert bag_main(["animate", str(tmp_path / "empty"), "--out", str(tmp_path / "e.gif")]) == 2
    assert "no joint angles to animate" in capsys.readouterr().err
