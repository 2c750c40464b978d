"""Quality reports: what a take's files say about it, as numbers to show and thresholds to flag.

:func:`take_report` turns a :class:`~demoreel.replay.take_view.TakeView` (the take, its derived
file, and the cleaning stage's own verdict per record) into a :class:`TakeReport`: the
summary (:func:`demoreel.pipeline.summary.summarize`, the numbers ``process`` prints), the
take's :class:`Check` against each ``[report]`` threshold, the runs of bad windows
(:class:`BadRun`, the worst first, each with the commands that go there), the DMP plans
against the demonstration with their statuses (:class:`PlanInfo`) and, when asked for, the
take's experiments (:func:`take_experiments`, ``demoreel experiments``). It recomputes
nothing the pipeline wrote: windows, histograms, poses, IK and plans come from the derived
file. :func:`failed_report` is the
report of a take whose files could not be read. The figures are
:mod:`demoreel.replay.report.figures`; the page is :mod:`demoreel.replay.report.html`.

Times are seconds since the take's first frame (the viewer's ``time`` timeline).
"""

from __future__ import annotations

import shlex
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.derived.contents import AXES, PLAN_OK, Derived, PlanStatus
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.robot import baxter
from demoreel.pipeline.summary import TakeSummary, summarize
from demoreel.replay.take_view import TakeView, arm_order, derived_config

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport

# rho_demo at or above this: rho does not measure the early turn on the take (its reproduction's
# own orientation wanders); the same bound as demoreel.pipeline.dmp.experiments.RHO_VALID_BELOW.
RHO_VALID_BELOW = 0.30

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


def _of(part: str, name: str) -> Callable[[TakeSummary], float | None]:
    """``summary.PART.NAME``, None when the take has no ``PART`` (no ground truth, no IK, no DMP)."""
    return lambda s: None if getattr(s, part) is None else getattr(getattr(s, part), name)


def _outlier_fraction(s: TakeSummary) -> float | None:
    with_pose = s.windows - s.windows_without_pose
    return s.orientation_outlier_windows / with_pose if with_pose else None


def _plans_not_ok(s: TakeSummary) -> int | None:
    return None if s.dmp is None else len(s.dmp.plans) - s.dmp.plans_ok


# One entry per threshold: a later stage's check is one key in ReportConfig and one line here.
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
    Rule("position RMSE against ground truth", "max_position_rmse_cm", _of("accuracy", "position_rmse_cm"), unit="cm"),
    Rule(
        "orientation RMSE against ground truth",
        "max_orientation_rmse_deg",
        _of("accuracy", "orientation_rmse_deg"),
        unit="deg",
    ),
    Rule(
        "orientation step beyond the truth's",
        "max_orientation_step_excess_deg",
        _of("accuracy", "max_orientation_step_excess_deg"),
        unit="deg",
    ),
    Rule(
        "orientation spread, 95th percentile of windows",
        "max_orientation_spread_deg",
        _of("orientation_spread_deg", "p95"),
        unit="deg",
    ),
    Rule("orientation outlier windows", "max_orientation_outlier_fraction", _outlier_fraction),
    Rule(
        "IK steps over a velocity limit",
        "max_velocity_violations",
        _of("ik", "steps_over_velocity_limit"),
        unit="count",
    ),
    Rule("DMP reproduction MSE", "max_reproduction_mse_rad2", _of("dmp", "reproduction_mse_rad2"), unit="rad²"),
    Rule("DMP plans not ok", "max_plans_not_ok", _plans_not_ok, unit="count"),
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
    """A number for a table cell: ``—`` for None, metres as cm, fractions as %, counts as
    integers, ratios (``×``) with two decimals."""
    if value is None or not np.isfinite(value):
        return "—"
    if unit == "count":
        return str(int(value))
    if unit == "×":
        return f"{value:.2f}×"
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
    discarded, wrist range or std past its threshold per axis, an orientation outlier (the
    cleaning flagged it and filled it from its neighbours), the kept records' orientation
    spread past its threshold, a failed IK pose (per reason), a joint step into the window
    past ``max_joint_step_rad``, an IK step into it over a URDF velocity limit (the value is
    ``/ik/status``'s speed / limit ratio)."""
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
    spread = ws.orientation_spread_deg
    out += [
        WindowProblem("orientation outlier (filled from its neighbours)", ws.orientation_outlier.astype(bool), nan),
        WindowProblem(
            "orientation spread",
            np.nan_to_num(spread, nan=0.0) > config.window_max_orientation_spread_deg,
            spread.astype(np.float64),
            "deg",
        ),
    ]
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
        fast = ~np.asarray(st.within_velocity_limits, bool)
        ratio = np.full(k, np.nan)
        ratio[at[fast]] = st.max_speed_ratio[fast]
        out.append(WindowProblem("IK step over a velocity limit", np.isfinite(ratio), ratio, "×"))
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
            from demoreel.pipeline.robot import kinematics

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
    """A plan against the demonstration it came from: its status (``/dmp/plan/NAME/status``:
    the query, ok or why not, and its measures), its size, and how far its start and goal are
    from the demonstration's (joint space: the first and last IK solutions; endpoint: the
    first and last ``/clean/pose``), which is what a generalisation asks for. A plan whose IK
    failed has a status and no trajectory: ``waypoints`` 0 and the rest None."""

    name: str
    status: PlanStatus | None
    waypoints: int
    duration_s: float | None
    start_s: float | None
    start_change_rad: float | None
    goal_change_rad: float | None
    start_shift_m: tuple[float, float, float] | None
    goal_shift_m: tuple[float, float, float] | None
    endpoint_from: str

    @property
    def ok(self) -> bool | None:
        """Whether its status is ``ok`` (None without a status)."""
        return None if self.status is None else self.status.status == PLAN_OK


def plan_info(view: TakeView, name: str, track: PlanTrack | None) -> PlanInfo:
    d = view.derived
    status = (d.dmp_plan_status or {}).get(name)
    if track is None or not len(track.q_rad):
        return PlanInfo(name, status, 0, None, None, None, None, None, None, "")
    q, xyz = track.q_rad, track.endpoint_m
    src_q = None
    if d.ik_joint_states is not None and len(d.ik_joint_states):
        src_q = arm_order(d.ik_joint_states.name, d.ik_joint_states.position, d.path, "/ik/joint_states")
    src_p = d.pose.position if len(d.pose) else None
    change = lambda i: None if src_q is None else float(np.abs(q[i] - src_q[i]).max())
    shift = lambda i: None if src_p is None or not len(xyz) else tuple(float(v) for v in xyz[i] - src_p[i])
    return PlanInfo(
        name=name,
        status=status,
        waypoints=len(q),
        duration_s=float(track.time_s[-1] - track.time_s[0]),
        start_s=float(track.time_s[0]),
        start_change_rad=change(0),
        goal_change_rad=change(-1),
        start_shift_m=shift(0),
        goal_shift_m=shift(-1),
        endpoint_from=track.endpoint_from,
    )


def plan_infos(view: TakeView, tracks: Mapping[str, PlanTrack]) -> tuple[PlanInfo, ...]:
    """Every plan of the take, by name: those with a trajectory and those with only a status."""
    names = sorted(set(tracks) | set(view.derived.dmp_plan_status or {}))
    return tuple(plan_info(view, n, tracks.get(n)) for n in names)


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
) -> TakeReport:
    """The report of a take with its derived file (``view.derived`` must not be None);
    ``experiments``: its experiments report, or why there is none."""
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
        plans=plan_infos(view, tracks),
        experiments=None if isinstance(experiments, str) else experiments,
        experiments_note=experiments if isinstance(experiments, str) else "",
        provenance=dict(d.provenance),
        window_s=made_with.clean.window_s,
    )


