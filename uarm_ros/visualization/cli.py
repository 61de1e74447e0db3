"""The animation options every command that writes one shares (``bag animate``,
``simulate --animate``, ``plan --animate``): frame rate, speed-up, size, frame limit, and
writing with a progress line. Pure Python."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uarm_ros.visualization.animation import (
    DEFAULT_FPS,
    DEFAULT_MAX_FRAMES,
    DEFAULT_SIZE,
    AnimationError,
    AnimationResult,
    Frames,
    check_timing,
    render,
)


def add_options(p: argparse.ArgumentParser | Any, prefix: str = "") -> None:
    """``--{prefix}fps``, ``--{prefix}speed``, ``--{prefix}size``, ``--{prefix}max-frames``."""
    p.add_argument(f"--{prefix}fps", type=float, default=DEFAULT_FPS, metavar="N",
                   help=f"frames per second (default {DEFAULT_FPS:g}; a GIF's must divide 100)")
    p.add_argument(f"--{prefix}speed", type=float, default=1.0, metavar="X",
                   help="speed-up: run seconds per animation second (default 1, real time)")
    p.add_argument(f"--{prefix}size", default=f"{DEFAULT_SIZE[0]}x{DEFAULT_SIZE[1]}",
                   metavar="WxH", help="frame size in pixels (default %(default)s)")
    p.add_argument(f"--{prefix}max-frames", type=int, default=DEFAULT_MAX_FRAMES, metavar="N",
                   help="refuse an animation of more frames (default %(default)s)")


class Options:
    """The parsed options of :func:`add_options`."""

    def __init__(self, args: argparse.Namespace, out: str, prefix: str = "") -> None:
        key = prefix.replace("-", "_")
        self.out = Path(out)
        self.fps = float(getattr(args, f"{key}fps"))
        self.speed = float(getattr(args, f"{key}speed"))
        self.max_frames = int(getattr(args, f"{key}max_frames"))
        size = str(getattr(args, f"{key}size"))
        w, sep, h = size.lower().partition("x")
        try:
            self.size = (int(w), int(h))
        except ValueError:
            raise AnimationError(f"--{prefix}size {size!r}: expected WIDTHxHEIGHT in pixels, "
                                 "e.g. 640x640") from None
        if not sep:
            raise AnimationError(f"--{prefix}size {size!r}: expected WIDTHxHEIGHT in pixels")
        if self.max_frames < 1:
            raise AnimationError(f"--{prefix}max-frames {self.max_frames}: must be >= 1")
        check_timing(self.fps, self.speed, self.out.suffix.lower())

    def frame_kw(self) -> dict[str, Any]:
        """The keywords of the frame builders."""
        return {"fps": self.fps, "speed": self.speed, "max_frames": self.max_frames}

    def write(self, frames: Frames, say: Callable[[str], None] | None = None) -> AnimationResult:
        """Render ``frames``, with a progress line on a terminal; say where it went."""
        tty = sys.stderr.isatty()

        def progress(k: int, total: int) -> None:
            if tty and (k == total or k % 10 == 0):
                print(f"\ranimation: frame {k}/{total}", end="" if k < total else "\n",
                      file=sys.stderr, flush=True)

        result = render(frames, self.out, size=self.size, progress=progress)
        (say or _stderr)(describe(result))
        return result


def describe(result: AnimationResult) -> str:
    speed = "real time" if result.speed == 1 else f"{result.speed:g}x real time"
    return (f"animation: {result.path} ({result.frames} frames, {result.size[0]}x"
            f"{result.size[1]}, {result.fps:g} fps, {speed}, {result.duration:.2f} s of the "
            f"run; {result.encoder})")


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)
