"""Writing a report file: one take's page or an archive's, every take read from its files,
written under a temporary name and renamed; and whether a report there is already the one of
these inputs (:func:`report_is_current`, from the digest its head records).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from demoreel.pipeline.clean.frames import TakeError
from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.derived.provenance import code_version
from demoreel.pipeline.taskfile.contents import TaskVerdict
from demoreel.pipeline.taskfile.file import read_task
from demoreel.replay.report.figures import archive_distributions, raw_coordinates, take_figures
from demoreel.replay.report.figures import overview as figures_overview
from demoreel.replay.report.figures.task import task_figures
from demoreel.replay.report.plans import plan_tracks
from demoreel.replay.report.take import TakeReport, failed_report, take_experiments, take_report
from demoreel.replay.take_view import load_view
from demoreel.schemas.atomic import written_atomically
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import REPORT_MARK, same_file
from demoreel.schemas.take import sha256_file

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport
from demoreel.replay.report.assets import plotly_js_version
from demoreel.replay.report.page import INPUTS_META, Section, render


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``.NAME.tmp-PID`` beside ``path``, then rename it over ``path``;
    nothing is left behind on failure (:func:`~demoreel.schemas.atomic.written_atomically`)."""
    with written_atomically(path, replace=True) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def read_section(
    take: Path,
    derived: Path | None,
    config: ReportConfig,
    max_points: int,
    *,
    experiments: ExperimentsReport | str | None = None,
    run_experiments: bool = False,
    error: str | None = None,
    overview: bool = False,
    task: TaskVerdict | None = None,
    on_step: Callable[[str], None] | None = None,
) -> Section:
    """One take's :class:`Section`, from its files. A take that cannot be read, a derived file
    that is missing, unreadable or made from another take: a report with its error (and,
    when the take itself reads, the raw coordinates).

    ``experiments``: the take's experiments report when the caller has it, or why they are
    not run; else, with ``run_experiments``, they are run on the derived file. ``error``: what
    the caller already knows went wrong with the take (an archive run's failed row): the
    section says so, with whatever its files still show. ``overview``: the figures of an
    archive's page, rounded to what they show (:func:`~demoreel.replay.report.figures.overview`).
    ``task``: the take's verdict in a task that lists it. ``on_step`` is told each step as it
    starts: ``reading``, ``experiments``, ``figures``.
    """
    step = on_step or (lambda name: None)
    step("reading")
    derived = derived_path_for(take) if derived is None else derived
    view, read_error = None, None
    try:
        try:
            view = load_view(take, derived if derived.exists() else None, find_derived=False)
        except InputError as err:
            if same_file(err.path, take):
                raise
            read_error = str(err)  # the derived file is at fault: show what the take alone says
            view = load_view(take, None, find_derived=False)
        if view.derived is None and read_error is None:
            read_error = f"{derived}: no derived file (run `demoreel process {take}`)"
    except TakeError as err:
        return Section(failed_report(take, derived, error or str(InputError(take, err.where, err.what))), ())
    except InputError as err:
        return Section(failed_report(take, derived, error or str(err)), ())
    shown = figures_overview if overview else (lambda f: f)
    if read_error is None:
        assert view.derived is not None  # without one, read_error was set
        try:
            tracks = plan_tracks(view)
            if view.derived.dmp_model is None:
                experiments = None
            elif experiments is None:
                if run_experiments:
                    step("experiments")
                experiments = take_experiments(view) if run_experiments else "not asked for"
            rep = take_report(view, config, tracks, experiments, task)
            if error is not None:
                rep = dataclasses.replace(rep, error=error)
            step("figures")
            return Section(rep, [shown(f) for f in take_figures(view, tracks, max_points, config, rep.experiments)])
        except TakeError as err:  # one bad file is its section's error, never the report's
            read_error = str(InputError(derived, err.where, err.what))
        except InputError as err:
            read_error = str(err)
    return Section(failed_report(take, derived, error or read_error), [shown(raw_coordinates(view, max_points))])


@functools.cache
def report_code_version() -> str:
    """What a report's content depends on besides its inputs: the code that makes derived
    files and summaries (:func:`~demoreel.pipeline.derived.provenance.code_version`), the replay
    package's sources and the plotly.js version."""
    h = hashlib.sha256(f"{code_version()}\0{plotly_js_version()}".encode())
    replay = Path(__file__).resolve().parents[1]
    for p in sorted(replay.glob("**/*.py")):
        h.update(p.relative_to(replay).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:16]


