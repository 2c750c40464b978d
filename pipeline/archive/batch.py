"""One task of an archive run: a batch of takes processed together (one IK solve), and how
an archive's takes are cut into batches.

:func:`process_batch` is what a worker runs, local or on Dask (a function of a package
module, as Dask workers import tasks by module). Faults stay with their take: a take that
cannot be read, is not a take, or that a stage rejects is a ``failed`` row with the error's
text, and the batch goes on without it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from demoreel.pipeline.archive.table import ERROR, FAILED, PROCESSED, UP_TO_DATE, TakeRow, Timing
from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.derived import code_version, read_provenance
from demoreel.pipeline.runner import ProcessResult, process_takes
from demoreel.pipeline.summary import TakeSummary
from demoreel.schemas.errors import InputError

BATCH_BYTES = 256 << 20  # at most this much take file per task, so long takes fit in memory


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


def failed_row(t: BatchTake, status: str, error: str, config: PipelineConfig) -> TakeRow:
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
                rows[culprit.take] = failed_row(culprit, FAILED, str(err), config)
                todo.remove(culprit)
                continue
            if len(todo) == 1:  # an error about another file: its output, say
                rows[todo[0].take] = failed_row(todo[0], ERROR, str(err), config)
                break
        except Exception as err:
            if len(todo) == 1:
                rows[todo[0].take] = failed_row(todo[0], ERROR, f"{err.__class__.__name__}: {err}", config)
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
    out: list[range]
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
