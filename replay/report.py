"""Quality reports: what a take's files say about it, as numbers to show and thresholds to flag.

:func:`take_report` turns a :class:`~demoreel.replay.inspect.TakeView` (the take, its derived
file, and the cleaning stage's own verdict per record) into a :class:`TakeReport`: the
summary (:func:`demoreel.pipeline.summary.summarize`, the numbers ``process`` prints), the
take's :class:`Check` against each ``[report]`` threshold, the runs of bad windows
(:class:`BadRun`, the worst first, each with the commands that go there) and the DMP plans
against the demonstration (:class:`PlanInfo`). It recomputes nothing the pipeline wrote:
windows, histograms, poses and IK come from the derived file. :func:`failed_report` is the
report of a take whose files could not be read. The figures are
:mod:`demoreel.replay.figures`; the page is :mod:`demoreel.replay.report_html`.

Times are seconds since the take's first frame (the viewer's ``time`` timeline).
"""

from __future__ import annotations

import shlex
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from demoreel.pipeline import baxter
from demoreel.pipeline.arrays import AXES, Derived
from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.derived import derived_path_for
from demoreel.pipeline.summary import TakeSummary, summarize
from demoreel.replay.inspect import TakeView, arm_order, derived_config

# ------------------------------------------------------------------------------ take checks


@dataclass(frozen=True)
class Rule:
    """A take-level threshold: ``value(summary)`` against the ``[report]`` key ``key``.

    ``kind`` ``max`` flags a value above the threshold, ``min`` one below it; a value of None
    (the take lacks what is measured, e.g. IK did not run) is never flagged.
    """

    label: str
    key: str
    value: Callable[[TakeSummary], float | None]
    kind: Literal["max", "min"] = "max"
    unit: str = ""


def _wrist_std_p95(s: TakeSummary) -> float | None:
    values = [s.std_m["wrist"][a].p95 for a in AXES if s.std_m["wrist"][a].p95 is not None]
    return max(values) if values else None


# One entry per threshold: a later stage's check (orientation spread, velocity violations,
# DMP reproduction error) is one key in ReportConfig and one line here.
RULES: tuple[Rule, ...] = (
    Rule("discarded fraction, mean per window", "max_discarded_fraction", lambda s: s.discarded_fraction.mean),
    Rule(
        "windows without a pose",
        "max_windows_without_pose_fraction",
        lambda s: s.windows_without_pose / s.windows if s.windows else None,
    ),
    Rule("hand tracked", "min_tracked_fraction", lambda s: s.facts.tracked["hand"], "min"),
    Rule("thumb tracked", "min_tracked_fraction", lambda s: s.facts.tracked["thumb"], "min"),
    Rule("longest gap between frames", "max_gap_s", lambda s: s.facts.longest_gap_s, unit="s"),
    Rule("wrist std, 95th percentile of windows", "max_wrist_std_m", _wrist_std_p95, unit="m"),
    Rule("IK poses failed", "max_ik_failed_fraction", lambda s: None if s.ik is None else 1.0 - s.ik.success_rate),
    Rule(
        "IK largest joint step",
        "max_joint_step_rad",
        lambda s: None if s.ik is None or not s.ik.poses else s.ik.max_joint_step_rad,
        unit="rad",
    ),
    Rule(
        "position RMSE against ground truth",
        "max_position_rmse_cm",
        lambda s: None if s.accuracy is None else s.accuracy.position_rmse_cm,
        unit="cm",
    ),
    Rule(
        "orientation RMSE against ground truth",
        "max_orientation_rmse_deg",
        lambda s: None if s.accuracy is None else s.accuracy.orientation_rmse_deg,
        unit="deg",
    ),
)


@dataclass(frozen=True)
class Check:
    """One :class:`Rule` applied to one take."""

    label: str
    key: str
    value: float | None
    threshold: float
    kind: Literal["max", "min"]
    unit: str

    @property
    def flagged(self) -> bool:
        if self.value is None:
            return False
        return self.value > self.threshold if self.kind == "max" else self.value < self.threshold

    @property
    def ratio(self) -> float:
        """How far past its threshold a flagged value is, as a factor (inf past a threshold of 0)."""
        num, den = (self.value, self.threshold) if self.kind == "max" else (self.threshold, self.value)
        if not self.flagged:
            return 0.0
        return num / den if den > 0 else float("inf")

    def text(self) -> str:
        """E.g. ``discarded fraction, mean per window 0.42 > 0.3 ([report] max_discarded_fraction)``."""
        sign = (">" if self.kind == "max" else "<") if self.flagged else ("≤" if self.kind == "max" else "≥")
        return f"{self.label} {fmt(self.value, self.unit)} {sign} {fmt(self.threshold, self.unit)}"


