"""Replay: a take and everything derived from it, for a person to look at.

- :mod:`~demoreel.replay.take_view` :func:`~demoreel.replay.take_view.load_view`: a take and
  its derived file as arrays on one time axis, what every replay reads
- :mod:`~demoreel.replay.frame` one frame in full (``demoreel inspect``)
- :mod:`~demoreel.replay.live` the live view of a take being recorded: a bounded queue, the
  cleaning window by window and the IK of the newest pose, into a sink (the Rerun one:
  :mod:`~demoreel.replay.rerun.live`)
- :mod:`~demoreel.replay.rerun` the Rerun recording and viewer
- :mod:`~demoreel.replay.report` HTML quality reports of a take or an archive
"""

__all__ = ["frame", "live", "report", "rerun", "take_view"]
