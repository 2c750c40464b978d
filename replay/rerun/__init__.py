"""A take in Rerun: one recording on the ``time`` timeline, with the take's blueprint.

- :mod:`~demoreel.replay.rerun.robot` Baxter for Rerun: a URDF whose meshes render, the right
  arm's joint transforms
- :mod:`~demoreel.replay.rerun.recording` :func:`build_recording`: skeleton, cleaned poses, the
  arm, DMP plans and series, logged column-wise
- :mod:`~demoreel.replay.rerun.blueprint` the default layout and the timelines
- :mod:`~demoreel.replay.rerun.panel` the `/summary` text panel, formatted from the take's summary
- :mod:`~demoreel.replay.rerun.task` :func:`build_task_recording`: a task's takes on its phase, its
  band, its plans on the arm
- :mod:`~demoreel.replay.rerun.save` :func:`save_rrd`, :func:`save_recording` and the viewer's command
- :mod:`~demoreel.replay.rerun.live` the live view's recording and the viewer it streams to
"""

from demoreel.replay.rerun.blueprint import FRAME, TIME, blueprint
from demoreel.replay.rerun.panel import summary_markdown
from demoreel.replay.rerun.recording import APPLICATION_ID, ViewOptions, build_recording, recording_id_of
from demoreel.replay.rerun.robot import RobotAssets, robot_assets
from demoreel.replay.rerun.save import save_recording, save_rrd, viewer_command
from demoreel.replay.rerun.task import build_task_recording, task_blueprint

__all__ = [
    "APPLICATION_ID",
    "FRAME",
    "TIME",
    "RobotAssets",
    "ViewOptions",
    "blueprint",
    "build_recording",
    "build_task_recording",
    "recording_id_of",
    "robot_assets",
    "save_recording",
    "save_rrd",
    "summary_markdown",
    "task_blueprint",
    "viewer_command",
]