def checks(summary: TakeSummary, config: ReportConfig) -> tuple[Check, ...]:
    """Every :data:`RULES` entry applied to ``summary``."""
    return tuple(
        Check(r.label, r.key, r.value(summary), getattr(config, r.key), r.kind, r.unit)
        for r in RULES
        if r.key in config.__dataclass_fields__
    )


def fmt(value: float | None, unit: str = "", digits: int = 3) -> str:
    """A number for a table cell: ``—`` for None, metres as cm, fractions as %."""
    if value is None or not np.isfinite(value):
        return "—"
    if unit == "m":
        return f"{100 * value:.2f} cm"
    if unit == "":
        return f"{100 * value:.1f} %" if abs(value) <= 1 else f"{value:.{digits}g}"
    if unit == "s":
        return f"{value:.3f} s"
    return f"{value:.{digits}g} {unit}"


# ---------------------------------------------------------------------------- bad windows


@dataclass(frozen=True)
class WindowProblem:
    """One kind of problem over K windows: ``mask`` (K,) where it happens, ``value`` (K,) the
    number that went past its threshold (NaN where none applies), in ``unit``."""

    label: str
    mask: np.ndarray
    value: np.ndarray
    unit: str = ""


def window_problems(derived: Derived, config: ReportConfig) -> list[WindowProblem]:
    """What went wrong in each window of ``derived``: no records, no pose, too many records
    discarded, wrist range or std past its threshold per axis, a failed IK pose (per reason),
    a joint step into the window past ``max_joint_step_rad``."""
    ws = derived.windows
    k = len(ws)
    nan = np.full(k, np.nan)
    empty = ws.records_in == 0
    out = [
        WindowProblem("no records (a gap)", empty, nan),
        WindowProblem("no pose", ~ws.has_pose & ~empty, nan),
        WindowProblem(
            "records discarded",
            np.nan_to_num(ws.discarded_fraction, nan=0.0) > config.window_max_discarded_fraction,
            ws.discarded_fraction.astype(np.float64),
        ),
    ]
    for kind, arr, limit in (
        ("range", ws.range_m, config.window_max_range_m),
        ("std", ws.std_m, config.window_max_std_m),
    ):
        for j, a in enumerate(AXES):
            v = arr[:, 0, j]
            out.append(WindowProblem(f"wrist {kind} {a}", np.nan_to_num(v, nan=0.0) > limit, v, "m"))
    st, js = derived.ik_status, derived.ik_joint_states
    if st is not None and len(st):
        at = np.clip(np.searchsorted(ws.index, st.index), 0, max(k - 1, 0))
        reasons = np.asarray(st.reason, dtype=str)
        for reason in sorted(set(reasons[~st.success])):
            mask = np.zeros(k, bool)
            mask[at[(~st.success) & (reasons == reason)]] = True
            out.append(WindowProblem(f"IK failed: {reason}", mask, nan))
        if js is not None and len(js) > 1:
            step = np.zeros(k)
            step[at[1:]] = np.abs(np.diff(js.position, axis=0)).max(axis=1)
            out.append(
                WindowProblem(
                    "IK joint step", step > config.max_joint_step_rad, np.where(step > 0, step, np.nan), "rad"
                )
            )
    return out


@dataclass(frozen=True)
class BadRun:
    """Consecutive windows with at least one problem each.

    Attributes
    ----------
    first_window, last_window : window indices (inclusive)
    start_s, end_s : the span, seconds since the take's first frame
    at_s : the centre of the run's window with the most problems (the first of a tie)
    problems : per problem kind in it: (label, windows, worst value or None, unit)
    score : (window, problem) pairs in the run; runs are ranked by it
    """

    first_window: int
    last_window: int
    start_s: float
    end_s: float
    at_s: float
    problems: tuple[tuple[str, int, float | None, str], ...]
    score: int

    def what(self) -> str:
        """E.g. ``no pose ×16; wrist range x ×1 (worst 9.00 cm)``."""
        parts = []
        for label, n, worst, unit in self.problems:
            part = f"{label} ×{n}"
            if worst is not None:
                part += f" (worst {fmt(worst, unit)})"
            parts.append(part)
        return "; ".join(parts)


