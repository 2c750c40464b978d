"""A task file, ``NAME.task.mcap``: what ``demoreel learn`` made of many takes of one label and
what ``demoreel plan`` added to it, as arrays and as a file.

- :mod:`~demoreel.pipeline.taskfile.contents` the arrays (:class:`Task`, :class:`ProMP`, ...)
- :mod:`~demoreel.pipeline.taskfile.topics` the channel names and the metadata record
- :mod:`~demoreel.pipeline.taskfile.codec` one CDR encoder and decoder per own message type
- :mod:`~demoreel.pipeline.taskfile.file` :func:`read_task`, :func:`write_task`, the verdicts
"""

from demoreel.pipeline.taskfile.contents import (
    TASK_COLUMNS,
    PlanBand,
    Pose,
    ProMP,
    Task,
    TaskModel,
    TaskTake,
    TaskVerdict,
)
from demoreel.pipeline.taskfile.file import check_task_name, read_task, read_task_verdicts, task_provenance, write_task

__all__ = [
    "TASK_COLUMNS",
    "PlanBand",
    "Pose",
    "ProMP",
    "Task",
    "TaskModel",
    "TaskTake",
    "TaskVerdict",
    "check_task_name",
    "read_task",
    "read_task_verdicts",
    "task_provenance",
    "write_task",
]
