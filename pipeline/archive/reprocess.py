"""Archive reprocessing: find the takes, leave the up-to-date ones alone, process the others in
batches on a local process pool or a Dask cluster, and tabulate every take.

:func:`reprocess` is the whole job, in this order:

1. :func:`find_takes`: every ``*.mcap`` that is not ``*.derived.mcap`` under the folders
   (recursively), glob patterns and files given, each with its derived file (beside it, or
   under ``out_dir`` in the same sub-folders as under the argument it was found by);
2. per take, from the take's sha256 and the last summary in the same place: carried over (its
   derived file is up to date and the last summary has its row, or it failed last time with
   the same bytes, config and code), to summarise (its derived file is up to date but the last
   summary lacks its row) or to process;
3. the takes to process and to summarise, cut into batches (:func:`plan_batches`: at most
   ``batch`` takes and :data:`BATCH_BYTES` each, a multiple of the workers so none idles),
   each one task, :func:`process_batch`, which runs
   :func:`~demoreel.pipeline.runner.process_takes` on it: the IK of a batch is one solve;
4. ``summary.parquet`` and ``summary.csv`` (:mod:`demoreel.pipeline.archive.table`), then
   :func:`archive_report`: ``report.html`` beside them, the quality report of every take
   (:mod:`demoreel.replay.report.html`), left alone when it is already the report of exactly
   these files.

Faults stay with their take: a take that cannot be read, is not a take, or that a stage
rejects is a ``failed`` row with the error's text and the batch goes on without it. A derived
file only ever appears whole (temporary name, then rename), so a killed run leaves none half
written; the next run removes the temporary files of processes that no longer exist, skips
what the killed run finished (the provenance check) and processes the rest.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import socket
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from demoreel.pipeline.archive.table import (
    ERROR,
    FAILED,
    PROCESSED,
    STATUSES,
    UP_TO_DATE,
    TakeRow,
    Timing,
    read_summary,
    write_summary,
)
from demoreel.pipeline.config import PipelineConfig, ReportConfig
from demoreel.pipeline.derived.file import derived_path_for, read_provenance
from demoreel.pipeline.derived.provenance import code_version, is_up_to_date
from demoreel.pipeline.runner import ProcessResult, process_takes
from demoreel.pipeline.summary import TakeSummary
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import (
    DERIVED,
    REPORT,
    SUMMARY,
    check_distinct,
    check_output,
    made_output_folder,
    remove_stale_temps,
)
from demoreel.schemas.take import sha256_file

if TYPE_CHECKING:
    from demoreel.pipeline.archive.pool import DaskPool, LocalPool

DEFAULT_BATCH = 50  # takes per task: the IK of 50 takes in one solve is ~8x faster than take by take
BATCH_BYTES = 256 << 20  # and at most this much take file per task, so long takes fit in memory
SUMMARY_NAMES = ("summary.parquet", "summary.csv")
REPORT_NAME = "report.html"  # the archive report, beside the summary
_GLOB = re.compile(r"[*?[]")


@dataclass(frozen=True)
class ArchiveTake:
    """A take found by :func:`find_takes`: absolute paths of the take and its derived file."""

    take: Path
    derived: Path


def _is_take_name(path: Path) -> bool:
    return path.name.endswith(".mcap") and not path.name.endswith(".derived.mcap") and not path.name.startswith(".")


def _walk(folder: Path) -> Iterable[Path]:
    """Take files under ``folder``, recursively, hidden files and folders left out."""
    for parent, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for f in sorted(files):
            if _is_take_name(Path(f)):
                yield Path(parent, f)


def _root(arg: str) -> Path:
    """The folder an argument is rooted at: itself, a glob's part before its first wildcard,
    a file's own folder."""
    p = Path(arg)
    if _GLOB.search(arg):
        fixed = next(i for i, part in enumerate(p.parts) if _GLOB.search(part))
        return Path(*p.parts[:fixed]) if fixed else Path(".")
    return p if p.is_dir() else p.parent


