"""The ``markers`` node's messages: a :class:`uarm_ros.visualization.Scene` as the
MarkerArray of ``/uarm/markers`` and the tip's PoseStamped of ``/uarm/tip_pose`` (layouts
in :data:`uarm_msgs_py.names.TOPICS`). Every MarkerArray is the whole scene, so the last one
(latched) is all a late viewer needs (:class:`SceneMarkers`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Quaternion
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from uarm_msgs_py.names import FRAME_ID
from uarm_ros.visualization.scene import COLOURS, LOOK_COLOURS, Scene

COLOURS_TEXT = {False: COLOURS["text"], True: COLOURS["link_stale"]}

LINK_DIAMETER = 0.03      # m
JOINT_DIAMETER = 0.05
GHOST_WIDTH = 0.015
TRACE_WIDTH = 0.006
OBSTACLE_WIDTH = 0.01
TEXT_HEIGHT = 0.04
_R2 = math.sqrt(0.5)


def _rgba(c: tuple[float, float, float, float]) -> ColorRGBA:
    """A ColorRGBA of an RGBA tuple in [0, 1]."""
    return ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))


def _point(x: float, y: float) -> Point:
    return Point(x=float(x), y=float(y), z=0.0)


def heading_quaternion(phi: float) -> Quaternion:
    """A rotation about z by ``phi`` (rad)."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(phi / 2), w=math.cos(phi / 2))


def along_quaternion(phi: float) -> Quaternion:
    """The rotation that turns a marker's z axis (a CYLINDER's) onto the plane direction
    ``phi``: about z by phi after about y by 90 deg."""
    s, c = math.sin(phi / 2), math.cos(phi / 2)
    return Quaternion(x=-s * _R2, y=c * _R2, z=s * _R2, w=c * _R2)


def _set_points(marker: Marker, xy: Any) -> None:
    """Marker points from (K, 2) m, reusing the Point objects already there (building
    messages is what costs: a Marker takes ~0.3 ms to construct, a Point ~10 us)."""
    pts = marker.points
    k = len(xy)
    while len(pts) < k:
        pts.append(Point())
    del pts[k:]
    for p, (x, y) in zip(pts, xy, strict=True):
        p.x, p.y = float(x), float(y)


class SceneMarkers:
    """Turns scenes into the one MarkerArray this object keeps (namespaces as in the topic
    table): the messages are built once and updated in place at every call (rclpy
    serialises on ``publish``, so reusing them is safe). An absent part (no ghost, no trace
    yet, no obstacles) is sent as a DELETE of its marker."""

    def __init__(self, n: int) -> None:
        def marker(ns: str, mid: int, kind: int, colour: str, size: float) -> Marker:
            m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = size
            m.color = _rgba(COLOURS[colour])
            return m

        self.links = [marker("links", i, Marker.CYLINDER, "link", LINK_DIAMETER)
                      for i in range(n)]
        self.joints = marker("joints", 0, Marker.SPHERE_LIST, "link", JOINT_DIAMETER)
        self.tip = marker("tip", 0, Marker.SPHERE, "tip", 0.6 * JOINT_DIAMETER)
        self.base = marker("base", 0, Marker.CUBE, "base", 1.2 * JOINT_DIAMETER)
        self.ghost = marker("ghost", 0, Marker.LINE_STRIP, "ghost", GHOST_WIDTH)
        self.trace = marker("trace", 0, Marker.LINE_STRIP, "trace", TRACE_WIDTH)
        self.obstacles = marker("obstacles", 0, Marker.LINE_LIST, "obstacle", OBSTACLE_WIDTH)
        self.caption = marker("caption", 0, Marker.TEXT_VIEW_FACING, "text", TEXT_HEIGHT)
        self.all = [*self.links, self.joints, self.tip, self.base, self.ghost, self.trace,
                    self.obstacles, self.caption]
        self.msg = MarkerArray(markers=self.all)
        self._colours = {c: _rgba(c) for c in {*LOOK_COLOURS.values(), *COLOURS.values()}}
        self._obstacles_of: tuple[Any, ...] | None = None

    def update(self, scene: Scene, stamp: Time, frame_id: str = FRAME_ID) -> MarkerArray:
        """The MarkerArray of ``scene``."""
        for m in self.all:
            m.header.stamp = stamp
            m.header.frame_id = frame_id
        pts = scene.points
        nl = len(pts) - 1
        colour = self._colours[scene.link_colour]
        for i, m in enumerate(self.links):
            if i >= nl:
                m.action = Marker.DELETE
                continue
            (ax, ay), (bx, by) = pts[i], pts[i + 1]
            m.action = Marker.ADD
            m.pose.position.x, m.pose.position.y = float(ax + bx) / 2, float(ay + by) / 2
            m.pose.orientation = along_quaternion(math.atan2(by - ay, bx - ax))
            m.scale.z = max(math.hypot(bx - ax, by - ay), 1e-6)
            m.color = colour
        if nl > 0:
            self.joints.action = Marker.ADD
            _set_points(self.joints, pts[:-1])
            self.joints.colors = [self._colours[c] for c in scene.joint_colours()]
            self.tip.action = Marker.ADD
            self.tip.pose.position.x, self.tip.pose.position.y = (float(v) for v in pts[-1])
        else:
            self.joints.action = self.tip.action = Marker.DELETE
        self._part(self.ghost, scene.ghost)
        self._part(self.trace, scene.trace if len(scene.trace) >= 2 else None)
        if scene.obstacles is not self._obstacles_of:     # they rarely change
            self._obstacles_of = scene.obstacles
            edges = [v for poly in scene.obstacles
                     for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True) for v in (a, b)]
            self._part(self.obstacles, edges if edges else None)
        reach = float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if nl > 0 else 0.0
        self.caption.pose.position.y = 1.15 * reach + TEXT_HEIGHT
        self.caption.color = self._colours[COLOURS_TEXT[scene.stale]]
        self.caption.text = scene.caption
        return self.msg

    @staticmethod
    def _part(m: Marker, xy: Any) -> None:
        if xy is None:
            m.action = Marker.DELETE
            del m.points[:]
        else:
            m.action = Marker.ADD
            _set_points(m, xy)


def tip_pose_to_msg(scene: Scene, stamp: Time, frame_id: str = FRAME_ID,
                    msg: PoseStamped | None = None) -> PoseStamped:
    """The tip of ``scene`` and the last link's heading."""
    if msg is None:
        msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position = _point(*scene.tip)
    msg.pose.orientation = heading_quaternion(scene.heading)
    return msg
