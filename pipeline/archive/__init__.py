"""Archives of takes: reprocessing on a local pool or a Dask cluster, and the summary table.

The modules, in the order a run uses them:

- :mod:`~demoreel.pipeline.archive.find` the takes folders, globs and files name, with their
  derived files
- :mod:`~demoreel.pipeline.archive.batch` one task: a batch of takes processed together, and
  how takes are cut into batches
- :mod:`~demoreel.pipeline.archive.pool` where tasks run: :class:`LocalPool` (worker
  processes) or :class:`DaskPool` (a Dask cluster)
- :mod:`~demoreel.pipeline.archive.table` ``summary.parquet`` / ``summary.csv``, one row a take
- :mod:`~demoreel.pipeline.archive.reprocess` :func:`reprocess`, the whole run (and
  :func:`derive`, its classify-and-run step)
- :mod:`~demoreel.pipeline.archive.learn` :func:`learn_archive`: one task from the takes of a
  label (``demoreel learn``), their derived files made or reused by :func:`derive`

The archive's HTML report is the replay layer's (:func:`demoreel.replay.report.archive_report`).
"""

from demoreel.pipeline.archive.batch import BATCH_BYTES, Batch, BatchTake, plan_batches, process_batch
from demoreel.pipeline.archive.find import ArchiveTake, find_takes, find_tasks, summary_folder
from demoreel.pipeline.archive.learn import LearnRun, learn_archive
from demoreel.pipeline.archive.pool import DaskPool, LocalPool, plain_heap
from demoreel.pipeline.archive.reprocess import (
    DEFAULT_BATCH,
    REPORT_NAME,
    SUMMARY_NAMES,
    ArchiveRun,
    default_workers,
    derive,
    reprocess,
)
from demoreel.pipeline.archive.table import (
    ERROR,
    FAILED,
    PROCESSED,
    ROW_COLUMNS,
    STATUSES,
    UP_TO_DATE,
    TakeRow,
    Timing,
    read_summary,
    write_summary,
)

__all__ = [
    "BATCH_BYTES",
    "DEFAULT_BATCH",
    "ERROR",
    "FAILED",
    "PROCESSED",
    "REPORT_NAME",
    "ROW_COLUMNS",
    "STATUSES",
    "SUMMARY_NAMES",
    "UP_TO_DATE",
    "ArchiveRun",
    "ArchiveTake",
    "Batch",
    "BatchTake",
    "DaskPool",
    "LearnRun",
    "LocalPool",
    "TakeRow",
    "Timing",
    "default_workers",
    "derive",
    "find_takes",
    "find_tasks",
    "learn_archive",
    "plain_heap",
    "plan_batches",
    "process_batch",
    "read_summary",
    "reprocess",
    "summary_folder",
    "write_summary",
]
