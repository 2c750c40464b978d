"""The runner, the I/O edge of the pipeline: read takes, decide each one's config, run the
steps, write derived files.

:func:`process_takes` reads each take, decides its config (:func:`take_config`: the command
line's, else the one recorded in the derived file it would replace, else the preset of its
label, else the defaults), skips it when its derived file is up to date
(:func:`~demoreel.pipeline.derived.provenance.is_up_to_date`), runs the others through
:data:`~demoreel.pipeline.steps.STEPS` a batch at a time, and writes ``NAME.derived.mcap``
with its provenance (temporary name, then rename), unless the new results are worse than the
file's (:func:`~demoreel.pipeline.summary.regressions`): then the file is kept. The stages,
the registry, the provenance and the summary live in their own modules; this one only moves
bytes.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from demoreel.pipeline.config import (
    COMMAND_LINE,
    ConfigRequest,
    PipelineConfig,
    ResolvedConfig,
    resolve_config,
)
from demoreel.pipeline.contents import Derived
from demoreel.pipeline.derived.file import derived_path_for, read_derived, read_provenance, write_derived
from demoreel.pipeline.derived.provenance import is_up_to_date, provenance
from demoreel.pipeline.dmp.stage import derived_config, recorded_queries
from demoreel.pipeline.steps import enabled_steps, run_steps
from demoreel.pipeline.summary import TakeSummary, regressions, summarize
from demoreel.schemas.errors import InputError, untrusted_json
from demoreel.schemas.outputs import (
    DERIVED,
    REPORT,
    RRD,
    SUMMARY,
    TASK,
    check_distinct,
    check_output,
    check_writable,
    file_kind,
    locked,
    made_output_folder,
)
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import Take, TakeMeta, read_take, sha256_file

# What demoreel writes: among a command's arguments (a shell glob over a session folder),
# files of these kinds are passed over, not read as takes.
OUTPUT_KINDS = (DERIVED, TASK, REPORT, SUMMARY, RRD)
# A take's progress steps besides the stages': its derived file written (or kept, or up to date).
WRITTEN = "written"


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_takes` did for one take.

    Attributes
    ----------
    take, derived : the take read and its derived file
    skipped : the derived file was up to date and left alone
    summary : its :class:`~demoreel.pipeline.summary.TakeSummary`, read from the files' arrays
        (the derived file on disk: the old one when it was kept)
    stats : each step's statistics by step name (``clean``, ``ik``, ...); empty when skipped
    config : the config the take got, and where it came from
    kept : why the new results were not written (worse than the derived file's, by
        :func:`~demoreel.pipeline.summary.regressions`); empty when they were
    """

    take: Path
    derived: Path
    skipped: bool
    summary: TakeSummary
    stats: dict[str, Any]
    config: ResolvedConfig | None = None
    kept: tuple[str, ...] = ()


@dataclass(frozen=True)
class TakeProgress:
    """News of one take for a progress bar: ``step`` (a stage's name, or :data:`WRITTEN`) is
    finished, and ``done`` of the take's work (0 to 1; every step counts the same)."""

    take: Path
    step: str
    done: float


def split_takes(paths: Iterable[str | Path]) -> tuple[list[Path], dict[str, int]]:
    """The arguments that may be takes, and how many of each of :data:`OUTPUT_KINDS` were
    passed over (told by their content, as the output policy tells them: a shell glob such
    as ``s01/*`` names the derived files, reports and summaries beside the takes). A missing
    file, or one that is not a take, stays: reading it says what is wrong."""
    takes, skipped = [], dict.fromkeys(OUTPUT_KINDS, 0)
    for p in map(Path, paths):
        kind = file_kind(p) if p.is_file() else None
        if kind in OUTPUT_KINDS:
            skipped[kind] += 1
        else:
            takes.append(p)
    return takes, {k: n for k, n in skipped.items() if n}


def _take_label(path: Path) -> str:
    """The ``take`` record's label (metadata only, no frame decoded); empty when unreadable."""
    try:
        return TakeMeta.from_record(read_mcap(path, topics=[]).metadata.get("take", {})).label
    except (InputError, ValueError):
        return ""


