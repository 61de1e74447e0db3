"""The arm model: description, rigid-body terms (Pinocchio), joint roles and partitions."""

from uarm_ros.model.arm import Arm, Friction, Link, links_from_table
from uarm_ros.model.arm_file import arm_from_dict, arm_from_yaml
from uarm_ros.model.errors import ArmConfigError, JointRolesError, UnreachableError
from uarm_ros.model.inverse_kinematics import IKSolution, cartesian_tolerance, inverse_kinematics
from uarm_ros.model.locked import LockedJoint, lock_joint
from uarm_ros.model.roles import Blocks, JointRoles, Motion, Strategy, submatrix

__all__ = [
    "Arm", "ArmConfigError", "Blocks", "Friction", "IKSolution", "JointRoles", "JointRolesError",
    "Link", "LockedJoint", "Motion", "Strategy", "UnreachableError", "arm_from_dict",
    "arm_from_yaml", "cartesian_tolerance", "inverse_kinematics", "links_from_table",
    "lock_joint", "submatrix",
]