def bad_runs(view: TakeView, problems: list[WindowProblem], limit: int) -> tuple[BadRun, ...]:
    """The ``limit`` worst runs of consecutive problem windows, the most (window, problem)
    pairs first (then the earliest)."""
    d = view.derived
    if d is None or not problems or not len(d.windows):
        return ()
    ws = d.windows
    masks = np.stack([p.mask for p in problems])  # (P, K)
    per_window = masks.sum(axis=0)
    bad = per_window > 0
    if not bad.any():
        return ()
    # runs of consecutive bad windows: a new run where the window index jumps or a good one lies between
    idx = np.flatnonzero(bad)
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    scores = np.array([per_window[g].sum() for g in groups])
    order = sorted(range(len(groups)), key=lambda i: (-scores[i], groups[i][0]))[:limit]
    runs = []
    for i in order:
        g = groups[i]
        worst = g[int(np.argmax(per_window[g]))]
        kinds = []
        for p, m in zip(problems, masks, strict=True):
            n = int(m[g].sum())
            if n:
                vals = p.value[g][m[g]]
                vals = vals[np.isfinite(vals)]
                kinds.append((p.label, n, float(vals.max()) if vals.size else None, p.unit))
        runs.append(
            BadRun(
                first_window=int(ws.index[g[0]]),
                last_window=int(ws.index[g[-1]]),
                start_s=max(float(view.seconds(ws.start_ns[g[0]])), 0.0),
                end_s=float(view.seconds(ws.end_ns[g[-1]])),
                at_s=max(float(view.seconds(ws.stamp_ns[worst])), 0.0),
                problems=tuple(kinds),
                score=int(scores[i]),
            )
        )
    return tuple(runs)


def inspect_command(take: Path, at_s: float, derived: Path | None = None) -> str:
    """The ``demoreel inspect`` command that shows the frame at ``at_s``."""
    cmd = f"demoreel inspect {shlex.quote(str(take))} --at {at_s:.2f}"
    if derived is not None and derived != derived_path_for(take):
        cmd += f" --derived {shlex.quote(str(derived))}"
    return cmd


def view_command(take: Path, derived: Path | None = None) -> str:
    """The ``demoreel view`` command that opens the take in Rerun (seek to the time there)."""
    cmd = f"demoreel view {shlex.quote(str(take))}"
    if derived is not None and derived != derived_path_for(take):
        cmd += f" --derived {shlex.quote(str(derived))}"
    return cmd


# ---------------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class PlanTrack:
    """One DMP plan on the take's timeline, in Baxter's joint order.

    ``time_s`` (M,) seconds since the take's first frame (a plan stamped before the take starts
    with it, as in the viewer), ``q_rad`` (M, 7), ``endpoint_m`` (M', 3) the planned endpoint
    path in ``base`` (the stored ``/dmp/plan/NAME/path``, else forward kinematics of ``q_rad``
    for the IK's tip), ``endpoint_from`` ``"path"`` or ``"forward kinematics"``.
    """

    name: str
    time_s: np.ndarray
    q_rad: np.ndarray
    endpoint_m: np.ndarray
    endpoint_from: str


def plan_tracks(view: TakeView) -> dict[str, PlanTrack]:
    """Every plan of the take's derived file as a :class:`PlanTrack`, by name."""
    d = view.derived
    if d is None or not d.dmp_plans:
        return {}
    out = {}
    chain = None
    for name, plan in sorted(d.dmp_plans.items()):
        q = arm_order(plan.joint_names, plan.positions, d.path, f"/dmp/plan/{name}")
        t = max(float(view.seconds(plan.stamp_ns)), 0.0) + plan.time_from_start_s
        path = view.plan_paths.get(name)
        if path is not None and len(path):
            xyz, source = path.position, "path"
        else:
            from demoreel.pipeline import kinematics

            tip = d.ik_status.tip if d.ik_status is not None and d.ik_status.tip in baxter.TIP_LINKS else None
            chain = chain or kinematics.baxter_right_arm(tip or derived_config(d).ik.tip)
            xyz, source = (
                (kinematics.forward_kinematics(chain, q)[0] if len(q) else np.zeros((0, 3))),
                "forward kinematics",
            )
        out[name] = PlanTrack(name, t, q, xyz, source)
    return out


