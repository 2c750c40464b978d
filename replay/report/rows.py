"""A take's report as table rows: the archive table's row (:func:`table_row`, from the summary's
row) and the take's summary table (:func:`summary_rows`), formatted from the summary."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from demoreel.pipeline.contents import AXES, PLAN_OK, PlanStatus
from demoreel.pipeline.dmp.experiments import RHO_VALID_BELOW
from demoreel.pipeline.ik.summary import IkSummary
from demoreel.pipeline.summary import Distribution
from demoreel.replay.report.take import TakeReport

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
    ("task score", "task_score", "num"),
    ("task outlier", "task_outlier", "count"),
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


def _cm3(d: Mapping[str, Distribution]) -> str:
    """Median and max of the x, y, z :class:`Distribution` of a statistic, cm."""
    med = " ".join("—" if m is None else f"{100 * m:.2f}" for m in (d[a].median for a in AXES))
    mx = " ".join("—" if m is None else f"{100 * m:.2f}" for m in (d[a].max for a in AXES))
    return f"median {med}, max {mx} cm (x y z)"


def _deg3(d: Distribution) -> str:
    """Median, 95th percentile and max of a :class:`Distribution` in degrees."""
    f = lambda v: "—" if v is None else f"{v:.1f}"
    return f"median {f(d.median)}, 95th percentile {f(d.p95)}, max {f(d.max)} deg"


def _num(v: float | None, spec: str) -> str:
    return "—" if v is None or not np.isfinite(v) else format(v, spec)


def _ik_rows(ik: IkSummary) -> list[tuple[str, str]]:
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
    dmp = report.summary.dmp if report.summary is not None else None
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
                f"{ok} of {len(with_status)} ok; "
                + "; ".join(f"{p.name} {plan_text(st)}" for p in with_status if (st := p.status) is not None),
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
    if s.task is not None:
        t = s.task
        verdict = f"an outlier: {t.reason}" if t.outlier else "not an outlier"
        rows.append(("task", f"{t.task}: score {t.score:.1f} (outlier below -{t.threshold:g}); {verdict}"))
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