def _stat(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "-"
    return f"{st.st_size}:{st.st_mtime_ns}"


def inputs_digest(
    takes: Sequence[tuple[Path, Path | None]],
    config: ReportConfig,
    errors: Mapping[Path, str] | None = None,
    tasks: Sequence[Path] = (),
) -> str:
    """The sha256 of everything a report of ``takes`` is made from: each take's and derived
    file's path, size and modification time (a take never changes; ``process`` and ``plan``
    rewrite a derived file), the known errors, the ``[report]`` config and
    :func:`report_code_version`. A report whose head holds the same digest is current."""
    errors = errors or {}
    h = hashlib.sha256(report_code_version().encode())
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True).encode())
    for take, derived in takes:
        take = Path(take)
        derived = derived_path_for(take) if derived is None else Path(derived)
        line = f"{take.resolve()}\0{_stat(take)}\0{derived.resolve()}\0{_stat(derived)}\0{errors.get(take, '')}\n"
        h.update(line.encode())
    for task in tasks:  # `plan` rewrites a task file, `learn` replaces it
        h.update(f"task\0{Path(task).resolve()}\0{_stat(Path(task))}\n".encode())
    return h.hexdigest()


def report_is_current(
    out: Path,
    takes: Sequence[tuple[Path, Path | None]],
    config: ReportConfig,
    errors: Mapping[Path, str] | None = None,
    tasks: Sequence[Path] = (),
) -> bool:
    """Whether ``out`` is a report made from exactly these inputs (:func:`inputs_digest`): its
    first kilobyte says so, so nothing else of it is read."""
    try:
        with open(out, "rb") as f:
            head = f.read(1024).decode("utf-8", "replace")
    except OSError:
        return False
    if REPORT_MARK not in head:
        return False
    return f'<meta name="{INPUTS_META}" content="{inputs_digest(takes, config, errors, tasks)}">' in head


def write_report(
    out: str | Path,
    takes: Sequence[tuple[Path, Path | None]],
    config: ReportConfig,
    *,
    on_take: Callable[[TakeReport], None] | None = None,
    experiments: Mapping[Path, ExperimentsReport] | None = None,
    errors: Mapping[Path, str] | None = None,
    tasks: Sequence[Path] = (),
    on_step: Callable[[Path | None, str], None] | None = None,
) -> list[TakeReport]:
    """Write the report of ``takes`` (take, derived file or None for the one beside it) to
    ``out``: one take's page, or an archive's (worst takes first) for several. Returns the
    reports in page order. The file is written under a temporary name, then renamed.

    ``experiments``: experiments reports the caller has, by take path (``demoreel demo`` ran
    them already); the other takes' are run when the report has at most ``[report]
    experiments_max_takes`` takes. ``errors``: by take path, why an archive run failed it.
    ``tasks``: task files (``demoreel learn``): each gets its section before the takes', and
    every take a task lists shows its verdict (and is flagged when it is an outlier).
    ``on_take`` gets each take's report as it is read, ``on_step(take, step)`` each step as it
    starts (:func:`read_section`'s, then ``(None, "writing")``): progress bars.
    """
    max_points = config.max_points if len(takes) == 1 else config.archive_max_points
    run = len(takes) <= config.experiments_max_takes
    experiments, errors = experiments or {}, errors or {}
    not_run = (
        f"the report has {len(takes)} take{'s' if len(takes) != 1 else ''}, more than [report] "
        f"experiments_max_takes = {config.experiments_max_takes}"
    )
    read_tasks = [read_task(t) for t in tasks]
    verdicts = {sha: v for task in read_tasks for sha, v in task.verdicts().items()}
    sections = []
    for take, derived in takes:
        take = Path(take)
        verdict = verdicts.get(_sha256_or_none(take) or "") if verdicts else None
        s = read_section(
            take,
            None if derived is None else Path(derived),
            config,
            max_points,
            experiments=experiments.get(take, None if run else not_run),
            run_experiments=run,
            error=errors.get(take),
            overview=len(takes) > 1,
            task=verdict,
            on_step=None if on_step is None else functools.partial(on_step, take),
        )
        sections.append(s)
        if on_take:
            on_take(s.report)
    if len(sections) > 1:
        sections.sort(key=lambda s: s.report.rank())
    distributions = archive_distributions([s.report for s in sections]) if len(sections) > 1 else None
    made_at = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    if on_step:
        on_step(None, "writing")
    inputs = inputs_digest(takes, config, errors, tasks)
    task_parts = [(task, task_figures(task, config.max_points)) for task in read_tasks]
    write_text_atomic(Path(out), render(sections, distributions, made_at, inputs, task_parts))
    return [s.report for s in sections]


def _sha256_or_none(take: Path) -> str | None:
    try:
        return sha256_file(take)
    except OSError:
        return None
