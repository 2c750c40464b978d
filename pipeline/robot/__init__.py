"""Baxter's right arm: its facts, its URDF and a float64 forward kinematics of our own.

- :mod:`~demoreel.pipeline.robot.baxter` joint names, limits, the neutral pose, the tip links
  and where the URDF lives
- :mod:`~demoreel.pipeline.robot.kinematics` the URDF's serial chain and its float64 forward
  kinematics (every IK solution is checked with it), pose residuals
- :mod:`~demoreel.pipeline.robot.rotations` rotation matrices, quaternions, rotation vectors
  and roll-pitch-yaw in numpy
- :mod:`~demoreel.pipeline.robot.reachable` pose sequences the arm can follow by
  construction, to test and benchmark IK
"""

from demoreel.pipeline.robot.baxter import (
    BASE_LINK,
    NEUTRAL_RAD,
    RIGHT_ARM_JOINTS,
    RIGHT_ARM_LIMITS_RAD,
    TIP_LINKS,
    urdf_path,
    urdf_text,
)
from demoreel.pipeline.robot.kinematics import (
    ChainWalk,
    SerialChain,
    baxter_right_arm,
    forward_kinematics,
    parse_chain,
    pose_residuals,
    within_limits,
)
from demoreel.pipeline.robot.rotations import (
    quat_xyzw_from_rotation,
    rotation_angle_deg,
    rotation_from_quat_xyzw,
    rotation_from_rotvec,
    rotation_from_rpy,
    rotvec_from_rotation,
)

__all__ = [
    "BASE_LINK",
    "NEUTRAL_RAD",
    "RIGHT_ARM_JOINTS",
    "RIGHT_ARM_LIMITS_RAD",
    "TIP_LINKS",
    "ChainWalk",
    "SerialChain",
    "baxter_right_arm",
    "forward_kinematics",
    "parse_chain",
    "pose_residuals",
    "quat_xyzw_from_rotation",
    "rotation_angle_deg",
    "rotation_from_quat_xyzw",
    "rotation_from_rotvec",
    "rotation_from_rpy",
    "rotvec_from_rotation",
    "urdf_path",
    "urdf_text",
    "within_limits",
]