@dataclass(frozen=True)
class PlanInfo:
    """A plan against the demonstration it came from: its size, and how far its start and goal
    are from the demonstration's (joint space: the first and last IK solutions; endpoint: the
    first and last ``/clean/pose``), which is what a generalisation asks for."""

    name: str
    waypoints: int
    duration_s: float
    start_s: float
    start_change_rad: float | None
    goal_change_rad: float | None
    start_shift_m: tuple[float, float, float] | None
    goal_shift_m: tuple[float, float, float] | None
    endpoint_from: str


def plan_info(view: TakeView, track: PlanTrack) -> PlanInfo:
    d = view.derived
    q, xyz = track.q_rad, track.endpoint_m
    src_q = None
    if d.ik_joint_states is not None and len(d.ik_joint_states):
        src_q = arm_order(d.ik_joint_states.name, d.ik_joint_states.position, d.path, "/ik/joint_states")
    src_p = d.pose.position if len(d.pose) else None
    change = lambda a, b: None if a is None or not len(q) else float(np.abs(a - b).max())
    shift = lambda a, b: None if a is None or not len(xyz) else tuple(float(v) for v in a - b)
    return PlanInfo(
        name=track.name,
        waypoints=len(q),
        duration_s=float(track.time_s[-1] - track.time_s[0]) if len(q) else 0.0,
        start_s=float(track.time_s[0]) if len(q) else 0.0,
        start_change_rad=change(None if src_q is None else q[0], None if src_q is None else src_q[0]),
        goal_change_rad=change(None if src_q is None else q[-1], None if src_q is None else src_q[-1]),
        start_shift_m=shift(None if src_p is None else xyz[0], None if src_p is None else src_p[0]),
        goal_shift_m=shift(None if src_p is None else xyz[-1], None if src_p is None else src_p[-1]),
        endpoint_from=track.endpoint_from,
    )


# --------------------------------------------------------------------------------- reports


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
    plans : its DMP plans against the demonstration
    provenance : the derived file's provenance record
    window_s : the cleaning's window length, seconds
    error : why the take's files could not be read, or None
    """

    name: str
    take: Path
    derived: Path | None
    summary: TakeSummary | None
    checks: tuple[Check, ...] = ()
    runs: tuple[BadRun, ...] = ()
    plans: tuple[PlanInfo, ...] = ()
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


def take_report(view: TakeView, config: ReportConfig, tracks: Mapping[str, PlanTrack] | None = None) -> TakeReport:
    """The report of a take with its derived file (``view.derived`` must not be None)."""
    d = view.derived
    made_with = derived_config(d)
    summary = summarize(view.take, d, made_with)
    tracks = plan_tracks(view) if tracks is None else tracks
    return TakeReport(
        name=view.name,
        take=view.take.path,
        derived=d.path,
        summary=summary,
        checks=checks(summary, config),
        runs=bad_runs(view, window_problems(d, config), config.worst_windows),
        plans=tuple(plan_info(view, t) for t in tracks.values()),
        provenance=dict(d.provenance),
        window_s=made_with.clean.window_s,
    )


def failed_report(take: Path, derived: Path | None, error: str) -> TakeReport:
    """The report of a take whose files could not be read: its row shows ``error``."""
    return TakeReport(take.name.removesuffix(".mcap"), take, derived, None, error=error)


# Columns of an archive's table: (header, TakeSummary.row() column or a TakeReport key, unit).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("label", "label", "text"),
    ("subject", "subject", "text"),
    ("duration", "duration_s", "s"),
    ("frames", "frames", "count"),
    ("wrist tracked", "wrist_tracked_fraction", ""),
    ("hand tracked", "hand_tracked_fraction", ""),
    ("thumb tracked", "thumb_tracked_fraction", ""),
    ("gaps", "gaps", "count"),
    ("windows", "windows", "count"),
    ("no pose", "windows_without_pose", "count"),
    ("discarded records", "records_discarded", "count"),
    ("discarded mean", "discarded_fraction_mean", ""),
    ("discarded max", "discarded_fraction_max", ""),
    ("wrist std x median", "wrist_std_x_median_m", "m"),
    ("wrist std y median", "wrist_std_y_median_m", "m"),
    ("wrist std z median", "wrist_std_z_median_m", "m"),
    ("IK solved", "ik_success_rate", ""),
    ("IK max residual", "ik_max_position_residual_mm", "mm"),
    ("IK max joint step", "ik_max_joint_step_rad", "rad"),
    ("position RMSE", "position_rmse_cm", "cm"),
    ("orientation RMSE", "orientation_rmse_deg", "deg"),
    ("plans", "plans", "count"),
    ("flags", "flags", "count"),
)


def table_row(report: TakeReport) -> dict[str, str | int | float | None]:
    """The archive table's values of one take: its summary row plus ``plans`` and ``flags``."""
    row: dict[str, str | int | float | None] = dict(report.summary.row()) if report.summary else {}
    row["plans"] = len(report.plans) if report.summary else None
    row["flags"] = len(report.flags) if report.summary else None
    return {key: row.get(key) for _, key, _ in TABLE_COLUMNS}


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _cm3(d) -> str:
    """Median and max of the x, y, z :class:`Distribution` of a statistic, cm."""
    med = " ".join("—" if d[a].median is None else f"{100 * d[a].median:.2f}" for a in AXES)
    mx = " ".join("—" if d[a].max is None else f"{100 * d[a].max:.2f}" for a in AXES)
    return f"median {med}, max {mx} cm (x y z)"


