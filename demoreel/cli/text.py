"""Results as terminal text: the lines and tables ``process``, ``plan``, ``experiments`` and the
demo print, each formatting a library result (a summary, a status, a report) it is given."""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING

from demoreel.pipeline.clean.accuracy import Accuracy
from demoreel.pipeline.contents import PlanStatus
from demoreel.pipeline.ik.summary import IkSummary
from demoreel.pipeline.runner import ProcessResult
from demoreel.pipeline.summary import DmpSummary

if TYPE_CHECKING:
    from rich.table import Table

    from demoreel.pipeline.dmp.experiments import ExperimentsReport
    from demoreel.pipeline.task.learn import TaskStats
    from demoreel.pipeline.taskfile.contents import Task


def _cm(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f}"


def _step(acc: Accuracy | None) -> str:
    """The largest orientation change between consecutive poses and the truth's own."""
    if acc is None or acc.max_orientation_step_deg is None:
        return "-"
    return f"{acc.max_orientation_step_deg:.1f} ({acc.truth_max_orientation_step_deg:.1f})"


def cleaning_table(results: list[ProcessResult]) -> Table:
    from rich.table import Table

    table = Table(title="cleaning", title_justify="left")
    # medians over windows; RMSE against ground truth where the take has it
    for col in (
        "take",
        "windows",
        "no pose",
        "records",
        "discarded",
        "disc/win mean max",
        "wrist std cm x y z",
        "thumb range cm x y z",
        "RMSE cm",
        "RMSE deg",
        "max step deg (truth)",
        "outliers",
    ):
        table.add_column(col, justify="left" if col == "take" else "right")
    for r in results:
        s = r.summary
        frac, acc = s.discarded_fraction, s.accuracy
        wstd = " ".join(_cm(s.std_m["wrist"][a].median) for a in "xyz")
        trng = " ".join(_cm(s.range_m["thumb"][a].median) for a in "xyz")
        pos, ori = (None, None) if acc is None else (acc.position_rmse_cm, acc.orientation_rmse_deg)
        table.add_row(
            r.take.name + (" (up to date)" if r.skipped else ""),
            str(s.windows),
            str(s.windows_without_pose),
            str(s.records_in),
            str(s.records_discarded),
            "-" if frac.mean is None else f"{frac.mean:.2f} {frac.max:.2f}",
            wstd,
            trng,
            "-" if pos is None else f"{pos:.2f}",
            "-" if ori is None else f"{ori:.1f}",
            _step(acc),
            str(s.orientation_outlier_windows),
        )
    return table


def dmp_line(name: str, dmp: DmpSummary) -> str:
    """One line of DMP results for a take: the model, the reproduction and every plan's status."""
    mse = "-" if dmp.reproduction_mse_rad2 is None else f"{dmp.reproduction_mse_rad2:.4f}"
    end = "-" if dmp.goal_error_fraction is None else f"{100 * dmp.goal_error_fraction:.2f}%"
    plans = ", ".join(f"{n} {p.status}" + (f" ({p.detail})" if p.detail else "") for n, p in dmp.plans.items())
    filled = f", {dmp.interpolated} interpolated" if dmp.interpolated else ""
    return (
        f"dmp {name}: {dmp.basis_functions} basis functions over {dmp.tau_s:.1f} s ({dmp.samples} samples{filled}), "
        f"reproduction MSE {mse} rad^2, goal error {end} of a joint's range; plans: {plans}"
    )


def ik_line(name: str, ik: IkSummary) -> str:
    """One line of IK results for a take; says so plainly when the first pose failed."""
    line = f"ik {name}: {ik.solved}/{ik.poses} poses solved ({ik.tip})"
    if ik.poses:
        line += (
            f", max residual {ik.max_position_residual_mm:.2f} mm {ik.max_orientation_residual_deg:.2f} deg,"
            f" max joint step {ik.max_joint_step_rad:.2f} rad"
        )
    if ik.steps_over_velocity_limit is not None and ik.max_speed_ratio is not None and ik.poses > 1:
        line += (
            f"; {ik.steps_over_velocity_limit} of {ik.poses - 1} steps over the velocity limit, fastest"
            f" {ik.worst_joint} {ik.worst_joint_speed_rad_s:.2f} rad/s ({100 * ik.max_speed_ratio:.0f}% of"
            f" {ik.worst_joint_limit_rad_s:g})"
        )
    if ik.failures:
        line += ", failed: " + ", ".join(f"{c} {r}" for r, c in ik.failures.items())
    if ik.first_pose_solved is False:
        line += "; FIRST POSE NOT SOLVED"
    return line


