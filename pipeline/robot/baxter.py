"""Facts about Baxter's right arm (docs/stages/ik.md) and where its URDF lives.

demoreel ships what it uses of Rethink Robotics' ``baxter_description`` (BSD 3-clause, its
``LICENSE`` beside it): the URDF as example-robot-data 6.0.0 packages it, byte for byte, and
its visual meshes as decimated GLB (``tools/baxter_description.py`` makes them), instead of
depending on a 440 MB package for one robot.
"""

from __future__ import annotations

import functools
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


def description_dir() -> Path:
    """The shipped ``baxter_description`` folder: ``urdf/baxter.urdf``, ``meshes/**.glb`` (the
    URDF's visual meshes), ``ghost/meshes/**.glb`` (the right arm's, translucent orange) and
    ``LICENSE``."""
    return Path(__file__).resolve().parent / "baxter_description"


def urdf_path() -> Path:
    return description_dir() / "urdf" / "baxter.urdf"


@functools.cache
def urdf_text() -> str:
    return urdf_path().read_text()