def _expand(arg: str) -> list[Path]:
    """The takes an argument names; ``InputError`` when none."""
    p = Path(arg)
    if _GLOB.search(arg):
        import glob

        found: list[Path] = []
        for m in sorted(glob.glob(arg, recursive=True)):
            q = Path(m)
            found.extend(_walk(q) if q.is_dir() else [q] if _is_take_name(q) else [])
        if not found:
            raise InputError(arg, "", "matches no take (*.mcap that is not *.derived.mcap)")
        return found
    if p.is_dir():
        found = list(_walk(p))
        if not found:
            raise InputError(p, "", "holds no take (*.mcap that is not *.derived.mcap)")
        return found
    if not p.exists():
        raise InputError(p, "", "no such file or folder")
    if not _is_take_name(p):
        raise InputError(p, "", "not a take file name (*.mcap that is not *.derived.mcap)")
    return [p]


def find_takes(inputs: Sequence[str | Path], out_dir: str | Path | None = None) -> list[ArchiveTake]:
    """The takes named by folders (searched recursively), glob patterns (``**`` recursive) and
    files, each once, sorted by path, with their derived files.

    A derived file is ``NAME.derived.mcap`` beside its take, or with ``out_dir`` in the same
    sub-folder of ``out_dir`` as the take is of the folder it was found under (a glob's folder
    is the part before its first wildcard; a file's, the one it is in). An argument naming no
    take, and two takes whose derived files would share a path, are an ``InputError``.
    """
    found: dict[Path, Path] = {}
    for arg in inputs:
        root = _root(str(arg)).resolve()
        for t in _expand(str(arg)):
            take = t.resolve()
            if take in found:
                continue
            if out_dir is None:
                found[take] = derived_path_for(take)
            else:
                sub = take.parent.relative_to(root) if take.parent.is_relative_to(root) else Path()
                found[take] = derived_path_for(take, Path(out_dir).resolve() / sub)
    takes = [ArchiveTake(t, d) for t, d in sorted(found.items())]
    check_distinct(t.derived for t in takes)
    return takes


def summary_folder(inputs: Sequence[str | Path], out_dir: str | Path | None) -> Path:
    """Where the summary goes: ``out_dir``, else the deepest folder holding every argument's
    root folder (the one folder given, or the folder above several)."""
    if out_dir is not None:
        return Path(out_dir).resolve()
    roots = [_root(str(a)).resolve() for a in inputs]
    return Path(os.path.commonpath(roots))


# ------------------------------------------------------------------------------ the task


@dataclass(frozen=True)
class BatchTake:
    """One take of a task: paths as strings (workers elsewhere see the same shared paths)."""

    take: str
    derived: str
    sha256: str


@dataclass(frozen=True)
class Batch:
    """One task: takes processed together (one IK solve), the config, and ``force``."""

    index: int
    takes: tuple[BatchTake, ...]
    config: PipelineConfig
    force: bool


def _rejection(result: ProcessResult) -> str | None:
    """Why a processed take is of no use (no pose to retarget, or IK solved none), as an error
    line naming the take and the channel; None when it is fine."""
    s: TakeSummary = result.summary
    if s.windows_without_pose == s.windows:
        return str(InputError(result.take, "/clean/pose", f"no window has a pose (all {s.windows} discarded or empty)"))
    ik = s.ik
    if ik is not None and ik.poses and not ik.solved:
        why = ", ".join(f"{reason} {n}" for reason, n in sorted(ik.failures.items()))
        return str(InputError(result.take, "/ik/status", f"IK solved none of the {ik.poses} poses ({why})"))
    return None


def _row(result: ProcessResult, sha256: str) -> TakeRow:
    error = _rejection(result)
    status = FAILED if error else UP_TO_DATE if result.skipped else PROCESSED
    prov = read_provenance(result.derived)
    provenance = {k: prov.get(k) for k in ("input_sha256", "config_sha256", "code_version", "made_at")}
    provenance["input_sha256"] = provenance["input_sha256"] or sha256
    return TakeRow(str(result.take), str(result.derived), status, error, result.summary.row(), provenance)


