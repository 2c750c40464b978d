"""Stages 1-6, the cleaning: a take's skeleton frames -> per-window statistics, poses and
histograms.

The modules, in the order the stage runs them:

- :mod:`~demoreel.pipeline.clean.frames` stage 1: wrist, hand and thumb in the robot frame
  relative to SpineBase (the thesis's eq. 3.6)
- :mod:`~demoreel.pipeline.clean.windows` stages 2-4: windows by device time, the cosine
  filter (and the tracking-state rules), medians, ranges, standard deviations, histograms
- :mod:`~demoreel.pipeline.clean.orientation` stage 5: the hand frame R = [n o a], its
  quaternion, outlier windows and the filter on SO(3)
- :mod:`~demoreel.pipeline.clean.smooth` stage 6: the per-demonstration offsets and the
  Gaussian filter on the wrist position
- :mod:`~demoreel.pipeline.clean.stage` :func:`clean_take`, stages 1-6 composed
- :mod:`~demoreel.pipeline.clean.incremental` the same stages fed a frame at a time (the
  live view): each window's statistics when it closes, a provisional pose
- :mod:`~demoreel.pipeline.clean.accuracy` cleaned poses against a synthetic take's truth
"""

from demoreel.pipeline.clean.accuracy import Accuracy, accuracy, orientation_steps_deg, slerp_at, truth_at
from demoreel.pipeline.clean.frames import (
    ArmRecords,
    FrameStats,
    TakeError,
    arm_in_robot_frame,
    camera_to_robot,
    robot_to_camera,
)
from demoreel.pipeline.clean.orientation import OrientationStats, WindowOrientation, hand_frame, window_orientation
from demoreel.pipeline.clean.smooth import SmoothStats, offset_and_smooth
from demoreel.pipeline.clean.stage import CleanOutput, CleanTakeStats, clean_take
from demoreel.pipeline.clean.windows import (
    COSINE,
    KEPT,
    OTHER_BODY,
    TRACKING_STATE,
    UNDEFINED,
    VERDICTS,
    CleanStats,
    WindowedArm,
    clean_windows,
    cosine_keep,
    histograms,
    record_verdicts,
)

__all__ = [
    "COSINE",
    "KEPT",
    "OTHER_BODY",
    "TRACKING_STATE",
    "UNDEFINED",
    "VERDICTS",
    "Accuracy",
    "ArmRecords",
    "CleanOutput",
    "CleanStats",
    "CleanTakeStats",
    "FrameStats",
    "OrientationStats",
    "SmoothStats",
    "TakeError",
    "WindowOrientation",
    "WindowedArm",
    "accuracy",
    "arm_in_robot_frame",
    "camera_to_robot",
    "clean_take",
    "clean_windows",
    "cosine_keep",
    "hand_frame",
    "histograms",
    "offset_and_smooth",
    "orientation_steps_deg",
    "record_verdicts",
    "robot_to_camera",
    "slerp_at",
    "truth_at",
    "window_orientation",
]
