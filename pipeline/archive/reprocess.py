"""Archive reprocessing: find the takes, leave the up-to-date ones alone, process the others in
batches on a local process pool or a Dask cluster, and tabulate every take.

:func:`reprocess` is the whole job, in this order:

1. :func:`~demoreel.pipeline.archive.find.find_archive`: every ``*.mcap`` that is not
   ``*.derived.mcap`` under the folders (recursively), glob patterns and files given (files
   that are demoreel's outputs passed over and counted), each with its derived file (beside
   it, or under ``out_dir`` in the same sub-folders as under the argument it was found by);
2. per take, its config (:func:`~demoreel.pipeline.runner.take_config`: the command line's,
   else the one its derived file records, else the preset of its label, else the defaults)
   and, from the take's sha256 and the last summary in the same place: carried over (its
   derived file is up to date and the last summary has its row, or it failed last time with
   the same bytes, config and code), to summarise (its derived file is up to date but the last
   summary lacks its row) or to process;
3. the takes to process and to summarise, cut into batches
   (:func:`~demoreel.pipeline.archive.batch.plan_batches`), each one task,
   :func:`~demoreel.pipeline.archive.batch.process_batch`, which runs
   :func:`~demoreel.pipeline.runner.process_takes` on it: the IK of a batch is one solve (of
   the takes of one config); each take's news (a step finished) reaches the parent as it
   happens, so progress moves per take, not per batch;
4. ``summary.parquet`` and ``summary.csv`` (:mod:`demoreel.pipeline.archive.table`), each take's
   task columns filled from the task files (``*.task.mcap``) among the inputs
   (:func:`task_verdicts`).

The archive's quality report (``report.html`` beside the summary) is the replay layer's:
``demoreel reprocess`` writes it after the run with
:func:`demoreel.replay.report.archive_report`.

A derived file only ever appears whole (temporary name, then rename), so a killed run leaves
none half written; the next run removes the temporary files of processes that no longer
exist, skips what the killed run finished (the provenance check) and processes the rest.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from demoreel.pipeline.archive.batch import Batch, BatchTake, failed_row, plan_batches, process_batch
from demoreel.pipeline.archive.find import ArchiveTake, find_archive, find_tasks, summary_folder
from demoreel.pipeline.archive.table import (
    ERROR,
    FAILED,
    PROCESSED,
    STATUSES,
    UP_TO_DATE,
    TakeRow,
    read_summary,
    write_summary,
)
from demoreel.pipeline.config import ConfigRequest, PipelineConfig
from demoreel.pipeline.derived import code_version, is_up_to_date
from demoreel.pipeline.runner import take_config
from demoreel.pipeline.summary import task_columns
from demoreel.pipeline.taskfile.contents import TaskVerdict
from demoreel.pipeline.taskfile.file import read_task_verdicts
from demoreel.schemas.atomic import remove_stale_temps
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import DERIVED, REPORT, SUMMARY, check_output, locked, made_output_folder
from demoreel.schemas.take import sha256_file

if TYPE_CHECKING:
    from demoreel.pipeline.archive.pool import DaskPool, LocalPool

DEFAULT_BATCH = 50  # takes per task: the IK of 50 takes in one solve is ~8x faster than take by take
SUMMARY_NAMES = ("summary.parquet", "summary.csv")
REPORT_NAME = "report.html"  # the archive report, beside the summary


@dataclass(frozen=True)
class ArchiveRun:
    """What :func:`reprocess` did.

    Attributes
    ----------
    rows : one per take, sorted by take path
    summary_parquet, summary_csv : the summary files
    wall_s : the whole run, seconds
    workers : worker processes (local) or worker threads of the cluster; 0 when nothing ran
    scheduler : the Dask scheduler's address, None for the local pool
    tasks : the task files found among the inputs, whose verdicts the rows show
    summary_written : False when the summary already held exactly these rows and was left alone
    skipped : demoreel's outputs named among the arguments and passed over, by kind
    """

    rows: tuple[TakeRow, ...]
    summary_parquet: Path
    summary_csv: Path
    wall_s: float
    workers: int
    scheduler: str | None
    tasks: tuple[Path, ...] = ()
    summary_written: bool = True
    skipped: Mapping[str, int] = dataclasses.field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        """Takes per status, every status listed."""
        return {s: sum(r.status == s for r in self.rows) for s in STATUSES}

    @property
    def ok(self) -> bool:
        """No take failed, none was lost and none kept its old derived file."""
        return all(r.status in (PROCESSED, UP_TO_DATE) for r in self.rows)

    @property
    def report_path(self) -> Path:
        """Where the archive's report goes: ``report.html`` beside its summary (checked for
        writing before the run, as the summary is)."""
        return self.summary_parquet.with_name(REPORT_NAME)


@dataclass(frozen=True)
class ArchiveProgress:
    """Where a run is, for a progress bar: ``phase`` (:data:`CHECKING` the takes' digests and
    derived files, :data:`PROCESSING` them on the pool), ``done`` of ``total`` takes in the
    phase (fractions while processing: a take counts in equal parts as it finishes each step
    and is written), and the ``take`` and ``step`` the news is about."""

    phase: str
    done: float
    total: int
    take: str = ""
    step: str = ""


CHECKING, PROCESSING = "checking", "processing"
OnProgress = Callable[[ArchiveProgress], None]


class _Tally:
    """Each running take's share of its work done, summed: news from the workers (on the
    client's thread for Dask, hence the lock) moves it, a take counts once."""

    def __init__(self, total: int, emit: OnProgress) -> None:
        self.total, self.emit = total, emit
        self.shares: dict[str, float] = {}
        self.done = 0.0
        self.lock = threading.Lock()

    def news(self, take: str, step: str, share: float) -> None:
        with self.lock:
            before = self.shares.get(take, 0.0)
            if share <= before:
                return
            self.shares[take] = share
            self.done += share - before
            progress = ArchiveProgress(PROCESSING, self.done, self.total, take, step)
        self.emit(progress)


