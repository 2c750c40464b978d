"""The quality report of an archive run: ``report.html`` beside its summary, every take of
the run in it, each failed take's error in its section."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from demoreel.pipeline.archive import ArchiveRun
from demoreel.pipeline.config import ReportConfig
from demoreel.replay.report.take import TakeReport
from demoreel.replay.report.write import report_is_current, write_report


@dataclass(frozen=True)
class ArchiveReport:
    """What :func:`archive_report` did.

    Attributes
    ----------
    path : the report, ``report.html`` beside the run's summary
    up_to_date : it was already the report of exactly these files and was left alone
    wall_s : seconds spent (reading every take again, or finding the report current)
    """

    path: Path
    up_to_date: bool
    wall_s: float


def archive_report(
    run: ArchiveRun, config: ReportConfig, on_take: Callable[[TakeReport], None] | None = None
) -> ArchiveReport:
    """Write the quality report of every take of ``run`` (each row's take and derived file; a
    failed or lost take's row error shows in its section; the task files among the run's
    inputs, ``run.tasks``, their sections and their takes' verdicts) to ``run.report_path``
    with the ``[report]`` thresholds of ``config``.

    A report there that was made from exactly these files, errors, thresholds and code (its
    head records their digest, :func:`~demoreel.replay.report.write.report_is_current`) is left
    alone, so a rerun with nothing changed costs a stat per file. ``on_take`` is called with
    each take's report as it is read (a progress bar).
    """
    t0 = time.perf_counter()
    out = run.report_path
    takes = [(Path(r.take), Path(r.derived)) for r in run.rows]
    errors = {Path(r.take): r.error for r in run.rows if r.error}
    current = report_is_current(out, takes, config, errors, run.tasks)
    if not current:
        write_report(out, takes, config, errors=errors, on_take=on_take, tasks=run.tasks)
    return ArchiveReport(out, current, time.perf_counter() - t0)
