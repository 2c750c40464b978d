"""A take's quality report: what its files say about it, as numbers to show and thresholds to flag.

:func:`take_report` turns a :class:`~demoreel.replay.take_view.TakeView` (the take, its derived
file, and the cleaning stage's own verdict per record) into a :class:`TakeReport`: the
summary (:func:`demoreel.pipeline.summary.summarize`, the numbers ``process`` prints), the
take's checks against each ``[report]`` threshold (:mod:`~demoreel.replay.report.checks`), the
runs of bad windows (:mod:`~demoreel.replay.report.windows`), the DMP plans against the
demonstration with their statuses (:mod:`~demoreel.replay.report.plans`) and, when asked for,
the take's experiments (:func:`take_experiments`, ``demoreel experiments``). It recomputes
nothing the pipeline wrote: windows, histograms, poses, IK and plans come from the derived
file. :func:`failed_report` is the report of a take whose files could not be read.

Times are seconds since the take's first frame (the viewer's ``time`` timeline)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.dmp.experiments import ExperimentsReport, run_experiments
from demoreel.pipeline.summary import TakeSummary, summarize
from demoreel.pipeline.taskfile.contents import TaskVerdict
from demoreel.replay.report.checks import Check, checks
from demoreel.replay.report.plans import PlanInfo, PlanTrack, plan_infos, plan_tracks
from demoreel.replay.report.windows import BadRun, bad_runs, window_problems
from demoreel.replay.take_view import TakeView, derived_config


@dataclass(frozen=True)
class TakeReport:
    """The report of one take: numbers only (the figures are built beside it).

    Attributes
    ----------
    name : the take's file name without ``.mcap``
    take, derived : the files (``derived`` None when there was none)
    summary : the take's :class:`TakeSummary`, None when its files could not be read
    checks : every threshold rule applied to it
    runs : the worst runs of bad windows
    plans : its DMP plans against the demonstration, with their statuses
    experiments : ``demoreel experiments`` on its derived file, when the report ran it
        (``[report] experiments_max_takes``) or was given it; else None
    experiments_note : why there are no experiments ("" when there are, or there is no DMP)
    provenance : the derived file's provenance record
    window_s : the cleaning's window length, seconds
    error : why the take's files could not be read (or, for an archive's run, why the take
        failed), or None
    """

    name: str
    take: Path
    derived: Path | None
    summary: TakeSummary | None
    checks: tuple[Check, ...] = ()
    runs: tuple[BadRun, ...] = ()
    plans: tuple[PlanInfo, ...] = ()
    experiments: ExperimentsReport | None = None
    experiments_note: str = ""
    provenance: Mapping[str, str] = field(default_factory=dict)
    window_s: float = 0.5
    error: str | None = None

    @property
    def flags(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if c.flagged)

    def rank(self) -> tuple:
        """Sort key, worst first: unreadable takes, then the most flags, then the largest factor
        past a threshold, then the name."""
        worst = max((c.ratio for c in self.flags), default=0.0)
        return (self.error is None, -len(self.flags), -worst, self.name)


def take_report(
    view: TakeView,
    config: ReportConfig,
    tracks: Mapping[str, PlanTrack] | None = None,
    experiments: ExperimentsReport | str | None = None,
    task: TaskVerdict | None = None,
) -> TakeReport:
    """The report of a take with its derived file (``view.derived`` must not be None);
    ``experiments``: its experiments report, or why there is none; ``task``: its verdict in a
    task that lists it."""
    d = view.derived
    if d is None:
        raise ValueError(f"{view.take.path}: a take report needs the take's derived file")
    made_with = derived_config(d)
    summary = summarize(view.take, d, made_with, task)
    tracks = plan_tracks(view) if tracks is None else tracks
    return TakeReport(
        name=view.name,
        take=view.take.path,
        derived=d.path,
        summary=summary,
        checks=checks(summary, config),
        runs=bad_runs(view, window_problems(d, config), config.worst_windows),
        plans=plan_infos(view, tracks),
        experiments=None if isinstance(experiments, str) else experiments,
        experiments_note=experiments if isinstance(experiments, str) else "",
        provenance=dict(d.provenance),
        window_s=made_with.clean.window_s,
    )


def take_experiments(view: TakeView) -> ExperimentsReport | str:
    """``demoreel experiments`` on the take's derived file (every query planned, one batched
    IK solve: 1-6 s of CPU), or why it cannot run."""
    d = view.derived
    if d is None or d.dmp_model is None or d.ik_joint_states is None:
        return "no DMP model in the derived file"
    if d.dmp_cartesian is None:
        return "no endpoint DMP (/dmp/model/cartesian) in the derived file"
    try:
        return run_experiments(d, derived_config(d))
    except ValueError as err:  # e.g. no /clean/pose at the DMP's first or last sample
        return f"could not be planned: {err}"


def failed_report(take: Path, derived: Path | None, error: str) -> TakeReport:
    """The report of a take whose files could not be read: its row shows ``error``."""
    return TakeReport(take.name.removesuffix(".mcap"), take, derived, None, error=error)
