"""A take in Rerun: one recording on the ``time`` timeline, with the take's blueprint.

- :mod:`~demoreel.replay.rerun.robot` Baxter for Rerun: a URDF whose meshes render, the right
  arm's joint transforms
- :mod:`~demoreel.replay.rerun.recording` :func:`build_recording`: skeleton, cleaned poses, the
  arm, DMP plans and series, logged column-wise
- :mod:`~demoreel.replay.rerun.blueprint` the default layout and the timelines
- :mod:`~demoreel.replay.rerun.panel` the `/summary` text panel, formatted from the take's summary
- :mod:`~demoreel.replay.rerun.save` :func:`save_rrd` and the viewer's command
- :mod:`~demoreel.replay.rerun.live` the live view's recording and the viewer it streams to
"""

from demoreel.replay.rerun.blueprint import FRAME, TIME, blueprint
from demoreel.replay.rerun.panel import summary_markdown
from demoreel.replay.rerun.recording import APPLICATION_ID, ViewOptions, build_recording, recording_id_of
from demoreel.replay.rerun.robot import RobotAssets, robot_assets
from demoreel.replay.rerun.save import save_rrd, viewer_command

__all__ = [
    "APPLICATION_ID",
    "FRAME",
    "TIME",
    "RobotAssets",
    "ViewOptions",
    "blueprint",
    "build_recording",
    "recording_id_of",
    "robot_assets",
    "save_rrd",
    "summary_markdown",
    "viewer_command",
]