def _failed(t: BatchTake, status: str, error: str, config: PipelineConfig) -> TakeRow:
    prov = {"input_sha256": t.sha256, "config_sha256": config.sha256(), "code_version": code_version()}
    return TakeRow(t.take, t.derived, status, " ".join(error.split()), None, prov)


def _process_isolated(takes: list[BatchTake], config: PipelineConfig, force: bool) -> dict[str, TakeRow]:
    """Rows of ``takes`` processed together; a take whose error stops the batch is taken out
    (a ``failed`` row) and the rest run again. An unexpected exception (no take named) splits
    the batch into single takes, so only the take that raises it gets an ``error`` row."""
    rows: dict[str, TakeRow] = {}
    todo = list(takes)
    while todo:
        try:
            results = process_takes(
                [t.take for t in todo],
                config,
                derived_paths=[t.derived for t in todo],
                force=force,
                batch=len(todo),
            )
        except InputError as err:
            culprit = next((t for t in todo if Path(err.path) == Path(t.take)), None)
            if culprit is not None:
                rows[culprit.take] = _failed(culprit, FAILED, str(err), config)
                todo.remove(culprit)
                continue
            if len(todo) == 1:  # an error about another file: its output, say
                rows[todo[0].take] = _failed(todo[0], ERROR, str(err), config)
                break
        except Exception as err:
            if len(todo) == 1:
                rows[todo[0].take] = _failed(todo[0], ERROR, f"{err.__class__.__name__}: {err}", config)
                break
        else:
            rows.update({str(r.take): _row(r, t.sha256) for r, t in zip(results, todo, strict=True)})
            break
        for t in todo:  # an error naming no take of several: find it take by take
            rows.update(_process_isolated([t], config, force))
        break
    return rows


def process_batch(batch: Batch) -> tuple[TakeRow, ...]:
    """The task a worker runs (local or Dask, so it lives in a package module): process
    ``batch`` and return one row per take, in its order, with the task's timing."""
    t0, c0 = time.perf_counter(), time.process_time()
    rows = _process_isolated(list(batch.takes), batch.config, batch.force)
    timing = Timing(
        worker=f"{socket.gethostname()}:{os.getpid()}",
        batch=batch.index,
        batch_takes=len(batch.takes),
        batch_wall_s=time.perf_counter() - t0,
        batch_cpu_s=time.process_time() - c0,
    )
    return tuple(dataclasses.replace(rows[t.take], timing=timing) for t in batch.takes)


def plan_batches(sizes: Sequence[int], workers: int, batch: int, max_bytes: int = BATCH_BYTES) -> list[range]:
    """Cut takes (their file ``sizes`` in bytes, in order) into consecutive batches.

    As few batches as keep every worker busy with batches of at most ``batch`` takes: a
    multiple of ``workers``, with about equal bytes each (work is about proportional to a
    take's length), and none over ``max_bytes`` unless it is one take.
    """
    n = len(sizes)
    if not n:
        return []
    workers, batch = max(1, workers), max(1, batch)
    total = max(sum(sizes), 1)
    k = workers * math.ceil(n / (workers * batch))
    k = max(k, math.ceil(total / max_bytes))
    out, start, acc, left = [], 0, 0, total
    for i, s in enumerate(sizes):
        # a batch is full with its share of the bytes still to place: one giant take does not
        # squeeze the batches after it
        has_share = acc * (k - len(out)) >= left
        if i > start and (i - start >= batch or acc + s > max_bytes or has_share):
            out.append(range(start, i))
            start, left, acc = i, left - acc, 0
        acc += s
    out.append(range(start, n))
    return out


# ------------------------------------------------------------------------------ the run


