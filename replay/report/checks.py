"""A take's checks against the ``[report]`` thresholds: one :class:`Rule` per threshold in
:data:`RULES`, each a number of the take's summary; a take crossing one is flagged."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.contents import AXES
from demoreel.pipeline.summary import TakeSummary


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
    # A threshold the summary itself carries (a task's, set when it was learned), in place of
    # the [report] key's.
    limit: Callable[[TakeSummary], float | None] | None = None


def _wrist_std_p95(s: TakeSummary) -> float | None:
    values = [p for p in (s.std_m["wrist"][a].p95 for a in AXES) if p is not None]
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
    Rule(
        "frames of other bodies (dropped)", "max_other_body_frames", lambda s: s.facts.other_body_frames, unit="count"
    ),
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
    Rule(
        "task outlier: leave-one-out score",
        "[task] outlier_z",
        lambda s: None if s.task is None else s.task.score,
        "min",
        unit="sd",
        limit=lambda s: None if s.task is None else -s.task.threshold,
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
        if self.value is None or not self.flagged:
            return 0.0
        if self.unit == "sd":  # a score below a negative threshold: times past it
            return abs(self.value / self.threshold) if self.threshold else float("inf")
        num, den = (self.value, self.threshold) if self.kind == "max" else (self.threshold, self.value)
        return num / den if den > 0 else float("inf")

    def text(self) -> str:
        """E.g. ``discarded fraction, mean per window 0.42 > 0.3 ([report] max_discarded_fraction)``."""
        sign = (">" if self.kind == "max" else "<") if self.flagged else ("≤" if self.kind == "max" else "≥")
        return f"{self.label} {fmt(self.value, self.unit)} {sign} {fmt(self.threshold, self.unit)}"


def checks(summary: TakeSummary, config: ReportConfig) -> tuple[Check, ...]:
    """Every :data:`RULES` entry applied to ``summary``."""
    out = []
    for r in RULES:
        if r.limit is not None:
            limit = r.limit(summary)
            if limit is not None:
                out.append(Check(r.label, r.key, r.value(summary), limit, r.kind, r.unit))
        elif r.key in config.__dataclass_fields__:
            out.append(Check(r.label, r.key, r.value(summary), getattr(config, r.key), r.kind, r.unit))
    return tuple(out)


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