def _previous(parquet: Path) -> dict[str, TakeRow]:
    """The last run's rows by take; nothing when there is no summary or it cannot be used (it
    is rebuilt from the files)."""
    if not parquet.is_file():
        return {}
    try:
        return {r.take: r for r in read_summary(parquet)}
    except InputError:
        return {}


def _carried(prev: TakeRow | None, t: ArchiveTake, sha256: str, config: PipelineConfig) -> TakeRow | None:
    """The last run's row, as this run's, when nothing it depends on changed; else None."""
    if prev is None or prev.derived != str(t.derived) or prev.status not in (PROCESSED, UP_TO_DATE, FAILED):
        return None
    p = prev.provenance
    if (p.get("input_sha256"), p.get("config_sha256"), p.get("code_version")) != (
        sha256,
        config.sha256(),
        code_version(),
    ):
        return None
    if prev.status == FAILED and p.get("made_at") is None:
        return dataclasses.replace(prev, timing=None)  # failed before any derived file: same bytes, same failure
    if not is_up_to_date(t.take, t.derived, config, sha256):
        return None
    return dataclasses.replace(prev, status=FAILED if prev.error else UP_TO_DATE, timing=None)


def _unchanged(previous: dict[str, TakeRow], rows: tuple[TakeRow, ...], csv_path: Path) -> bool:
    """Whether the summary on disk already holds exactly ``rows`` (a rerun that changed
    nothing rewrites no file: writing 200 rows' Parquet cost 0.8 s of a 2 s rerun). Its config
    and code are the rows' own: a row is carried over only when they match."""
    return csv_path.is_file() and len(previous) == len(rows) and all(previous.get(r.take) == r for r in rows)


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


Pending = list[tuple[BatchTake, int]]  # takes to run, with their file sizes


def _classify(
    takes: list[ArchiveTake],
    previous: dict[str, TakeRow],
    config: PipelineConfig | ConfigRequest,
    force: bool,
    emit: OnProgress,
) -> tuple[dict[str, TakeRow], Pending, Pending]:
    """Rows decided without running anything (carried over, or an output or read error), the
    takes to process and the up-to-date takes to summarise; each take's config decided."""
    rows: dict[str, TakeRow] = {}
    to_process: Pending = []
    to_summarise: Pending = []
    for n, t in enumerate(takes):
        emit(ArchiveProgress(CHECKING, n, len(takes), str(t.take)))
        bt = BatchTake(str(t.take), str(t.derived), "")
        try:
            sha = sha256_file(t.take)
            chosen = take_config(config, t.take, t.derived)
            bt = dataclasses.replace(bt, sha256=sha, config_sha256=chosen.config.sha256(), config_origin=chosen.origin)
            row = _carried(previous.get(bt.take), t, sha, chosen.config)
            if row is None:
                if not force and is_up_to_date(t.take, t.derived, chosen.config, sha):
                    to_summarise.append((bt, t.take.stat().st_size))
                    continue
                # its own take; any other take there is refused as a take (a look per take, not per pair)
                check_output(t.derived, DERIVED, inputs=[t.take], replace=True, made_from=sha, take=t.take)
                to_process.append((bt, t.take.stat().st_size))
                continue
        except InputError as err:  # the derived path holds a take or another kind of file
            row = failed_row(bt, ERROR, str(err), config)
        except OSError as err:
            row = failed_row(bt, FAILED, str(InputError(t.take, "", f"cannot be read ({err.strerror})")), config)
        rows[row.take] = dataclasses.replace(row, config_origin=bt.config_origin or row.config_origin)
    return rows, to_process, to_summarise


