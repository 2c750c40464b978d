"""The runner, the I/O edge of the pipeline: read takes, run the steps, write derived files.

:func:`process_takes` reads each take, skips it when its derived file is up to date
(:func:`~demoreel.pipeline.derived.provenance.is_up_to_date`), runs the others through
:data:`~demoreel.pipeline.steps.STEPS` a batch at a time, and writes ``NAME.derived.mcap``
with its provenance (temporary name, then rename). The stages, the registry, the provenance
and the summary live in their own modules; this one only moves bytes.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.file import derived_path_for, read_derived, read_plan_status, write_derived
from demoreel.pipeline.derived.provenance import is_up_to_date, provenance
from demoreel.pipeline.steps import run_steps
from demoreel.pipeline.summary import TakeSummary, summarize
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import (
    DERIVED,
    check_distinct,
    check_output,
    check_writable,
    locked,
    made_output_folder,
)
from demoreel.schemas.take import Take, read_take, sha256_file


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_takes` did for one take.

    Attributes
    ----------
    take, derived : the take read and its derived file
    skipped : the derived file was up to date and left alone
    summary : its :class:`~demoreel.pipeline.summary.TakeSummary`, read from the files' arrays
    stats : each step's statistics by step name (``clean``, ``ik``, ...); empty when skipped
    """

    take: Path
    derived: Path
    skipped: bool
    summary: TakeSummary
    stats: dict[str, Any]


def process_takes(
    take_paths: list[str | Path],
    config: PipelineConfig,
    *,
    out_dir: str | Path | None = None,
    derived_paths: Sequence[str | Path] | None = None,
    force: bool = False,
    batch: int = 32,
    on_result: Callable[[ProcessResult], None] | None = None,
) -> list[ProcessResult]:
    """Process takes into their derived files (beside each, or in ``out_dir``, or at
    ``derived_paths``, one per take), in input order.

    Takes go through the steps ``batch`` at a time, so the IK of a whole group is one solve
    (many more poses per second than take by take, the same solutions). An up-to-date derived
    file (same take bytes, config and code) is left alone unless ``force``. The takes are only
    read; each derived file is written under a temporary name, then renamed. ``on_result`` is
    called as each take's result is ready (a progress bar).
    """
    paths = [Path(p) for p in take_paths]
    with made_output_folder(out_dir if derived_paths is None else None):
        results: list[ProcessResult] = []
        outs = plan_outputs(paths, out_dir, derived_paths)

        def done(result: ProcessResult) -> None:
            results.append(result)
            if on_result:
                on_result(result)

        size = max(batch, 1)
        for start in range(0, len(paths), size):
            pending: list[tuple[Path, Path, Take, str]] = []
            for take_path, out in zip(paths[start : start + size], outs[start : start + size], strict=True):
                take = read_take(take_path)
                digest = sha256_file(take_path)  # once: for the up-to-date check and the provenance
                if not force and is_up_to_date(take_path, out, config, digest):
                    done(ProcessResult(take_path, out, True, summarize(take, read_derived(out), config), {}))
                else:
                    pending.append((take_path, out, take, digest))
            if not pending:
                continue
            with contextlib.ExitStack() as held:
                # each derived file is ours from reading the queries in it to writing it: a
                # `demoreel plan` meanwhile would add a query the write then lost
                for _, out, _, _ in pending:
                    held.enter_context(locked(out))
                # Queries `demoreel plan` recorded in the derived files about to be replaced are planned
                # again on the new models, so a config change does not lose them.
                recorded = [_recorded(out) for _, out, _, _ in pending]
                ran = run_steps([t for _, _, t, _ in pending], config)
                ran = _replan(ran, recorded, config)
                for (take_path, out, take, digest), (derived, stats) in zip(pending, ran, strict=True):
                    derived = dataclasses.replace(derived, provenance=provenance(config, take_path, digest))
                    write_derived(out, derived)
                    done(ProcessResult(take_path, out, False, summarize(take, derived, config), stats))
        order = {p: i for i, p in enumerate(paths)}
        return sorted(results, key=lambda r: order[r.take])


def plan_outputs(
    paths: list[Path], out_dir: str | Path | None, derived_paths: Sequence[str | Path] | None = None
) -> list[Path]:
    """Each take's derived file (``derived_paths`` when given, else beside it or in
    ``out_dir``), checked before any work (the output policy of :mod:`demoreel.schemas.outputs`):
    never over an input or a file that is not a derived file (an existing derived file is
    replaced: the provenance says whether it is up to date; but never one made from another
    take), never two takes onto one path, and every folder writable now rather than after the
    IK."""
    if derived_paths is not None:
        outs = [Path(p) for p in derived_paths]
        if len(outs) != len(paths):
            raise ValueError(f"{len(paths)} takes but {len(outs)} derived paths")
    else:
        outs = [derived_path_for(p, out_dir) for p in paths]  # out_dir: made by process_takes
    check_distinct(outs)
    for take, out in zip(paths, outs, strict=True):
        # a derived file of another take there (same name, another folder) is never replaced
        made_from = sha256_file(take) if out.is_file() else None
        check_output(
            out, DERIVED, inputs=paths, replace=True, made_from=made_from, hint="remove it or choose another -o"
        )
    for folder in dict.fromkeys(out.parent for out in outs):
        check_writable(folder)
    return outs


def _recorded(derived_path: Path) -> list:
    """The queries ``demoreel plan`` recorded in an existing derived file (none if unreadable,
    or if one is not a query)."""
    from demoreel.pipeline.dmp.stage import recorded_queries

    if not derived_path.is_file():
        return []
    try:
        return recorded_queries(read_plan_status(derived_path), str(derived_path))
    except InputError:
        return []


def _replan(
    ran: list[tuple[Derived, dict]], recorded: list[list], config: PipelineConfig
) -> list[tuple[Derived, dict]]:
    """``ran`` with each take's recorded queries planned on its new models (when it has them)."""
    todo = [i for i, (d, _) in enumerate(ran) if recorded[i] and d.dmp_model is not None]
    if not todo:
        return ran
    from demoreel.pipeline.contents import SOURCE_COMMAND
    from demoreel.pipeline.dmp.stage import add_plans

    planned = add_plans([(ran[i][0], [(q, SOURCE_COMMAND) for q in recorded[i]]) for i in todo], config)
    out = list(ran)
    for i, d in zip(todo, planned, strict=True):
        out[i] = (d, ran[i][1])
    return out


def process_take(
    take_path: str | Path, config: PipelineConfig, *, out_dir: str | Path | None = None, force: bool = False
) -> ProcessResult:
    """Process one take into its derived file (beside it, or in ``out_dir``); see
    :func:`process_takes`."""
    return process_takes([take_path], config, out_dir=out_dir, force=force)[0]
