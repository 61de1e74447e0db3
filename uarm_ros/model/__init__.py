"""The arm model: description, rigid-body terms (Pinocchio), joint roles and partitions."""

from uarm_ros.model.arm import Arm, Friction, Link, links_from_table
from uarm_ros.model.arm_file import arm_from_dict, arm_from_yaml
from uarm_ros.model.errors import ArmConfigError, JointRolesError
from uarm_ros.model.locked import LockedJoint, lock_joint
from uarm_ros.model.roles import Blocks, JointRoles, Motion, Strategy, submatrix

__all__ = [
    "Arm", "ArmConfigError", "Blocks", "Friction", "JointRoles", "JointRolesError", "Link",
    "LockedJoint", "Motion", "Strategy", "arm_from_dict", "arm_from_yaml", "links_from_table",
    "lock_joint", "submatrix",
]
