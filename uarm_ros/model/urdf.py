"""URDF export of an Arm (the ROS convention for ``robot_description``)."""

from __future__ import annotations

from typing import TYPE_CHECKING
from xml.sax.saxutils import escape

if TYPE_CHECKING:
    from uarm_ros.model.arm import Arm


def arm_to_urdf(arm: Arm, effort: float = 1000.0, velocity: float = 100.0) -> str:
    """URDF with links ``link1..linkN`` and revolute-z joints ``joint1..jointN``.

    Joint i sits at the tip of link i-1; link i's inertial frame is at its centre
    of mass (com along x, com_lateral along y), with izz the link inertia (ixx = iyy = izz, as in the
    Pinocchio model: they never enter planar motion). Gravity is not part of URDF.
    ``effort`` and ``velocity`` are the URDF limit attributes URDF requires.
    """
    lines = ['<?xml version="1.0"?>', f'<robot name="{escape(arm.name)}">',
             '  <link name="base_link"/>']
    for i, link in enumerate(arm.links, start=1):
        I = link.inertia
        lines += [
            f'  <link name="link{i}">',
            "    <inertial>",
            f'      <origin xyz="{link.com!r} {link.com_lateral!r} 0" rpy="0 0 0"/>',
            f'      <mass value="{link.mass!r}"/>',
            f'      <inertia ixx="{I!r}" ixy="0" ixz="0" iyy="{I!r}" iyz="0" izz="{I!r}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="{link.length / 2!r} 0 0" rpy="0 0 0"/>',
            f'      <geometry><box size="{link.length!r} 0.02 0.02"/></geometry>',
            "    </visual>",
            "  </link>",
        ]
        parent = "base_link" if i == 1 else f"link{i - 1}"
        offset = 0.0 if i == 1 else arm.links[i - 2].length
        lim = None if arm.limits is None else arm.limits[i - 1]
        kind = "continuous" if lim is None else "revolute"
        lines += [
            f'  <joint name="joint{i}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i}"/>',
            f'    <origin xyz="{offset!r} 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
        ]
        if lim is not None:
            lines.append(f'    <limit lower="{lim[0]!r}" upper="{lim[1]!r}" '
                         f'effort="{effort!r}" velocity="{velocity!r}"/>')
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
