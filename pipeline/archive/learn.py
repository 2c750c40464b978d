"""``demoreel learn``'s run over an archive: the takes of one label, their derived files run or
reused as :func:`~demoreel.pipeline.archive.reprocess.reprocess` does, one task learned from
them and written as a task file, and, when asked, the held-out evaluation.

:func:`learn_archive` does, in order: find the takes (:func:`find_takes`), keep those whose
``take`` record has the label, process or reuse their derived files on the local pool or a
Dask cluster (:func:`~demoreel.pipeline.archive.reprocess.derive`, the same rows and rules as
``reprocess``), read them (:func:`~demoreel.pipeline.task.learn.take_samples`), learn the task
(:func:`~demoreel.pipeline.task.learn.learn_task`) and write it
(:func:`~demoreel.pipeline.taskfile.file.write_task`, temporary name then rename). A take that
cannot be read, failed, or whose IK failed is an ``InputError`` before anything is written
(``skip_failed`` leaves it out instead); the takes are only read.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from demoreel.pipeline.archive.find import ArchiveTake, find_takes
from demoreel.pipeline.archive.reprocess import DEFAULT_BATCH, derive
from demoreel.pipeline.archive.table import ERROR, FAILED, TakeRow
from demoreel.pipeline.clean.accuracy import truth_at
from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.task.evaluate import Evaluation, leave_one_out
from demoreel.pipeline.task.learn import TakeSamples, TaskStats, learn_task, learner_of, take_samples
from demoreel.pipeline.taskfile.contents import Task
from demoreel.pipeline.taskfile.file import check_task_name, read_task, task_provenance, write_task
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import TASK, check_output, made_output_folder
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import TakeMeta, read_take


@dataclass(frozen=True)
class LearnRun:
    """What :func:`learn_archive` did: the task file and its contents, the learning's
    statistics, each take's archive row, the takes left out (``(take, why)``, with
    ``skip_failed``), the evaluation (None unless asked for) and the run's wall-clock seconds."""

    out: Path
    task: Task
    stats: TaskStats
    rows: tuple[TakeRow, ...]
    skipped: tuple[tuple[Path, str], ...]
    evaluation: Evaluation | None
    wall_s: float


def take_label(path: Path) -> tuple[str, str]:
    """(label, layout) of a take, from its metadata alone; ``InputError`` if it is not a take."""
    contents = read_mcap(path, topics=[])
    if "/skeleton" not in contents.channels:
        raise InputError(path, "", "not a take (no /skeleton channel)")
    try:
        meta = TakeMeta.from_record(contents.metadata.get("take", {}))
    except ValueError as err:
        raise InputError(path, "metadata take", str(err)) from None
    layouts = sorted(k.removeprefix("layout.") for k in contents.metadata if k.startswith("layout."))
    return meta.label, ",".join(layouts)


def truth_joints(samples: Sequence[TakeSamples], config: PipelineConfig) -> list[np.ndarray | None]:
    """Each take's noise-free joints at its demonstration's samples (N, J): its
    ``/ground_truth/pose`` (synthetic takes) with the cleaning's offsets, each pose solved by the
    IK stage's solver from the take's own joints there (so the truth is on the take's branch of
    the arm's inverse kinematics), all in one batch; None for a take without ground truth."""
    import dataclasses

    from demoreel.pipeline.ik import solve_ik_batch  # torch only when something is solved

    targets, seeds, owner = [], [], []
    for i, s in enumerate(samples):
        gt = read_take(s.path).ground_truth
        if gt is None or len(gt) < 2:
            continue
        p, rot = truth_at(gt, s.demo.stamp_ns)
        p = p + np.asarray(config.clean.offsets)
        q = rot.as_quat()
        for k in range(len(p)):
            targets.append((p[k : k + 1], q[k : k + 1]))
            seeds.append(s.demo.values[k])
            owner.append(i)
    out: list[np.ndarray | None] = [None] * len(samples)
    if targets:
        results, _ = solve_ik_batch(targets, dataclasses.replace(config.ik, mode="sequential"), seeds_rad=seeds)
        for i in sorted(set(owner)):
            out[i] = np.stack([r.q_rad[0] for r, o in zip(results, owner, strict=True) if o == i])
    return out