def _recorded_config(derived: Path) -> dict | None:
    """The config recorded in the derived file at ``derived``; None when there is none (no
    file, not a derived file, or a record that is not a JSON object)."""
    if file_kind(derived) != DERIVED:
        return None
    try:
        data = untrusted_json(read_provenance(derived).get("config", ""))
    except (InputError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def take_config(
    config: PipelineConfig | ConfigRequest, take: str | Path, derived: str | Path, label: str | None = None
) -> ResolvedConfig:
    """The config a take gets (:func:`~demoreel.pipeline.config.resolve_config`): a
    :class:`PipelineConfig` as it is; for a :class:`ConfigRequest`, the command line's, else
    the config recorded in ``derived`` (the file a run would replace), else the preset of the
    take's ``label`` (read from the take when not given), else the defaults."""
    if isinstance(config, PipelineConfig):
        return ResolvedConfig(config, COMMAND_LINE, "given by the caller")
    recorded = None if config.given else _recorded_config(Path(derived))
    if not config.given and recorded is None and label is None:
        label = _take_label(Path(take))
    return resolve_config(config, recorded=recorded, recorded_in=str(derived), label=label or "")


@dataclass
class _Pending:
    path: Path
    out: Path
    take: Take
    digest: str
    config: ResolvedConfig


def _old(out: Path, take: Take, digest: str, config: PipelineConfig) -> tuple[TakeSummary | None, list]:
    """The summary of the derived file a run would replace (None when there is none, or it was
    made from other take bytes, or cannot be read) and the queries ``demoreel plan`` recorded
    in it (planned again on the new models, so a config change does not lose them)."""
    if not out.is_file():
        return None, []
    try:
        old = read_derived(out)
    except InputError:
        return None, []
    try:
        queries = recorded_queries(old.dmp_plan_status, str(out))
    except InputError:  # one is not a query (a file written by others): none is planned again
        queries = []
    if old.provenance.get("input_sha256") != digest:
        return None, queries
    with contextlib.suppress(InputError):  # its accuracy is measured with its own offsets
        config = derived_config(old)
    return summarize(take, old, config), queries


def process_takes(
    take_paths: Sequence[str | Path],
    config: PipelineConfig | ConfigRequest,
    *,
    out_dir: str | Path | None = None,
    derived_paths: Sequence[str | Path] | None = None,
    force: bool = False,
    batch: int = 32,
    on_result: Callable[[ProcessResult], None] | None = None,
    on_progress: Callable[[TakeProgress], None] | None = None,
) -> list[ProcessResult]:
    """Process takes into their derived files (beside each, or in ``out_dir``, or at
    ``derived_paths``, one per take), in input order.

    ``config``: the one every take gets, or a :class:`ConfigRequest` decided per take
    (:func:`take_config`). Takes go through the steps ``batch`` at a time, those of one config
    together, so the IK of a group is one solve (many more poses per second than take by
    take, the same solutions). An up-to-date derived file (same take bytes, config and code)
    is left alone unless ``force``; so is one whose results the new ones would make worse
    (:attr:`ProcessResult.kept` says how). The takes are only read; each derived file is
    written under a temporary name, then renamed. ``on_result`` is called as each take's
    result is ready, ``on_progress`` as each take finishes a step (progress bars).
    """
    paths = [Path(p) for p in take_paths]
    news = on_progress or (lambda progress: None)
    with made_output_folder(out_dir if derived_paths is None else None):
        results: list[ProcessResult] = []
        outs = plan_outputs(paths, out_dir, derived_paths)

        def done(result: ProcessResult) -> None:
            results.append(result)
            news(TakeProgress(result.take, WRITTEN, 1.0))
            if on_result:
                on_result(result)

        size = max(batch, 1)
        for start in range(0, len(paths), size):
            pending: list[_Pending] = []
            for take_path, out in zip(paths[start : start + size], outs[start : start + size], strict=True):
                take = read_take(take_path)
                digest = sha256_file(take_path)  # once: for the up-to-date check and the provenance
                chosen = take_config(config, take_path, out, take.meta.label)
                if not force and is_up_to_date(take_path, out, chosen.config, digest):
                    summary = summarize(take, read_derived(out), chosen.config)
                    done(ProcessResult(take_path, out, True, summary, {}, chosen))
                else:
                    pending.append(_Pending(take_path, out, take, digest, chosen))
            if not pending:
                continue
            with contextlib.ExitStack() as held:
                # each derived file is ours from reading the queries in it to writing it: a
                # `demoreel plan` meanwhile would add a query the write then lost
                for p in pending:
                    held.enter_context(locked(p.out))
                groups: dict[str, list[_Pending]] = {}
                for p in pending:  # the takes of one config run together
                    groups.setdefault(p.config.config.sha256(), []).append(p)
                for group in groups.values():
                    for p, result in zip(group, _run_group(group, news), strict=True):
                        done(_write(p, *result, force))
        order = {p: i for i, p in enumerate(paths)}
        return sorted(results, key=lambda r: order[r.take])


def _run_group(
    group: list[_Pending], news: Callable[[TakeProgress], None]
) -> list[tuple[Derived, dict, TakeSummary | None]]:
    """The steps over takes of one config, each take's old summary and recorded queries read
    first; each take's news as it finishes a step."""
    config = group[0].config.config
    order = {s.name: i for i, s in enumerate(enabled_steps(config))}

    def step_done(i: int, name: str) -> None:
        news(TakeProgress(group[i].path, name, (order[name] + 1) / (len(order) + 1)))  # writing is the last

    old = [_old(p.out, p.take, p.digest, config) for p in group]
    # the queries `demoreel plan` recorded are planned with the config's, in the DMP step's pass
    recorded = [queries for _, queries in old]
    ran = run_steps([p.take for p in group], config, recorded=recorded, on_done=step_done)
    return [(derived, stats, summary) for (derived, stats), (summary, _) in zip(ran, old, strict=True)]


def _write(p: _Pending, derived: Derived, stats: dict, old: TakeSummary | None, force: bool) -> ProcessResult:
    """Write a take's new derived file, or keep the old one when the new results are worse."""
    config = p.config.config
    derived = dataclasses.replace(derived, provenance=provenance(config, p.path, p.digest))
    summary = summarize(p.take, derived, config)
    if old is not None and not force and (worse := regressions(old, summary)):
        return ProcessResult(p.path, p.out, False, old, stats, p.config, worse)
    write_derived(p.out, derived)
    return ProcessResult(p.path, p.out, False, summary, stats, p.config)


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
            out,
            DERIVED,
            inputs=paths,
            replace=True,
            made_from=made_from,
            take=take,
            hint="remove it or choose another -o",
        )
    for folder in dict.fromkeys(out.parent for out in outs):
        check_writable(folder)
    return outs


def process_take(
    take_path: str | Path,
    config: PipelineConfig | ConfigRequest,
    *,
    out_dir: str | Path | None = None,
    force: bool = False,
) -> ProcessResult:
    """Process one take into its derived file (beside it, or in ``out_dir``); see
    :func:`process_takes`."""
    return process_takes([take_path], config, out_dir=out_dir, force=force)[0]