def _cut(pending: Pending, workers: int, batch: int) -> list[tuple[BatchTake, ...]]:
    return [tuple(pending[i][0] for i in r) for r in plan_batches([size for _, size in pending], workers, batch)]


def _run_batches(
    pool: LocalPool | DaskPool,
    to_process: Pending,
    to_summarise: Pending,
    config: PipelineConfig | ConfigRequest,
    force: bool,
    batch: int,
    on_rows: Callable[[tuple[TakeRow, ...]], None],
    tally: _Tally,
) -> None:
    """Run the takes on ``pool`` in batches; ``on_rows`` gets each batch's rows as it ends,
    ``tally`` each take's news as it comes."""
    process, summarise = (_cut(pending, pool.workers, batch) for pending in (to_process, to_summarise))
    batches = [Batch(i, ts, config, force) for i, ts in enumerate(process)]
    batches += [Batch(len(process) + i, ts, config, False) for i, ts in enumerate(summarise)]

    def done(i: int, batch_rows: tuple[TakeRow, ...]) -> None:
        if i < len(process):  # up to date here: an earlier try of this run wrote it, then its worker died
            batch_rows = tuple(
                dataclasses.replace(r, status=PROCESSED) if r.status == UP_TO_DATE else r for r in batch_rows
            )
        else:  # summarised only: no work was done on these takes
            batch_rows = tuple(dataclasses.replace(r, timing=None) for r in batch_rows)
        for r in batch_rows:
            tally.news(r.take, "done", 1.0)
        on_rows(batch_rows)

    def lost(i: int, why: str) -> None:
        batch_rows = tuple(failed_row(bt, ERROR, f"not processed: {why}", config) for bt in batches[i].takes)
        for r in batch_rows:
            tally.news(r.take, "lost", 1.0)
        on_rows(batch_rows)

    pool.run(process_batch, batches, done, lost, on_progress=lambda i, news: tally.news(*news))


def derive(
    takes: Sequence[ArchiveTake],
    config: PipelineConfig | ConfigRequest,
    *,
    previous: dict[str, TakeRow] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    batch: int = DEFAULT_BATCH,
    on_rows: Callable[[Sequence[TakeRow], int], None] | None = None,
    on_progress: OnProgress | None = None,
) -> tuple[dict[str, TakeRow], int]:
    """Steps 2 and 3 of :func:`reprocess` for takes already found: each take's row by its path
    (carried over from ``previous``, the last summary's rows, when nothing changed; summarised
    when its derived file is up to date; else processed on the pool) and the workers used (0
    when nothing ran). ``config`` is one for every take or a ``ConfigRequest`` decided per
    take; ``on_progress`` as for :func:`reprocess`. ``demoreel learn`` runs or reuses its
    takes' derived files with it."""
    emit = on_rows or (lambda rows, total: None)
    news = on_progress or (lambda progress: None)
    rows, to_process, to_summarise = _classify(list(takes), previous or {}, config, force, news)
    emit(list(rows.values()), len(takes))
    tally = _Tally(len(to_process) + len(to_summarise), news)
    workers_used = 0
    if to_process or to_summarise:
        from demoreel.pipeline.archive.pool import DaskPool, LocalPool

        with DaskPool(scheduler) if scheduler else LocalPool(workers or default_workers()) as pool:
            workers_used = pool.workers

            def ended(batch_rows: tuple[TakeRow, ...]) -> None:
                rows.update((r.take, r) for r in batch_rows)
                emit(batch_rows, len(takes))

            _run_batches(pool, to_process, to_summarise, config, force, batch, ended, tally)
    return rows, workers_used


