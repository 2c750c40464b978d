"""Joint layouts of body trackers: joint names in index order and the bones between them."""

from __future__ import annotations

KINECT_V2 = "kinect_v2"
# The camera frame every Kinect v2 take names in its frames' header (``header.frame_id``).
KINECT_V2_CAMERA_FRAME = "kinect_v2_camera"

# Kinect v2 JointType order (docs/formats/ntu.md).
KINECT_V2_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip

KINECT_V2_BONES: tuple[tuple[str, str], ...] = (
    ("SpineBase", "SpineMid"), ("SpineMid", "SpineShoulder"), ("SpineShoulder", "Neck"),
    ("Neck", "Head"),
    ("SpineShoulder", "ShoulderLeft"), ("ShoulderLeft", "ElbowLeft"), ("ElbowLeft", "WristLeft"),
    ("WristLeft", "HandLeft"), ("HandLeft", "HandTipLeft"), ("WristLeft", "ThumbLeft"),
    ("SpineShoulder", "ShoulderRight"), ("ShoulderRight", "ElbowRight"),
    ("ElbowRight", "WristRight"), ("WristRight", "HandRight"), ("HandRight", "HandTipRight"),
    ("WristRight", "ThumbRight"),
    ("SpineBase", "HipLeft"), ("HipLeft", "KneeLeft"), ("KneeLeft", "AnkleLeft"),
    ("AnkleLeft", "FootLeft"),
    ("SpineBase", "HipRight"), ("HipRight", "KneeRight"), ("KneeRight", "AnkleRight"),
    ("AnkleRight", "FootRight"),
)  # fmt: skip

# Joints the cleaning pipeline needs: frame origin, wrist, hand and thumb of the right arm.
REQUIRED_JOINTS: tuple[str, ...] = ("SpineBase", "WristRight", "HandRight", "ThumbRight")
RIGHT_ARM_JOINTS: tuple[str, ...] = (
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HandTipRight", "ThumbRight",
)  # fmt: skip

LAYOUTS: dict[str, tuple[str, ...]] = {KINECT_V2: KINECT_V2_JOINTS}

NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