def summary_rows(report: TakeReport) -> list[tuple[str, str]]:
    """The take's summary table, (what, value) rows, from its :class:`TakeSummary`, plans and
    provenance. A later stage's numbers (orientation outliers, velocity checks, DMP
    reproduction error) are a row each here."""
    s = report.summary
    if s is None:
        return [("error", report.error or "")]
    f = s.facts
    rows = [
        ("source", f.source or "—"),
        ("subject · demonstration", f"{f.subject} · {f.label or '—'}"),
        ("duration", f"{f.duration_s:.2f} s, {f.frames} frames"),
        (
            "tracked (fraction of frames Tracked)",
            ", ".join(f"{p} {_pct(f.tracked[p])}" for p in ("wrist", "hand", "thumb")),
        ),
        ("gaps between frames", f"{f.gaps} longer than 0.2 s; longest {f.longest_gap_s:.3f} s"),
        ("windows", f"{s.windows} of {report.window_s:g} s, {s.windows_without_pose} without a pose"),
        (
            "records discarded",
            f"{s.records_discarded} of {s.records_in} ({_pct(s.records_discarded / s.records_in if s.records_in else None)}); "
            f"per window mean {_pct(s.discarded_fraction.mean)}, 95th percentile {_pct(s.discarded_fraction.p95)}, "
            f"max {_pct(s.discarded_fraction.max)}",
        ),
        ("wrist range per window", _cm3(s.range_m["wrist"])),
        ("wrist std per window", _cm3(s.std_m["wrist"])),
        ("thumb range per window", _cm3(s.range_m["thumb"])),
    ]
    ik = s.ik
    if ik is not None:
        failed = ", ".join(f"{c} {r}" for r, c in sorted(ik.failures.items())) or "none failed"
        rows.append(("IK", f"{ik.solved}/{ik.poses} poses solved ({_pct(ik.success_rate)}), tip {ik.tip}; {failed}"))
        if ik.poses:
            rows.append(
                (
                    "IK residuals",
                    f"position median {ik.median_position_residual_mm:.3f} mm, max {ik.max_position_residual_mm:.3f} mm; "
                    f"orientation max {ik.max_orientation_residual_deg:.3f} deg; largest joint step {ik.max_joint_step_rad:.3f} rad"
                    + ("" if ik.first_pose_solved else "; FIRST POSE NOT SOLVED"),
                )
            )
    else:
        rows.append(("IK", "did not run"))
    if report.plans:
        rows.append(
            (
                "DMP plans",
                "; ".join(f"{p.name}: {p.waypoints} waypoints over {p.duration_s:.2f} s" for p in report.plans),
            )
        )
    acc = s.accuracy
    if acc is not None and acc.poses:
        rows.append(
            (
                "accuracy against ground truth",
                f"position RMSE {acc.position_rmse_cm:.2f} cm, orientation RMSE {acc.orientation_rmse_deg:.1f} deg "
                f"over {acc.poses} poses (offsets removed)",
            )
        )
    prov = report.provenance
    if prov:
        rows.append(
            (
                "derived file",
                f"{report.derived.name if report.derived else '—'}: code {prov.get('code_version', '?')}, "
                f"config sha256 {prov.get('config_sha256', '?')[:12]}, made {prov.get('made_at', '?')}",
            )
        )
    return rows
