"""Animations of a run (Appendix B's *movie-axes*): the arm moving among its obstacles, each
joint coloured by its role and brake, the set-point as a ghost, the tip's trace, the phase
(strategy, controlled and locked joints) and the time; under it the joint angles with a
cursor at the frame's time. matplotlib (Agg, no pyplot) draws; no ROS.

Time: frame k shows the recorded state at ``t_0 + k * speed / fps`` (the latest sample at or
before it), played at ``fps`` frames per second, so the animation runs ``speed`` times faster
than the run (``speed`` 1: real time); the last frame is the run's last sample.

Files: ``.gif`` through Pillow (always available; GIF frame delays are whole hundredths of a
second, so ``fps`` must divide 100: 10, 20, 25, 50); ``.mp4`` (H.264) through an ``ffmpeg``
executable: the one on ``PATH``, else the one the ``imageio-ffmpeg`` package ships
(``pip install imageio-ffmpeg``, in the project's ``video`` and ``dev`` extras). A GIF's
frames are held in memory until it is written (palette images, about 1 byte per pixel);
an MP4 is streamed to the encoder frame by frame.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uarm_ros.model import Arm, JointRoles
from uarm_ros.visualization.scene import COLOURS, LOOK_COLOURS, JointLook, build_scene

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
"""``progress(frames_done, frames_total)``, called after every frame."""

FORMATS = (".gif", ".mp4")
DEFAULT_FPS = 20.0
DEFAULT_SIZE = (640, 640)
DEFAULT_MAX_FRAMES = 3000


class AnimationError(ValueError):
    """An animation cannot be made as asked; the message says what and what is allowed."""


@dataclass(frozen=True, eq=False)
class Frames:
    """What each frame shows. ``t`` (F,) s since the run's start (the time of the sample
    drawn); ``q`` (F, n) rad; ``brakes`` (F, n) brake engaged 1/0 per joint, NaN unknown;
    ``ghost`` (F, n) the set-point (rad; NaN rows: none); ``phase`` (F,) index into
    ``captions`` (-1: no phase known); ``speed``: run seconds per animation second."""

    arm: Arm
    roles: JointRoles | None
    t: Array
    q: Array
    brakes: Array
    ghost: Array
    phase: NDArray[np.intp]
    captions: tuple[str, ...]
    obstacles: tuple[Array, ...]
    fps: float
    speed: float
    title: str = ""

    def __post_init__(self) -> None:
        f, n = len(self.t), self.arm.n
        for name in ("q", "brakes", "ghost"):
            if getattr(self, name).shape != (f, n):
                raise ValueError(f"frames {name}: shape {getattr(self, name).shape}, expected "
                                 f"({f}, {n})")
        if self.phase.shape != (f,):
            raise ValueError(f"frames phase: shape {self.phase.shape}, expected ({f},)")
        if f == 0:
            raise AnimationError("no frames: the run has no samples")

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True, eq=False)
class AnimationResult:
    """A written animation: ``path``, ``frames`` written, ``size`` (width, height) px, ``fps``,
    ``speed``, ``duration`` (s of the run shown), ``encoder`` (what wrote it) and
    ``to_pixel``: (x, y) m in the arm's plane -> (column, row) px in a frame."""

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    speed: float
    duration: float
    encoder: str
    to_pixel: Callable[[ArrayLike], Array]


# ------------------------------------------------------------------ timing
def check_timing(fps: float, speed: float, suffix: str) -> None:
    """AnimationError unless ``fps`` and ``speed`` suit a ``suffix`` file."""
    if suffix not in FORMATS:
        raise AnimationError(f"{suffix or 'no suffix'}: the animation is written as "
                             f"{' or '.join(FORMATS)}")
    if not (math.isfinite(fps) and fps > 0):
        raise AnimationError(f"fps {fps!r}: must be > 0")
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"speed {speed!r}: must be > 0 (1 = real time)")
    if suffix == ".gif" and abs(100.0 / fps - round(100.0 / fps)) > 1e-9:
        raise AnimationError(f"fps {fps:g}: GIF frame delays are whole hundredths of a second; "
                             "use an fps that divides 100 (10, 20, 25, 50) or write .mp4")


def frame_times(t0: float, t1: float, fps: float, speed: float,
                max_frames: int = DEFAULT_MAX_FRAMES) -> Array:
    """Times (run clock, s) of the frames from ``t0`` to ``t1``: every ``speed / fps`` s,
    then ``t1`` (module docstring); AnimationError beyond ``max_frames``."""
    step = speed / fps
    count = int(math.floor((t1 - t0) / step + 1e-9)) + 1 if t1 > t0 else 1
    total = count + (1 if t0 + (count - 1) * step < t1 - 1e-9 else 0)
    if total > max_frames:
        raise AnimationError(
            f"the run lasts {t1 - t0:.1f} s: at {fps:g} frames/s and speed {speed:g} that is "
            f"{total} frames, more than the limit of {max_frames}; raise the speed-up "
            f"(speed {math.ceil(speed * total / max_frames)} fits) or the limit")
    ft: Array = t0 + np.arange(count, dtype=float) * step
    return np.append(ft, t1) if total > count else ft


