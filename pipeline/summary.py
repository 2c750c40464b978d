"""One take's summary: the numbers ``process`` prints, the report shows and an archive tabulates.

:func:`summarize` reads everything from the take and its derived arrays (never from a stage's
in-memory statistics), so a fresh derived file and an up-to-date one that was skipped report
alike. :class:`TakeSummary` has two forms: :meth:`TakeSummary.to_json`, the nested object of
``process --json``, and :meth:`TakeSummary.row`, one flat row whose column names carry their
units (:data:`COLUMNS`), for tables such as an archive's ``summary.parquet``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from demoreel.pipeline.clean.accuracy import Accuracy, accuracy
from demoreel.pipeline.config import REPRODUCE, PipelineConfig
from demoreel.pipeline.contents import AXES, PLAN_OK, POINTS, Derived, Histogram, PlanStatus
from demoreel.pipeline.dmp.learn import joint_demonstration
from demoreel.pipeline.ik.summary import IkSummary, ik_summary
from demoreel.pipeline.robot import kinematics
from demoreel.pipeline.taskfile.contents import TASK_COLUMNS, TaskVerdict
from demoreel.schemas.arrays import first_body
from demoreel.schemas.take import GAP_S, Take, frame_gaps, tracking_fractions

# The tracked points of POINTS as Kinect v2 joints.
_POINT_JOINTS = {"wrist": "WristRight", "hand": "HandRight", "thumb": "ThumbRight"}


@dataclass(frozen=True)
class Distribution:
    """Mean, median, 95th percentile and maximum of the finite values of a statistic (None
    when there are none)."""

    mean: float | None
    median: float | None
    p95: float | None
    max: float | None

    @classmethod
    def of(cls, values: np.ndarray) -> Distribution:
        v = np.asarray(values, np.float64)
        v = v[np.isfinite(v)]
        if not v.size:
            return cls(None, None, None, None)
        return cls(float(v.mean()), float(np.median(v)), float(np.percentile(v, 95)), float(v.max()))

    def to_json(self) -> dict[str, float | None]:
        return {"mean": self.mean, "median": self.median, "p95": self.p95, "max": self.max}


@dataclass(frozen=True)
class TakeFacts:
    """What the take itself says: who and what, how long, how well the hand was tracked.

    Attributes
    ----------
    label, subject, source : the ``take`` metadata record's
    frames : frames in ``/skeleton``
    bodies : distinct tracker bodies among them (a take follows one: the first frame's)
    other_body_frames : frames of the other bodies, which the cleaning drops
    duration_s : device time from the first frame to the last, seconds
    tracked : fraction of frames Tracked, per point ``wrist``, ``hand``, ``thumb`` (None when
        the layout lacks the joint)
    gaps : consecutive frames more than ``GAP_S`` apart
    longest_gap_s : the longest time between consecutive frames, seconds
    """

    label: str
    subject: str
    source: str
    frames: int
    bodies: int
    other_body_frames: int
    duration_s: float
    tracked: Mapping[str, float | None]
    gaps: int
    longest_gap_s: float

    @classmethod
    def of(cls, take: Take) -> TakeFacts:
        t = take.time_s
        fractions = tracking_fractions(take.skeleton.tracking_state, take.joint_names)
        return cls(
            label=take.meta.label,
            subject=take.meta.subject,
            source=take.meta.source,
            frames=len(take.skeleton),
            bodies=len(np.unique(take.skeleton.body_id)),
            other_body_frames=int((~first_body(take.skeleton.body_id)).sum()),
            duration_s=float(t[-1]) if len(t) else 0.0,
            tracked={p: fractions[j]["tracked"] if j in fractions else None for p, j in _POINT_JOINTS.items()},
            gaps=len(frame_gaps(t, GAP_S)),
            longest_gap_s=float(np.diff(t).max()) if len(t) > 1 else 0.0,
        )


@dataclass(frozen=True)
class DmpSummary:
    """The DMP stage's outcome for one take, from its derived file.

    Attributes
    ----------
    basis_functions, basis_reason : the basis count and how it was chosen
    tau_s : the demonstration's length, seconds
    samples, interpolated : demonstration samples, and those filled in (no pose, or IK failed)
    reproduction_mse_rad2 : the ``reproduce`` plan's squared joint error against the IK joints
    goal_error_fraction : its largest |q(tau) - goal| as a fraction of the joint's range
    rho_demo : the early-turn measure of the ``reproduce`` plan
    plans : every plan's :class:`~demoreel.pipeline.contents.PlanStatus` by name
    """

    basis_functions: int
    basis_reason: str
    tau_s: float
    samples: int
    interpolated: int
    reproduction_mse_rad2: float | None
    goal_error_fraction: float | None
    rho_demo: float | None
    plans: Mapping[str, PlanStatus]

    @property
    def plans_ok(self) -> int:
        return sum(p.status == PLAN_OK for p in self.plans.values())

    def to_json(self) -> dict:
        return {
            "basis_functions": self.basis_functions,
            "basis_reason": self.basis_reason,
            "tau_s": self.tau_s,
            "samples": self.samples,
            "interpolated": self.interpolated,
            "reproduction_mse_rad2": self.reproduction_mse_rad2,
            "goal_error_fraction": self.goal_error_fraction,
            "rho_demo": self.rho_demo,
            "plans": {n: _plan_json(p) for n, p in self.plans.items()},
        }


# The PlanStatus fields the summary reports per plan.
_PLAN_FIELDS = (
    "status", "mode", "source", "detail", "joint_mse_rad2", "final_position_error_m", "final_orientation_error_deg",
    "max_joint_speed_rad_s", "translation_done_s", "rho", "rho_relative", "max_velocity_jump_fraction",
)  # fmt: skip


def json_safe(value: Any) -> Any:
    """``value`` (nested dicts, lists, numbers) with every non-finite float as None: NaN and
    infinity are not JSON, and "no value" is what they mean here."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _finite(x: float) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _plan_json(p: PlanStatus) -> dict:
    return {k: _finite(getattr(p, k)) if isinstance(getattr(p, k), float) else getattr(p, k) for k in _PLAN_FIELDS}


def dmp_summary(derived: Derived, limits_rad: np.ndarray) -> DmpSummary | None:
    """The :class:`DmpSummary` of a derived file's DMP channels (None without a model)."""
    model = derived.dmp_model
    if model is None or derived.ik_joint_states is None:
        return None
    demo = joint_demonstration(derived.ik_joint_states, derived.ik_status, derived.windows)
    status = derived.dmp_plan_status or {}
    rep = status.get(REPRODUCE)
    plan = (derived.dmp_plans or {}).get(REPRODUCE)
    end = None
    if plan is not None and len(plan.positions):
        end = float(np.max(np.abs(plan.positions[-1] - model.goal) / (limits_rad[:, 1] - limits_rad[:, 0])))
    return DmpSummary(
        basis_functions=len(model.centres),
        basis_reason=model.basis_reason,
        tau_s=model.tau_s,
        samples=len(demo),
        interpolated=int((~demo.measured).sum()),
        reproduction_mse_rad2=None if rep is None else _finite(rep.joint_mse_rad2),
        goal_error_fraction=end,
        rho_demo=None if rep is None else _finite(rep.rho),
        plans=dict(status),
    )


@dataclass(frozen=True)
class TakeSummary:
    """Cleaning statistics, accuracy and IK of one take, from its files.

    Attributes
    ----------
    facts : :class:`TakeFacts` of the take
    windows, windows_without_pose : windows of ``/clean/windows``, and those without a pose
    records_in, records_discarded : records over all windows
    discarded_fraction : its :class:`Distribution` over windows with records (fraction, 1)
    discarded_histogram : the ``discarded_fraction`` histogram of ``/clean/histograms``
    range_m, std_m : per point (``wrist``, ``hand``, ``thumb``) and axis (``x``, ``y``, ``z``)
        the :class:`Distribution` over windows with a pose of the max - min range and the
        population std, metres, robot frame
    orientation_outlier_windows : windows whose orientation was an outlier (filled from its
        neighbours)
    orientation_spread_deg : :class:`Distribution` over windows with a pose of the kept
        records' angular spread around the window's orientation, degrees
    accuracy : against ``/ground_truth/pose`` (synthetic takes), else None
    ik : the IK summary when the stage ran, else None
    dmp : the DMP summary when the stage ran, else None
    task : the take's verdict in a task that lists it (``demoreel learn``), else None
    """

    facts: TakeFacts
    windows: int
    windows_without_pose: int
    records_in: int
    records_discarded: int
    discarded_fraction: Distribution
    discarded_histogram: Histogram | None
    range_m: Mapping[str, Mapping[str, Distribution]]
    std_m: Mapping[str, Mapping[str, Distribution]]
    orientation_outlier_windows: int
    orientation_spread_deg: Distribution
    accuracy: Accuracy | None
    ik: IkSummary | None
    dmp: DmpSummary | None = None
    task: TaskVerdict | None = None

    def to_json(self) -> dict:
        """The nested form ``process --json`` prints per take."""
        h = self.discarded_histogram
        out: dict = {
            "windows": self.windows,
            "windows_without_pose": self.windows_without_pose,
            "records_in": self.records_in,
            "records_discarded": self.records_discarded,
            "discarded_fraction": {
                **self.discarded_fraction.to_json(),
                "histogram": None if h is None else {"bin_edges": h.bin_edges.tolist(), "counts": h.counts.tolist()},
            },
            "range_m": {p: {a: d.to_json() for a, d in axes.items()} for p, axes in self.range_m.items()},
            "std_m": {p: {a: d.to_json() for a, d in axes.items()} for p, axes in self.std_m.items()},
            "orientation_outlier_windows": self.orientation_outlier_windows,
            "orientation_spread_deg": self.orientation_spread_deg.to_json(),
        }
        if self.accuracy is not None:
            out["accuracy"] = self.accuracy.to_json()
        if self.ik is not None:
            out["ik"] = self.ik.to_json()
        if self.dmp is not None:
            out["dmp"] = self.dmp.to_json()
        if self.task is not None:
            out["task"] = self.task.columns()
        return json_safe(out)

    def row(self) -> dict[str, str | int | float | bool | None]:
        """One flat row, in :data:`COLUMNS` order; None where a value does not apply."""
        f, acc, ik = self.facts, self.accuracy, self.ik
        row: dict[str, str | int | float | bool | None] = {
            "label": f.label,
            "subject": f.subject,
            "source": f.source,
            "frames": f.frames,
            "bodies": f.bodies,
            "other_body_frames": f.other_body_frames,
            "duration_s": f.duration_s,
            **{f"{p}_tracked_fraction": f.tracked[p] for p in POINTS},
            "gaps": f.gaps,
            "longest_gap_s": f.longest_gap_s,
            "windows": self.windows,
            "windows_without_pose": self.windows_without_pose,
            "records_in": self.records_in,
            "records_discarded": self.records_discarded,
            **{f"discarded_fraction_{k}": v for k, v in self.discarded_fraction.to_json().items()},
        }
        for kind, table in (("range", self.range_m), ("std", self.std_m)):
            for p in POINTS:
                for a in AXES:
                    row[f"{p}_{kind}_{a}_median_m"] = table[p][a].median
                    row[f"{p}_{kind}_{a}_max_m"] = table[p][a].max
        row["orientation_outlier_windows"] = self.orientation_outlier_windows
        row["orientation_spread_median_deg"] = self.orientation_spread_deg.median
        row["orientation_spread_max_deg"] = self.orientation_spread_deg.max
        row["position_rmse_cm"] = None if acc is None else acc.position_rmse_cm
        row["orientation_rmse_deg"] = None if acc is None else acc.orientation_rmse_deg
        row["max_orientation_step_deg"] = None if acc is None else acc.max_orientation_step_deg
        row["truth_max_orientation_step_deg"] = None if acc is None else acc.truth_max_orientation_step_deg
        row["max_orientation_step_excess_deg"] = None if acc is None else acc.max_orientation_step_excess_deg
        row["ik_tip"] = None if ik is None else ik.tip
        row["ik_poses"] = None if ik is None else ik.poses
        row["ik_solved"] = None if ik is None else ik.solved
        row["ik_success_rate"] = None if ik is None else ik.success_rate
        row["ik_failures"] = None if ik is None else ",".join(f"{r}:{c}" for r, c in sorted(ik.failures.items()))
        row["ik_first_pose_solved"] = None if ik is None else ik.first_pose_solved
        row["ik_max_position_residual_mm"] = None if ik is None else ik.max_position_residual_mm
        row["ik_max_orientation_residual_deg"] = None if ik is None else ik.max_orientation_residual_deg
        row["ik_max_joint_step_rad"] = None if ik is None else ik.max_joint_step_rad
        row["ik_steps_over_velocity_limit"] = None if ik is None else ik.steps_over_velocity_limit
        row["ik_max_speed_ratio"] = None if ik is None else ik.max_speed_ratio
        row["ik_worst_joint"] = None if ik is None else ik.worst_joint
        row["ik_worst_joint_speed_rad_s"] = None if ik is None else ik.worst_joint_speed_rad_s
        row["ik_max_joint_speed_rad_s"] = None if ik is None else ik.max_joint_speed_rad_s
        dmp = self.dmp
        row["dmp_basis_functions"] = None if dmp is None else dmp.basis_functions
        row["dmp_tau_s"] = None if dmp is None else dmp.tau_s
        row["dmp_interpolated_samples"] = None if dmp is None else dmp.interpolated
        row["dmp_reproduction_mse_rad2"] = None if dmp is None else dmp.reproduction_mse_rad2
        row["dmp_goal_error_fraction"] = None if dmp is None else dmp.goal_error_fraction
        row["dmp_rho_demo"] = None if dmp is None else dmp.rho_demo
        row["dmp_plans"] = None if dmp is None else len(dmp.plans)
        row["dmp_plans_ok"] = None if dmp is None else dmp.plans_ok
        row["dmp_plan_statuses"] = None if dmp is None else ",".join(f"{n}:{p.status}" for n, p in dmp.plans.items())
        row.update(task_columns(self.task))
        return {c: row[c] for c in COLUMNS}


def _columns() -> tuple[str, ...]:
    per_point = [
        f"{p}_{k}_{a}_{s}_m" for k in ("range", "std") for p in POINTS for a in AXES for s in ("median", "max")
    ]
    return (
        "label",
        "subject",
        "source",
        "frames",
        "bodies",
        "other_body_frames",
        "duration_s",
        *(f"{p}_tracked_fraction" for p in POINTS),
        "gaps",
        "longest_gap_s",
        "windows",
        "windows_without_pose",
        "records_in",
        "records_discarded",
        *(f"discarded_fraction_{k}" for k in ("mean", "median", "p95", "max")),
        *per_point,
        "orientation_outlier_windows",
        "orientation_spread_median_deg",
        "orientation_spread_max_deg",
        "position_rmse_cm",
        "orientation_rmse_deg",
        "max_orientation_step_deg",
        "truth_max_orientation_step_deg",
        "max_orientation_step_excess_deg",
        "ik_tip",
        "ik_poses",
        "ik_solved",
        "ik_success_rate",
        "ik_failures",
        "ik_first_pose_solved",
        "ik_max_position_residual_mm",
        "ik_max_orientation_residual_deg",
        "ik_max_joint_step_rad",
        "ik_steps_over_velocity_limit",
        "ik_max_speed_ratio",
        "ik_worst_joint",
        "ik_worst_joint_speed_rad_s",
        "ik_max_joint_speed_rad_s",
        "dmp_basis_functions",
        "dmp_tau_s",
        "dmp_interpolated_samples",
        "dmp_reproduction_mse_rad2",
        "dmp_goal_error_fraction",
        "dmp_rho_demo",
        "dmp_plans",
        "dmp_plans_ok",
        "dmp_plan_statuses",
        *TASK_COLUMNS,
    )


# The columns of TakeSummary.row(), in order. A name ends in its unit (_s, _m, _cm, _deg, _mm,
# _rad, _rad_s, _rad2; _fraction and _rate are fractions of 1; _ratio a ratio); counts, text and rho (a ratio) have none.
COLUMNS: tuple[str, ...] = _columns()


def task_columns(verdict: TaskVerdict | None) -> dict[str, str | float | bool | None]:
    """The task columns of a row: a take's verdict in a task, or empty."""
    return verdict.columns() if verdict is not None else dict.fromkeys(TASK_COLUMNS)


def summarize(take: Take, derived: Derived, config: PipelineConfig, task: TaskVerdict | None = None) -> TakeSummary:
    """The :class:`TakeSummary` of a take and its derived arrays (made with ``config``);
    ``task``: its verdict in a task that lists it."""
    ws = derived.windows
    tables = {}
    for kind, arr in (("range", ws.range_m), ("std", ws.std_m)):
        sel = arr[ws.has_pose]
        tables[kind] = {p: {a: Distribution.of(sel[:, i, j]) for j, a in enumerate(AXES)} for i, p in enumerate(POINTS)}
    gt = take.ground_truth
    st, js = derived.ik_status, derived.ik_joint_states
    return TakeSummary(
        facts=TakeFacts.of(take),
        windows=len(ws),
        windows_without_pose=int((~ws.has_pose).sum()),
        records_in=int(ws.records_in.sum()),
        records_discarded=int(ws.records_discarded.sum()),
        discarded_fraction=Distribution.of(ws.discarded_fraction[ws.records_in > 0]),
        discarded_histogram=derived.histograms.get("discarded_fraction"),
        range_m=tables["range"],
        std_m=tables["std"],
        orientation_outlier_windows=int(ws.orientation_outlier.sum()),
        orientation_spread_deg=Distribution.of(ws.orientation_spread_deg[ws.has_pose]),
        accuracy=None if gt is None else accuracy(derived.pose, gt, config.clean.offsets),
        ik=None
        if st is None or js is None  # together or neither (check_derived)
        else ik_summary(
            st.success, st.position_residual_m, st.orientation_residual_deg, st.reason, js.position, st.tip, st.stamp_ns
        ),
        dmp=dmp_summary(derived, kinematics.baxter_right_arm(st.tip if st is not None else "right_gripper").limits_rad)
        if derived.dmp_model is not None
        else None,
        task=task,
    )


def _solved(s: TakeSummary) -> tuple[int, int]:
    return (0, 0) if s.ik is None else (s.ik.solved, s.ik.poses)


def regressions(old: TakeSummary, new: TakeSummary) -> tuple[str, ...]:
    """How ``new`` is worse than ``old`` by the summary's own measures, one phrase each: IK
    solved a smaller share of the poses, the DMP model is lost, plans that were ``ok`` no longer
    are. Empty when it is no worse (other numbers change with any config and are not judged)."""
    out = []
    (a, n), (b, m) = _solved(old), _solved(new)
    if new.ik is None and a:
        out.append(f"no IK (the [ik] stage is off), the old file solved {a} of {n} poses")
    elif b * max(n, 1) < a * max(m, 1):  # b/m < a/n, without dividing by 0
        out.append(f"IK solved {b} of {m} poses, the old file {a} of {n}")
    if old.dmp is not None and new.dmp is None:
        out.append("no DMP model, the old file has one")
    elif old.dmp is not None and new.dmp is not None:
        lost = [
            f"{name} {new.dmp.plans[name].status}"
            for name, plan in old.dmp.plans.items()
            if plan.status == PLAN_OK and name in new.dmp.plans and new.dmp.plans[name].status != PLAN_OK
        ]
        if lost:
            out.append("plans no longer ok: " + ", ".join(lost))
    return tuple(out)