@dataclass(frozen=True)
class ArchiveRun:
    """What :func:`reprocess` did.

    Attributes
    ----------
    rows : one per take, sorted by take path
    summary_parquet, summary_csv : the summary files written
    report : the archive report (:func:`archive_report`), None when the report code cannot
        be imported
    report_up_to_date : the report was already that of these files and was left alone
    report_wall_s : seconds spent on the report (reading every take again, or finding it current)
    wall_s : the whole run, seconds (the report included)
    workers : worker processes (local) or worker threads of the cluster; 0 when nothing ran
    scheduler : the Dask scheduler's address, None for the local pool
    """

    rows: tuple[TakeRow, ...]
    summary_parquet: Path
    summary_csv: Path
    report: Path | None
    wall_s: float
    workers: int
    scheduler: str | None
    report_up_to_date: bool = False
    report_wall_s: float = 0.0

    def counts(self) -> dict[str, int]:
        """Takes per status, every status listed."""
        return {s: sum(r.status == s for r in self.rows) for s in STATUSES}

    @property
    def ok(self) -> bool:
        """No take failed and none was lost."""
        return all(r.status in (PROCESSED, UP_TO_DATE) for r in self.rows)


def report_path(run: ArchiveRun) -> Path:
    """Where the archive report of ``run`` goes: ``report.html`` beside its summary."""
    return run.summary_parquet.with_name(REPORT_NAME)


def archive_report(
    run: ArchiveRun, config: ReportConfig, on_take: Callable[[object], None] | None = None
) -> ArchiveRun:
    """``run`` with its archive report: the quality report of every take of the run (each row's
    take and derived file; a failed or lost take's row error shows in its section) written to
    :func:`report_path` with the ``[report]`` thresholds of ``config``. A report there that was
    made from exactly these files, errors, thresholds and code (its head records their digest,
    :func:`~demoreel.replay.report.html.report_is_current`) is left alone, so a rerun with
    nothing changed costs a stat per file. Without the report code (an install without
    ``demoreel.replay``) nothing is written and ``report`` stays None. ``on_take`` is called
    with each take's report as it is read (a progress bar)."""
    try:
        from demoreel.replay.report.html import report_is_current, write_report
    except ImportError:
        return run
    out = report_path(run)
    takes = [(Path(r.take), Path(r.derived)) for r in run.rows]
    errors = {Path(r.take): r.error for r in run.rows if r.error}
    if report_is_current(out, takes, config, errors):
        return dataclasses.replace(run, report=out, report_up_to_date=True)
    write_report(out, takes, config, errors=errors, on_take=on_take)
    return dataclasses.replace(run, report=out)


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


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


Pending = list[tuple[BatchTake, int]]  # takes to run, with their file sizes


def _classify(
    takes: list[ArchiveTake], previous: dict[str, TakeRow], config: PipelineConfig, force: bool
) -> tuple[dict[str, TakeRow], Pending, Pending]:
    """Rows decided without running anything (carried over, or an output or read error), the
    takes to process and the up-to-date takes to summarise."""
    rows: dict[str, TakeRow] = {}
    to_process: Pending = []
    to_summarise: Pending = []
    for t in takes:
        bt = BatchTake(str(t.take), str(t.derived), "")
        try:
            sha = sha256_file(t.take)
            bt = dataclasses.replace(bt, sha256=sha)
            row = _carried(previous.get(bt.take), t, sha, config)
            if row is None:
                if not force and is_up_to_date(t.take, t.derived, config, sha):
                    to_summarise.append((bt, t.take.stat().st_size))
                    continue
                # its own take; any other take there is refused as a take (a look per take, not per pair)
                check_output(t.derived, DERIVED, inputs=[t.take], replace=True)
                to_process.append((bt, t.take.stat().st_size))
                continue
        except InputError as err:  # the derived path holds a take or another kind of file
            row = _failed(bt, ERROR, str(err), config)
        except OSError as err:
            row = _failed(bt, FAILED, str(InputError(t.take, "", f"cannot be read ({err.strerror})")), config)
        rows[row.take] = row
    return rows, to_process, to_summarise


def _cut(pending: Pending, workers: int, batch: int) -> list[tuple[BatchTake, ...]]:
    return [tuple(pending[i][0] for i in r) for r in plan_batches([size for _, size in pending], workers, batch)]