def reprocess(
    inputs: Sequence[str | Path],
    config: PipelineConfig | ConfigRequest,
    *,
    out_dir: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    batch: int = DEFAULT_BATCH,
    on_rows: Callable[[Sequence[TakeRow], int], None] | None = None,
    on_progress: OnProgress | None = None,
) -> ArchiveRun:
    """Reprocess an archive of takes (see the module docstring for the steps).

    Parameters
    ----------
    inputs : folders, glob patterns and take files
    config : the stage config every take is processed with, or the command line's
        :class:`~demoreel.pipeline.config.ConfigRequest`, decided per take
    out_dir : where derived files (in the takes' sub-folders) and the summary go; default:
        derived files beside the takes, the summary in :func:`summary_folder`
    workers : local worker processes (default :func:`default_workers`); ignored with
        ``scheduler``
    scheduler : address of a Dask distributed scheduler whose workers see the same files
    force : process every take, up to date or not, and replace derived files even with worse
        results
    batch : at most this many takes per task
    on_rows : called with rows as they are decided, and the number of takes
    on_progress : called with an :class:`ArchiveProgress` as each take is checked and as each
        running take finishes a step (a progress bar)

    Returns
    -------
    :class:`ArchiveRun`; ``InputError`` (before any work) for arguments naming no take, two
    takes sharing a derived file, a summary or report path (:attr:`ArchiveRun.report_path`) held
    by another kind of file, or a scheduler that does not answer. A failure leaves no empty folder of its own making.
    """
    t0 = time.perf_counter()
    with made_output_folder(out_dir):  # made when missing; its own parent must exist
        found = find_archive(inputs, out_dir)
        takes = found.takes
        for folder in {t.derived.parent for t in takes} - {t.take.parent for t in takes}:
            folder.mkdir(parents=True, exist_ok=True)  # the takes' sub-folders, mirrored under --out
        folder = summary_folder(found.named, out_dir)
        parquet, csv_path = (folder / name for name in SUMMARY_NAMES)
        report = folder / REPORT_NAME
        take_paths = [t.take for t in takes]
        for p in (parquet, csv_path):
            check_output(p, SUMMARY, inputs=take_paths, replace=True, hint="remove it or choose another --out")
        check_output(report, REPORT, inputs=take_paths, replace=True, hint="remove it or choose another --out")
        # one run at a time on an archive: a second would read the summary this one is
        # about to replace, and each would write it without the other's rows
        with locked(parquet, "being reprocessed"):
            previous = {} if force else _previous(parquet)
            remove_stale_temps(*(t.derived for t in takes), parquet, csv_path, report)
            rows, workers_used = derive(
                takes,
                config,
                previous=previous,
                workers=workers,
                scheduler=scheduler,
                force=force,
                batch=batch,
                on_rows=on_rows,
                on_progress=on_progress,
            )
            tasks = tuple(find_tasks(inputs))
            ordered = with_verdicts(tuple(rows[str(t.take)] for t in takes), task_verdicts(tasks))
            given = config if isinstance(config, PipelineConfig) else config.base_config() if config.given else None
            metadata = {"config": "" if given is None else given.to_json(), "code_version": code_version()}
            written = not _unchanged(previous, ordered, csv_path)
            if written:
                write_summary(ordered, parquet, csv_path, metadata)
            wall_s = time.perf_counter() - t0
            return ArchiveRun(
                ordered, parquet, csv_path, wall_s, workers_used, scheduler, tasks, written, found.skipped
            )


def task_verdicts(tasks: Sequence[Path]) -> dict[str, TaskVerdict]:
    """Every take's verdict in the task files ``tasks``, by the take's sha256 (a take in
    several: the last file's); a task file that cannot be read adds nothing."""
    out: dict[str, TaskVerdict] = {}
    for path in tasks:
        try:
            out.update(read_task_verdicts(path))
        except InputError:
            continue
    return out


def with_verdicts(rows: tuple[TakeRow, ...], verdicts: dict[str, TaskVerdict]) -> tuple[TakeRow, ...]:
    """``rows`` with their task columns set from ``verdicts`` (cleared where a take has none)."""
    out = []
    for r in rows:
        if r.stats is None:
            out.append(r)
            continue
        v = verdicts.get(r.provenance.get("input_sha256") or "")
        out.append(dataclasses.replace(r, stats={**r.stats, **task_columns(v)}))
    return tuple(out)