def learn_archive(
    inputs: Sequence[str | Path],
    label: str,
    out: str | Path,
    config: PipelineConfig,
    *,
    out_dir: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    batch: int = DEFAULT_BATCH,
    skip_failed: bool = False,
    evaluate: bool = False,
    on_rows: Callable[[Sequence[TakeRow], int], None] | None = None,
) -> LearnRun:
    """Learn the task of ``label`` from the takes under ``inputs`` into ``out`` (see the module
    docstring); ``out_dir``, ``workers``, ``scheduler``, ``force`` and ``batch`` are
    :func:`~demoreel.pipeline.archive.reprocess.reprocess`'s; ``evaluate``: the held-out
    evaluation too."""
    t0 = time.perf_counter()
    out = check_task_name(out)
    with made_output_folder(out_dir):
        found = find_takes(inputs, out_dir)
        skipped: list[tuple[Path, str]] = []
        mine: list[tuple[ArchiveTake, str]] = []
        for t in found:
            try:
                take_of, layout = take_label(t.take)
            except InputError as err:
                if not skip_failed:
                    raise
                skipped.append((t.take, str(err)))
                continue
            if take_of == label:
                mine.append((t, layout))
        inputs_read = [t.take for t, _ in mine] + [t.derived for t, _ in mine]
        check_output(out, TASK, inputs=inputs_read, replace=True, hint="choose another -o")
        if not mine:
            raise InputError(
                found[0].take.parent if found else Path(str(inputs[0])), "", f"no take is labelled {label!r}"
            )
        for folder in {t.derived.parent for t, _ in mine} - {t.take.parent for t, _ in mine}:
            folder.mkdir(parents=True, exist_ok=True)
        rows, _ = derive(
            [t for t, _ in mine],
            config,
            workers=workers,
            scheduler=scheduler,
            force=force,
            batch=batch,
            on_rows=on_rows,
        )
        samples: list[TakeSamples] = []
        derived_of: list[Path] = []
        dmps = []
        for t, layout in mine:
            row = rows[str(t.take)]
            try:
                if row.status in (FAILED, ERROR):
                    raise _as_error(row)
                derived = read_derived(t.derived)
                sha = row.provenance.get("input_sha256") or ""
                samples.append(take_samples(t.take, sha, layout, derived, config.task.min_solved_fraction))
            except InputError as err:
                if not skip_failed:
                    raise
                skipped.append((t.take, str(err)))
                continue
            derived_of.append(t.derived)
            dmps.append(derived.dmp_model)
        model, takes, stats = learn_task(samples, label, config.task)
        provenance = task_provenance(
            config, label, [(s.path, s.sha256, d) for s, d in zip(samples, derived_of, strict=True)]
        )
        evaluation = None
        if evaluate:
            learner, _ = learner_of(samples, config.task)
            truth = truth_joints(samples, config)
            evaluation = leave_one_out(learner, takes, dmps, config.task.condition_std_rad, truth)
        write_task(out, Task(model=model, takes=takes, provenance=provenance))
        task = read_task(out)  # what the file holds, as every later reader sees it
        rows_of = tuple(rows[str(t.take)] for t, _ in mine)
        return LearnRun(out, task, stats, rows_of, tuple(skipped), evaluation, time.perf_counter() - t0)


def _as_error(row: TakeRow) -> InputError:
    """A failed row's one-line error as an ``InputError`` (its text already names the take)."""
    text = row.error or "could not be processed"
    path, _, rest = text.partition(": ")
    where, sep, what = rest.partition(": ")
    if not sep:
        return InputError(row.take, "", text)
    return InputError(path, where, what)
