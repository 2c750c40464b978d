"""The runner, the I/O edge of the pipeline: read takes, run the steps, write derived files.

:func:`process_takes` reads each take, skips it when its derived file is up to date
(:func:`~demoreel.pipeline.provenance.is_up_to_date`), runs the others through
:data:`~demoreel.pipeline.steps.STEPS` a batch at a time, and writes ``NAME.derived.mcap``
with its provenance (temporary name, then rename). The stages, the registry, the provenance
and the summary live in their own modules; this one only moves bytes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.derived import derived_path_for, read_derived, write_derived
from demoreel.pipeline.provenance import is_up_to_date, provenance
from demoreel.pipeline.steps import run_steps
from demoreel.pipeline.summary import TakeSummary, summarize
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
    results: list[ProcessResult] = []
    paths = [Path(p) for p in take_paths]
    if derived_paths is None:
        outs = {p: derived_path_for(p, out_dir) for p in paths}
    else:
        outs = dict(zip(paths, map(Path, derived_paths), strict=True))

    def done(result: ProcessResult) -> None:
        results.append(result)
        if on_result:
            on_result(result)

    size = max(batch, 1)
    for start in range(0, len(paths), size):
        pending: list[tuple[Path, Path, Take, str]] = []
        for take_path in paths[start : start + size]:
            out = outs[take_path]
            take = read_take(take_path)
            digest = sha256_file(take_path)  # once: for the up-to-date check and the provenance
            if not force and is_up_to_date(take_path, out, config, digest):
                done(ProcessResult(take_path, out, True, summarize(take, read_derived(out), config), {}))
            else:
                pending.append((take_path, out, take, digest))
        if not pending:
            continue
        for (take_path, out, take, digest), (derived, stats) in zip(
            pending, run_steps([t for _, _, t, _ in pending], config), strict=True
        ):
            derived = dataclasses.replace(derived, provenance=provenance(config, take_path, digest))
            write_derived(out, derived)
            done(ProcessResult(take_path, out, False, summarize(take, derived, config), stats))
    order = {p: i for i, p in enumerate(paths)}
    return sorted(results, key=lambda r: order[r.take])


def process_take(
    take_path: str | Path, config: PipelineConfig, *, out_dir: str | Path | None = None, force: bool = False
) -> ProcessResult:
    """Process one take into its derived file (beside it, or in ``out_dir``); see
    :func:`process_takes`."""
    return process_takes([take_path], config, out_dir=out_dir, force=force)[0]