def take_experiments(view: TakeView) -> ExperimentsReport | str:
    """``demoreel experiments`` on the take's derived file (every query planned, one batched
    IK solve: 1-6 s of CPU), or why it cannot run."""
    from demoreel.pipeline.dmp.experiments import run_experiments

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
    ("IK steps over velocity limit", "ik_steps_over_velocity_limit", "count"),
    ("IK fastest / limit", "ik_max_speed_ratio", ""),
    ("orientation outliers", "orientation_outlier_windows", "count"),
    ("orientation spread median", "orientation_spread_median_deg", "deg"),
    ("position RMSE", "position_rmse_cm", "cm"),
    ("orientation RMSE", "orientation_rmse_deg", "deg"),
    ("max orientation step", "max_orientation_step_deg", "deg"),
    ("DMP basis", "dmp_basis_functions", "count"),
    ("DMP reproduction MSE", "dmp_reproduction_mse_rad2", "rad²"),
    ("ρ demo", "dmp_rho_demo", "num"),
    ("plans", "plans", "count"),
    ("plans ok", "dmp_plans_ok", "count"),
    ("flags", "flags", "count"),
)


def table_row(report: TakeReport) -> dict[str, str | int | float | None]:
    """The archive table's values of one take: its summary row plus ``plans`` (every plan,
    with a status or not) and ``flags``."""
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


def _deg3(d) -> str:
    """Median, 95th percentile and max of a :class:`Distribution` in degrees."""
    f = lambda v: "—" if v is None else f"{v:.1f}"
    return f"median {f(d.median)}, 95th percentile {f(d.p95)}, max {f(d.max)} deg"


def _num(v: float | None, spec: str) -> str:
    return "—" if v is None or not np.isfinite(v) else format(v, spec)