def _run_batches(
    pool: LocalPool | DaskPool,
    to_process: Pending,
    to_summarise: Pending,
    config: PipelineConfig,
    force: bool,
    batch: int,
    on_rows: Callable[[tuple[TakeRow, ...]], None],
) -> None:
    """Run the takes on ``pool`` in batches; ``on_rows`` gets each batch's rows as it ends."""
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
        on_rows(batch_rows)

    def lost(i: int, why: str) -> None:
        on_rows(tuple(_failed(bt, ERROR, f"not processed: {why}", config) for bt in batches[i].takes))

    pool.run(process_batch, batches, done, lost)


def reprocess(
    inputs: Sequence[str | Path],
    config: PipelineConfig,
    *,
    out_dir: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    batch: int = DEFAULT_BATCH,
    on_rows: Callable[[Sequence[TakeRow], int], None] | None = None,
    on_report: Callable[[int, int], None] | None = None,
) -> ArchiveRun:
    """Reprocess an archive of takes (see the module docstring for the steps).

    Parameters
    ----------
    inputs : folders, glob patterns and take files
    config : the stage config every take is processed with
    out_dir : where derived files (in the takes' sub-folders) and the summary go; default:
        derived files beside the takes, the summary in :func:`summary_folder`
    workers : local worker processes (default :func:`default_workers`); ignored with
        ``scheduler``
    scheduler : address of a Dask distributed scheduler whose workers see the same files
    force : process every take, up to date or not
    batch : at most this many takes per task
    on_rows : called with rows as they are decided, and the number of takes (a progress bar)
    on_report : called with the takes reported so far and the number of takes while the archive
        report is written (not when it is up to date)

    Returns
    -------
    :class:`ArchiveRun`; ``InputError`` (before any work) for arguments naming no take, two
    takes sharing a derived file, a summary or report path held by another kind of file, or a
    scheduler that does not answer. A failure leaves no empty folder of its own making.
    """
    t0 = time.perf_counter()
    with made_output_folder(out_dir):  # made when missing; its own parent must exist
        takes = find_takes(inputs, out_dir)
        for folder in {t.derived.parent for t in takes} - {t.take.parent for t in takes}:
            folder.mkdir(parents=True, exist_ok=True)  # the takes' sub-folders, mirrored under --out
        folder = summary_folder(inputs, out_dir)
        parquet, csv_path = (folder / name for name in SUMMARY_NAMES)
        report = folder / REPORT_NAME
        take_paths = [t.take for t in takes]
        for p in (parquet, csv_path):
            check_output(p, SUMMARY, inputs=take_paths, replace=True, hint="remove it or choose another --out")
        check_output(report, REPORT, inputs=take_paths, replace=True, hint="remove it or choose another --out")
        previous = {} if force else _previous(parquet)
        remove_stale_temps(*(t.derived for t in takes), parquet, csv_path, report)
        emit = on_rows or (lambda rows, total: None)

        rows, to_process, to_summarise = _classify(takes, previous, config, force)
        emit(list(rows.values()), len(takes))
        workers_used = 0
        if to_process or to_summarise:
            from demoreel.pipeline.archive.pool import DaskPool, LocalPool

            with DaskPool(scheduler) if scheduler else LocalPool(workers or default_workers()) as pool:
                workers_used = pool.workers

                def ended(batch_rows: tuple[TakeRow, ...]) -> None:
                    rows.update((r.take, r) for r in batch_rows)
                    emit(batch_rows, len(takes))

                _run_batches(pool, to_process, to_summarise, config, force, batch, ended)
        ordered = tuple(rows[str(t.take)] for t in takes)
        metadata = {"config": config.to_json(), "code_version": code_version()}
        write_summary(ordered, parquet, csv_path, metadata)
        run = ArchiveRun(ordered, parquet, csv_path, None, 0.0, workers_used, scheduler)
        reported = [0]

        def report_progress(_) -> None:
            reported[0] += 1
            if on_report:
                on_report(reported[0], len(ordered))

        t1 = time.perf_counter()
        run = archive_report(run, config.report, report_progress)
        t2 = time.perf_counter()
        return dataclasses.replace(run, report_wall_s=t2 - t1, wall_s=t2 - t0)