def latest_index(times: ArrayLike, at: ArrayLike) -> NDArray[np.intp]:
    """For each time of ``at``, the index of the latest of the sorted ``times`` at or before
    it (the first one for a time before them all)."""
    idx = np.searchsorted(np.asarray(times, dtype=float), np.asarray(at, dtype=float),
                          side="right") - 1
    return np.maximum(idx, 0).astype(np.intp)


# ------------------------------------------------------------------ encoders
def find_ffmpeg() -> str | None:
    """An ffmpeg executable: on PATH, else imageio-ffmpeg's; None when neither exists."""
    path = shutil.which("ffmpeg")
    if path:
        return path
    try:
        import imageio_ffmpeg  # type: ignore[import-not-found,unused-ignore]
    except ImportError:
        return None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:
        return None


class _GifSink:
    def __init__(self, path: Path, fps: float) -> None:
        from PIL import Image

        self._image = Image
        self.path, self.fps = path, fps
        self.frames: list[Any] = []
        self.encoder = "Pillow (GIF)"

    def add(self, rgba: NDArray[np.uint8]) -> None:
        im = self._image.fromarray(rgba[:, :, :3])
        self.frames.append(im.quantize(colors=255, method=self._image.Quantize.FASTOCTREE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(self.path, save_all=True, append_images=rest, loop=0,
                   duration=round(1000.0 / self.fps), optimize=False)

    def abort(self) -> None:
        self.frames.clear()


class _Mp4Sink:
    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        exe = find_ffmpeg()
        if exe is None:
            raise AnimationError(".mp4 needs an ffmpeg executable: none on PATH and the "
                                 "imageio-ffmpeg package is not installed (pip install "
                                 "imageio-ffmpeg, or apt install ffmpeg); .gif needs neither")
        w, h = size
        self.path = path
        self.encoder = f"ffmpeg ({exe}), H.264"
        self._proc = subprocess.Popen(
            [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba",
             "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-an", "-c:v", "libx264",
             "-pix_fmt", "yuv420p", "-crf", "23", str(path)],
            stdin=subprocess.PIPE, stderr=subprocess.PIPE)

    def add(self, rgba: NDArray[np.uint8]) -> None:
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
        except BrokenPipeError:
            self.close()

    def close(self) -> None:
        _, err = self._proc.communicate()
        if self._proc.returncode != 0:
            tail = err.decode(errors="replace").strip().splitlines()[-3:]
            raise AnimationError(f"ffmpeg failed writing {self.path} (exit "
                                 f"{self._proc.returncode}): {' '.join(tail)}")

    def abort(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


# ------------------------------------------------------------------ drawing
def _speed_text(speed: float) -> str:
    return "real time" if abs(speed - 1.0) < 1e-9 else f"{speed:g}x real time"


def render(frames: Frames, out: str | Path, *, size: tuple[int, int] = DEFAULT_SIZE,
           dpi: float = 80.0, progress: Progress | None = None) -> AnimationResult:
    """Write ``frames`` to ``out`` (.gif or .mp4; module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon
    from matplotlib.transforms import Affine2DBase

    out = Path(out)
    suffix = out.suffix.lower()
    check_timing(frames.fps, frames.speed, suffix)
    w, h = (int(v) for v in size)
    if w < 200 or h < 200 or w % 2 or h % 2:
        raise AnimationError(f"size {w}x{h}: width and height must be even and >= 200 px")
    arm, n = frames.arm, frames.arm.n
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 1, height_ratios=(3.2, 1.0), left=0.11, right=0.97,
                            top=0.93, bottom=0.08, hspace=0.22)
    ax = fig.add_subplot(grid[0])
    ax_q = fig.add_subplot(grid[1])
    if frames.title:
        fig.suptitle(frames.title, fontsize=10)

    reach = float(arm.lengths.sum()) * 1.08
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), aspect="equal", xlabel="x (m)",
           ylabel="y (m)")
    ax.xaxis.label.set_fontsize(8)
    ax.yaxis.label.set_fontsize(8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)
    for k, poly in enumerate(frames.obstacles):
        ax.add_patch(Polygon(poly, closed=True, facecolor=COLOURS["obstacle"][:3], alpha=0.6,
                             edgecolor="k", lw=0.8, zorder=1,
                             label="obstacles" if k == 0 else None))
    ax.plot([0.0], [0.0], "s", color=COLOURS["base"], ms=7, zorder=5)
    ghost_line, = ax.plot([], [], "--o", color=COLOURS["ghost"], lw=2.5, ms=4, zorder=2,
                          label="set-point")
    trace_line, = ax.plot([], [], "-", color=COLOURS["trace"], lw=1.2, zorder=2,
                          label="tip trace")
    link_line, = ax.plot([], [], "-", color=COLOURS["link"], lw=4.5, zorder=3,
                         solid_capstyle="round")
    joints = ax.scatter(np.zeros(n), np.zeros(n), s=70, zorder=4, edgecolors="k",
                        linewidths=0.8)
    tip, = ax.plot([], [], "o", color=COLOURS["tip"], ms=7, mec="none", zorder=6,
                   antialiased=False)
    looks = [JointLook.ACTIVE, JointLook.PASSIVE_FREE, JointLook.PASSIVE_LOCKED]
    handles = [Line2D([], [], ls="", marker="o", mfc=LOOK_COLOURS[lk], mec="k", label=lk.value)
               for lk in looks]
    handles += [ghost_line, trace_line]
    ax.legend(handles=handles, fontsize=7, loc="lower left", framealpha=0.8)
    caption = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=8,
                      color=COLOURS["text"], zorder=7)
    clock = ax.text(0.98, 0.98, "", transform=ax.transAxes, va="top", ha="right",
                    fontsize=8, family="monospace", zorder=7)

    t, q = frames.t, frames.q
    for j in range(n):
        ax_q.plot(t, np.degrees(q[:, j]), lw=1.2, label=f"joint {j + 1}")
    cursor = ax_q.axvline(float(t[0]), color="k", lw=1)
    ax_q.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    ax_q.set_xlabel("t (s)", fontsize=8)
    ax_q.set_ylabel("q (deg)", fontsize=8)
    ax_q.tick_params(labelsize=7)
    ax_q.grid(alpha=0.25)
    ax_q.legend(fontsize=7, loc="upper left", ncol=n)

    dynamic = [ghost_line, trace_line, link_line, joints, tip, caption, clock, cursor]
    for artist in dynamic:
        artist.set_animated(True)
    canvas.draw()                                   # everything that does not move, once
    background = canvas.copy_from_bbox(fig.bbox)
    tips = np.array([arm.tip(qk) for qk in q])
    sink: _GifSink | _Mp4Sink = _GifSink(out, frames.fps) if suffix == ".gif" \
        else _Mp4Sink(out, frames.fps, (w, h))
    out.parent.mkdir(parents=True, exist_ok=True)
    speed = _speed_text(frames.speed)
    try:
        for k in range(len(frames)):
            ph = int(frames.phase[k])
            scene = build_scene(arm, q[k], roles=frames.roles, brakes=frames.brakes[k],
                                ghost_q=frames.ghost[k], trace=tips[: k + 1],
                                caption=frames.captions[ph] if ph >= 0 else "phase unknown")
            link_line.set_data(scene.points[:, 0], scene.points[:, 1])
            joints.set_offsets(scene.points[:-1])
            joints.set_facecolor(scene.joint_colours())
            if scene.ghost is not None:
                ghost_line.set_data(scene.ghost[:, 0], scene.ghost[:, 1])
            else:
                ghost_line.set_data([], [])
            trace_line.set_data(scene.trace[:, 0], scene.trace[:, 1])
            tip.set_data([scene.tip[0]], [scene.tip[1]])
            caption.set_text(scene.caption)
            clock.set_text(f"t = {t[k]:6.2f} s\n{speed}")
            cursor.set_xdata([t[k], t[k]])
            canvas.restore_region(background)
            for artist in dynamic:
                fig.draw_artist(artist)
            sink.add(np.asarray(canvas.buffer_rgba()))
            if progress is not None:
                progress(k + 1, len(frames))
        transform = ax.transData.frozen()
        assert isinstance(transform, Affine2DBase)
        sink.close()
    except BaseException:
        sink.abort()
        raise

    def to_pixel(xy: ArrayLike) -> Array:
        p = transform.transform(np.atleast_2d(np.asarray(xy, dtype=float)))
        return np.column_stack([p[:, 0], h - p[:, 1]])

    return AnimationResult(out, len(frames), (w, h), frames.fps, frames.speed,
                           float(t[-1] - t[0]), sink.encoder, to_pixel)


def per_joint_brakes(roles: JointRoles, engaged: ArrayLike) -> Array:
    """(..., n) brake engaged 1/0 per joint (0 at active joints) from (..., n_p) flags in
    ``roles.passive`` order, as a Trace holds them."""
    e = np.asarray(engaged, dtype=float)
    out = np.zeros(e.shape[:-1] + (roles.n,))
    out[..., list(roles.passive)] = e
    return out


def constant_rows(value: ArrayLike | None, count: int, n: int) -> Array:
    """(count, n) rows of ``value`` (NaN when None)."""
    if value is None:
        return np.full((count, n), np.nan)
    return np.broadcast_to(np.asarray(value, dtype=float), (count, n)).copy()