def _ik_rows(ik) -> list[tuple[str, str]]:
    failed = ", ".join(f"{c} {r}" for r, c in sorted(ik.failures.items())) or "none failed"
    rows = [("IK", f"{ik.solved}/{ik.poses} poses solved ({_pct(ik.success_rate)}), tip {ik.tip}; {failed}")]
    if ik.poses:
        rows.append(
            (
                "IK residuals",
                f"position median {ik.median_position_residual_mm:.3f} mm, max {ik.max_position_residual_mm:.3f} mm; "
                f"orientation max {ik.max_orientation_residual_deg:.3f} deg; largest joint step {ik.max_joint_step_rad:.3f} rad"
                + ("" if ik.first_pose_solved else "; FIRST POSE NOT SOLVED"),
            )
        )
    if ik.steps_over_velocity_limit is not None and ik.poses > 1:
        rows.append(
            (
                "IK joint speeds",
                f"{ik.steps_over_velocity_limit} of {ik.poses - 1} steps over a URDF velocity limit; fastest "
                f"{ik.worst_joint} {ik.worst_joint_speed_rad_s:.2f} rad/s ({_pct(ik.max_speed_ratio)} of its "
                f"{ik.worst_joint_limit_rad_s:g} rad/s limit); fastest of any joint {ik.max_joint_speed_rad_s:.2f} rad/s",
            )
        )
    return rows


def plan_text(p: PlanStatus) -> str:
    """A plan's status in a few words: ``ok (joint, config; rho 0.36, relative 0.01)``."""
    why = f": {p.detail}" if p.detail and p.status != PLAN_OK else ""
    rho = f"; ρ {_num(p.rho, '.2f')}, relative {_num(p.rho_relative, '.2f')}" if np.isfinite(p.joint_mse_rad2) else ""
    return f"{p.status}{why} ({p.mode}, {p.source}{rho})"


def _dmp_rows(report: TakeReport) -> list[tuple[str, str]]:
    dmp = report.summary.dmp
    if dmp is None:
        rows = [("DMP", "no model in the derived file (the [dmp] stage did not run, or IK solved fewer than 2 poses)")]
    else:
        rho = _num(dmp.rho_demo, ".3f")
        if dmp.rho_demo is not None and dmp.rho_demo >= RHO_VALID_BELOW:
            rho += " (≥ 0.3: on this take ρ does not measure the early turn; ρ relative does)"
        rows = [
            (
                "DMP",
                f"{dmp.basis_functions} basis functions per joint ({dmp.basis_reason or 'no reason recorded'}), "
                f"τ {dmp.tau_s:.2f} s, {dmp.samples} samples ({dmp.interpolated} interpolated); reproduction MSE "
                f"{_num(dmp.reproduction_mse_rad2, '.4g')} rad², goal error {_pct(dmp.goal_error_fraction)} of a "
                f"joint's range; ρ_demo {rho}",
            )
        ]
    with_status = [p for p in report.plans if p.status is not None]
    if with_status:
        ok = sum(bool(p.ok) for p in with_status)
        rows.append(
            (
                "DMP plans",
                f"{ok} of {len(with_status)} ok; " + "; ".join(f"{p.name} {plan_text(p.status)}" for p in with_status),
            )
        )
    other = [p for p in report.plans if p.status is None]
    if other:
        rows.append(
            (
                "DMP plans without a status",
                "; ".join(f"{p.name}: {p.waypoints} waypoints over {p.duration_s:.2f} s" for p in other),
            )
        )
    ex = report.experiments
    if ex is not None:
        n = len(ex.experiments)
        joint = sum(e.joint.status == PLAN_OK for e in ex.experiments)
        cart = sum(e.cartesian.status == PLAN_OK for e in ex.experiments)
        text = f"{n} queries for {ex.label or 'an unlabelled take'}: joint mode {joint} ok, cartesian {cart} ok"
        if ex.goals is not None:
            g = ex.goals
            text += (
                f"; early-turn goals (cartesian, {g.measure}): ρ {g.rho}/{g.queries}, final error {g.final_error}/"
                f"{g.queries}, limits {g.limits}/{g.queries}, velocity jumps {g.continuity}/{g.queries}"
            )
        rows.append(("experiments", text))
    elif report.experiments_note:
        rows.append(("experiments", report.experiments_note))
    return rows


def summary_rows(report: TakeReport) -> list[tuple[str, str]]:
    """The take's summary table, (what, value) rows, from its :class:`TakeSummary`, plans,
    experiments and provenance."""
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
        (
            "hand orientation",
            f"{s.orientation_outlier_windows} outlier windows of {s.windows - s.windows_without_pose} with a pose "
            f"(orientation filled from their neighbours); kept records' spread per window "
            + _deg3(s.orientation_spread_deg),
        ),
    ]
    rows += _ik_rows(s.ik) if s.ik is not None else [("IK", "did not run")]
    rows += _dmp_rows(report)
    acc = s.accuracy
    if acc is not None and acc.poses:
        text = (
            f"position RMSE {acc.position_rmse_cm:.2f} cm, orientation RMSE {acc.orientation_rmse_deg:.1f} deg "
            f"over {acc.poses} poses (offsets removed)"
        )
        if acc.max_orientation_step_deg is not None:
            text += (
                f"; largest orientation step between poses {acc.max_orientation_step_deg:.1f} deg (the truth's "
                f"{acc.truth_max_orientation_step_deg:.1f} deg; at most {acc.max_orientation_step_excess_deg:.1f} deg "
                "beyond the truth's over a step)"
            )
        rows.append(("accuracy against ground truth", text))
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
