"""Batch stages over take arrays, and the runner that writes their derived files.

A stage is a plain function ``(arrays, config) -> (arrays, stats)``; files are read and written
only by the runner (:mod:`~demoreel.pipeline.runner`) and the archive.

- :mod:`~demoreel.pipeline.config` one config dataclass per stage, loaded from one TOML file
  (and its ``presets/``)
- :mod:`~demoreel.pipeline.contents` what the stages make of a take, as arrays
  (:class:`~demoreel.pipeline.contents.Derived`): the contents of a derived file
- :mod:`~demoreel.pipeline.clean` stages 1-6: robot frame, windows, cosine filter, medians,
  orientation, smoothing
- :mod:`~demoreel.pipeline.ik` stage 7: Baxter right-arm inverse kinematics
- :mod:`~demoreel.pipeline.dmp` the DMP stage: learning, planning, experiments, export
- :mod:`~demoreel.pipeline.robot` Baxter's facts, URDF and float64 forward kinematics
- :mod:`~demoreel.pipeline.derived` the derived file: contents, codec, checks, provenance
- :mod:`~demoreel.pipeline.steps` the stages in order, as the runner's steps
- :mod:`~demoreel.pipeline.runner` the I/O edge: read takes, run the steps, write derived files
- :mod:`~demoreel.pipeline.summary` one take's summary, what every table and report formats
- :mod:`~demoreel.pipeline.task` a task learned from many takes of one label: a ProMP over their
  joint trajectories, outlier takes, plans conditioned on new starts and goals, the held-out
  evaluation
- :mod:`~demoreel.pipeline.taskfile` the task file: its arrays, codec, reader and writer
- :mod:`~demoreel.pipeline.archive` archives: reprocessing on a pool or a Dask cluster, and
  learning a task from one
"""

__all__ = [
    "archive",
    "clean",
    "config",
    "contents",
    "derived",
    "dmp",
    "ik",
    "robot",
    "runner",
    "steps",
    "summary",
    "task",
    "taskfile",
]
