"""Animations of a run: frame timing, GIF and MP4 files, and the drawn tip where forward
kinematics of the recorded angles puts it (found in the decoded frames by its colour)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from uarm_ros.control.gains import load_gains
from uarm_ros.model import Arm, JointRoles
from uarm_ros.simulation import simulate_ptp
from uarm_ros.visualization import AnimationError, find_ffmpeg, frame_times, render
from uarm_ros.visualization.animation import check_timing, latest_index
from uarm_ros.visualization.sources import ptp_frames

ROOT = Path(__file__).resolve().parents[2]
ARM = Arm.from_yaml(ROOT / "config/arms/uarm3.yaml")
TIP_PX = 2.5
"""px: the drawn tip's centre within this of the projected forward kinematics (the marker is
8 px wide, drawn without anti-aliasing; the GIF palette keeps its colour)."""


def tip_pixel(frame: Image.Image) -> np.ndarray:
    """Centre (column, row) of the magenta tip marker in a frame."""
    rgb = np.asarray(frame.convert("RGB")).astype(int)
    mask = (rgb[:, :, 0] > 220) & (rgb[:, :, 1] < 40) & (rgb[:, :, 2] > 220)
    rows, cols = np.nonzero(mask)
    assert len(rows) > 10, "no tip marker drawn"
    return np.array([cols.mean(), rows.mean()])


@pytest.fixture(scope="module")
def example_4_3():
    """Example 4.3 on the ideal plant (Table 4.12's run: 7.78 s)."""
    return simulate_ptp(ARM, JointRoles.parse("3APP"), np.zeros(3), np.radians([90, 90, 90]),
                        load_gains(ROOT / "config/gains/table4_11.yaml"), record=True)


def test_frames_follow_the_run_clock_and_end_at_its_last_sample():
    ft = frame_times(0.0, 1.0, fps=20, speed=2.0)
    np.testing.assert_allclose(ft, np.arange(11) * 0.1)      # 0.1 s of the run per frame
    ft = frame_times(0.0, 1.05, fps=20, speed=2.0)
    assert len(ft) == 12 and ft[-1] == 1.05                  # the end, as a last frame
    assert frame_times(3.0, 3.0, fps=20, speed=1.0).tolist() == [3.0]
    with pytest.raises(AnimationError, match=r"2001 frames, more than the limit of 2000; raise "
                                             r"the speed-up \(speed 2 fits\)"):
        frame_times(0.0, 100.0, fps=20, speed=1.0, max_frames=2000)
    assert latest_index([0.0, 0.5, 1.0], [-1.0, 0.0, 0.49, 0.5, 7.0]).tolist() == [0, 0, 0, 1, 2]


def test_timings_a_file_cannot_hold_are_refused():
    check_timing(25, 1, ".gif")
    check_timing(30, 1, ".mp4")
    with pytest.raises(AnimationError, match="fps 30: GIF frame delays are whole hundredths"):
        check_timing(30, 1, ".gif")
    with pytest.raises(AnimationError, match=r"\.png: the animation is written as \.gif or \.mp4"):
        check_timing(20, 1, ".png")
    with pytest.raises(AnimationError, match="speed 0: must be > 0"):
        check_timing(20, 0, ".gif")


def test_a_gif_of_example_4_3_shows_the_recorded_arm(example_4_3, tmp_path):
    tr = example_4_3.trace
    frames = ptp_frames(example_4_3, fps=20, speed=4.0)
    # 7.778 s at 0.2 s of the run per frame: 39 grid frames and the last sample
    assert len(frames) == math.floor(tr.t[-1] / 0.2) + 2
    assert frames.captions[0] == "phase 1: P motion: controlled [3], locked [2]"
    result = render(frames, tmp_path / "ex4_3.gif", size=(480, 520))
    assert result.frames == len(frames) and result.encoder == "Pillow (GIF)"
    with Image.open(result.path) as gif:
        assert gif.n_frames == len(frames) and gif.size == (480, 520)
        assert gif.info["duration"] == 50                     # ms: 20 frames/s
        for k, q in ((0, tr.q[0]), (gif.n_frames - 1, tr.q[-1])):
            gif.seek(k)
            drawn = tip_pixel(gif)
            expected = result.to_pixel(ARM.tip(q))[0]
            assert np.linalg.norm(drawn - expected) < TIP_PX, (k, drawn, expected)
    # the first frame's tip is the stretched arm's, the last one's the set-point's
    np.testing.assert_allclose(ARM.tip(tr.q[0]), [ARM.lengths.sum(), 0.0], atol=1e-9)
    np.testing.assert_allclose(ARM.tip(tr.q[-1]), ARM.tip(np.radians([90, 90, 90])), atol=1e-3)


@pytest.mark.skipif(find_ffmpeg() is None, reason="no ffmpeg executable (PATH or imageio-ffmpeg)")
def test_an_mp4_holds_every_frame(example_4_3, tmp_path):
    import imageio_ffmpeg

    frames = ptp_frames(example_4_3, fps=25, speed=8.0)
    result = render(frames, tmp_path / "ex4_3.mp4", size=(400, 400))
    assert result.encoder.startswith("ffmpeg") and result.path.stat().st_size > 10_000
    count, _ = imageio_ffmpeg.count_frames_and_secs(str(result.path))
    assert count == len(frames)
    reader = imageio_ffmpeg.read_frames(str(result.path))
    meta = next(reader)
    assert tuple(meta["size"]) == (400, 400) and meta["fps"] == 25
    reader.close()


def test_bad_sizes_are_refused(example_4_3, tmp_path):
    frames = ptp_frames(example_4_3, fps=20, speed=8.0)
    with pytest.raises(AnimationError, match="size 401x400: width and height must be even"):
        render(frames, tmp_path / "x.gif", size=(401, 400))