def _f(x: float, fmt: str) -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


def status_line(st: PlanStatus) -> str:
    """One line about a plan: its status, and its measures when it has a trajectory."""
    line = f"plan {st.name} ({st.mode}): {st.status}"
    if st.detail:
        line += f" ({st.detail})"
    if math.isfinite(st.joint_mse_rad2):
        line += (
            f"; joint MSE {st.joint_mse_rad2:.4f} rad^2, final error {1000 * st.final_position_error_m:.1f} mm "
            f"{st.final_orientation_error_deg:.2f} deg, max joint speed {st.max_joint_speed_rad_s:.2f} rad/s, "
            f"t_T {st.translation_done_s:.2f} s, rho {_f(st.rho, '.2f')} (relative {_f(st.rho_relative, '.2f')})"
        )
    return line


def plan_cell(st: PlanStatus) -> str:
    if st.status != "ok" and not math.isfinite(st.joint_mse_rad2):
        return f"{st.status}: {st.ik_failed_end} {st.ik_reason}"
    why = "" if st.status == "ok" else f" ({st.violated_joint} {st.violated_kind} at {st.violated_time_s:.1f} s)"
    return (
        f"{st.status}{why} rho {_f(st.rho, '.2f')}/{_f(st.rho_relative, '.2f')} "
        f"end {1000 * st.final_position_error_m:.0f} mm {st.final_orientation_error_deg:.1f} deg"
    )


def experiments_lines(report: ExperimentsReport) -> list[str]:
    """The experiments report as text lines: the queries' table, the boundary and the goals."""
    from rich.console import Console
    from rich.table import Table

    joint = report.reproduce[0]
    out = [
        f"experiments for {report.label or 'an unlabelled take'}: demonstrated turn about a {report.demo_turn_deg:.1f} deg; "
        f"reproduce joint MSE {joint.joint_mse_rad2:.4f} rad^2, rho_demo {_f(report.rho_demo, '.3f')} "
        f"(cartesian reproduction {_f(report.rho_demo_cartesian, '.3f')})"
    ]
    if report.goals is not None and not report.measure_valid:
        out.append(
            "  rho_demo >= 0.3: on this take rho does not measure the early turn (the reproduction's own "
            "orientation wanders before the turn); the goals use rho_relative, measured from each planner's reproduction"
        )
    table = Table(title="queries: joint DMP | cartesian mode (rho/relative, final error)", title_justify="left")
    for col in ("query", "joint", "cartesian"):
        table.add_column(col)
    for e in report.experiments:
        table.add_row(e.description, plan_cell(e.joint), plan_cell(e.cartesian))
    bounds = Table(title="reachability boundary: the start moved in 1 cm steps (joint mode)", title_justify="left")
    for col in ("direction", "ok up to", "first failure"):
        bounds.add_column(col)
    for b in report.boundary:
        f = b.first_failure
        first = "none" if f is None else f"{f.status}: {f.detail}"
        bounds.add_row(b.direction, f"{100 * b.last_ok_m:.0f} cm", first)
    console = Console(width=200, record=True, file=io.StringIO())  # rendered to text, printed by the caller
    console.print(table)
    console.print(bounds)
    out += console.export_text().rstrip("\n").split("\n")
    if report.goals is not None:
        g = report.goals
        out.append(
            f"early-turn goals (cartesian, {g.queries} queries, {g.measure}): rho {g.rho}/{g.queries}, "
            f"final error <= 1 cm and 2 deg {g.final_error}/{g.queries}, limits {g.limits}/{g.queries}, "
            f"velocity jumps <= 5% of the peak {g.continuity}/{g.queries}"
        )
    return out


def task_lines(task: Task, stats: TaskStats | None = None) -> list[str]:
    """A task's lines: what it was learned from, the model, and each outlier with its reason."""
    m = task.model
    p = m.promp
    takes = task.takes
    used = sum(t.used for t in takes)
    flagged = [t for t in takes if t.outlier]
    noise = " ".join(f"{1000 * math.sqrt(v):.0f}" for v in p.noise_var)
    lines = [
        f"task {m.label}: {len(takes)} takes, {len(flagged)} outlier{'s' if len(flagged) != 1 else ''}, learned from "
        f"{used}; {p.basis_functions} basis functions per joint ({m.alignment} alignment), {p.duration_s:.2f} s, "
        f"observation noise {noise} mrad",
    ]
    if stats is not None:
        lines.append(f"  basis: {stats.basis.reason}")
    for t in flagged:
        lines.append(f"  outlier {t.name}: score {t.score:.1f} (< -{m.outlier_z:g}): {t.reason}")
    return lines
