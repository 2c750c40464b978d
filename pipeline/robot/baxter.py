"""Facts about Baxter's right arm (docs/stages/ik.md) and where its URDF lives."""

from __future__ import annotations

import functools
import sysconfig
from pathlib import Path

import numpy as np

RIGHT_ARM_JOINTS: tuple[str, ...] = (
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
)  # fmt: skip
# (7, 2) lower, upper limits in rad, from the URDF (velocity limits: read from it,
# demoreel.pipeline.robot.kinematics.baxter_right_arm(tip).velocity_limits_rad_s).
RIGHT_ARM_LIMITS_RAD = np.array(
    [
        [-1.70168, 1.70168],
        [-2.147, 1.047],
        [-3.05418, 3.05418],
        [-0.05, 2.618],
        [-3.059, 3.059],
        [-1.5708, 2.094],
        [-3.059, 3.059],
    ]
)
# baxter_interface's neutral pose.
NEUTRAL_RAD = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
BASE_LINK = "base"
TIP_LINKS = ("right_gripper", "right_hand_link", "right_wrist")


@functools.cache
def cmeel_prefix() -> Path:
    """``cmeel.prefix`` of the installed ``example-robot-data`` package."""
    for key in ("purelib", "platlib"):
        prefix = Path(sysconfig.get_paths()[key]) / "cmeel.prefix"
        if (prefix / "share" / "example-robot-data").is_dir():
            return prefix
    raise FileNotFoundError("example-robot-data is not installed (no cmeel.prefix/share/example-robot-data)")


def description_dir() -> Path:
    """The ``baxter_description`` folder (URDF and COLLADA meshes)."""
    return cmeel_prefix() / "share" / "example-robot-data" / "robots" / "baxter_description"


def urdf_path() -> Path:
    return description_dir() / "urdf" / "baxter.urdf"


@functools.cache
def urdf_text() -> str:
    return urdf_path().read_text()
