"""Results as terminal text: the lines and tables ``process``, ``plan``, ``experiments`` and the
demo print, each formatting a library result (a summary, a status, a report) it is given.

Tables fit the terminal: its width on a terminal, :data:`WIDTH` columns elsewhere (a log, a
pipe); ``wide`` tables show every column and take the width they need."""

from __future__ import annotations

import collections
import io
import math
import re
import shutil
import sys
from collections.abc import Sequence
from typing import IO, TYPE_CHECKING

if TYPE_CHECKING:  # only annotations: a command imports the library when it runs, not with this module
    from demoreel.pipeline.clean.accuracy import Accuracy
    from demoreel.pipeline.contents import PlanStatus
    from demoreel.pipeline.ik.summary import IkSummary
    from demoreel.pipeline.runner import ProcessResult
    from demoreel.pipeline.summary import DmpSummary

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

    from demoreel.pipeline.archive.table import TakeRow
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


# Terminal columns of a table printed where there is no terminal to measure.
WIDTH = 80
# The cleaning table's columns; those marked True are shown by default (they fit WIDTH).
_CLEANING = {
    "take": True,
    "windows": True,
    "no pose": True,
    "records": False,
    "discarded": False,
    "disc/win mean max": True,
    "wrist std cm x y z": False,
    "thumb range cm x y z": False,
    "RMSE cm": True,
    "RMSE deg": True,
    "max step deg (truth)": False,
    "outliers": True,
}


def stdout_width() -> int:
    """The columns a table printed on stdout may take: the terminal's, else :data:`WIDTH`."""
    return shutil.get_terminal_size((WIDTH, 24)).columns if sys.stdout.isatty() else WIDTH


def console(wide: bool = False, file: IO[str] | None = None) -> Console:
    """A rich console for stdout's tables: the terminal's width, else :data:`WIDTH`; a ``wide``
    table off a terminal gets what it needs."""
    from rich.console import Console

    tty = (file or sys.stdout).isatty()
    return Console(file=file, width=None if tty else (1000 if wide else WIDTH))


def _cleaning_cells(r: ProcessResult) -> dict[str, str]:
    """One take's row of the cleaning table, by column (medians over windows; RMSE against
    ground truth where the take has it)."""
    s = r.summary
    frac, acc = s.discarded_fraction, s.accuracy
    pos, ori = (None, None) if acc is None else (acc.position_rmse_cm, acc.orientation_rmse_deg)
    return {
        "take": r.take.name + (" (up to date)" if r.skipped else " (kept)" if r.kept else ""),
        "windows": str(s.windows),
        "no pose": str(s.windows_without_pose),
        "records": str(s.records_in),
        "discarded": str(s.records_discarded),
        "disc/win mean max": "-" if frac.mean is None else f"{frac.mean:.2f} {frac.max:.2f}",
        "wrist std cm x y z": " ".join(_cm(s.std_m["wrist"][a].median) for a in "xyz"),
        "thumb range cm x y z": " ".join(_cm(s.range_m["thumb"][a].median) for a in "xyz"),
        "RMSE cm": "-" if pos is None else f"{pos:.2f}",
        "RMSE deg": "-" if ori is None else f"{ori:.1f}",
        "max step deg (truth)": _step(acc),
        "outliers": str(s.orientation_outlier_windows),
    }


# The take column is at least this wide in the default table (more folds the name), so the
# numbers' columns wrap their headers instead of the name wrapping after a few letters.
_TAKE_MIN = 20


def cleaning_table(results: list[ProcessResult], wide: bool = False) -> Table:
    """The cleaning statistics, one row a take: the default columns fit 80 terminal columns,
    ``wide`` shows them all (records in and discarded, wrist std and thumb range per axis, the
    largest orientation step against the truth's)."""
    from rich.table import Table

    table = Table(title="cleaning" + ("" if wide else " (--wide: every column)"), title_justify="left")
    shown = [c for c, default in _CLEANING.items() if wide or default]
    rows = [_cleaning_cells(r) for r in results]
    for col in shown:
        cells = [row[col] for row in rows]
        if col == "take":  # a long name folds, never cut to "tak…"
            longest = max(map(len, cells), default=len(col))
            table.add_column(col, overflow="fold", min_width=None if wide else min(longest, _TAKE_MIN))
        else:  # as narrow as its longest word or value: the header wraps ("RMSE" over "cm")
            narrow = max(map(len, col.split() + cells))
            table.add_column(col, justify="right", max_width=None if wide else narrow)
    for row in rows:
        table.add_row(*(row[c] for c in shown))
    return table


def config_line(r: ProcessResult) -> str:
    """Which config a take got, one line: ``config pp.mcap: recorded in pp.derived.mcap``."""
    return f"config {r.take.name}: {r.config.origin if r.config else 'given by the caller'}"


def kept_line(r: ProcessResult) -> str:
    """Why a derived file was kept: the new results were worse by the summary's measures."""
    return f"kept {r.derived}: the new results are worse ({'; '.join(r.kept)}); --force replaces it"


# Each kind of output in words: one, several.
_KIND_NAMES = {
    "derived": ("derived file", "derived files"),
    "report": ("report", "reports"),
    "summary": ("summary", "summaries"),
    "rrd": ("Rerun recording", "Rerun recordings"),
    "task": ("task file", "task files"),
}


def skipped_line(skipped: dict[str, int]) -> str:
    """How many arguments were passed over as demoreel's own outputs, one line."""
    parts = [f"{n} {_KIND_NAMES.get(k, (k, k))[n != 1]}" for k, n in skipped.items()]
    return f"skipped {', '.join(parts)} among the arguments (not takes)"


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
    # rendered to text, printed by the caller: as wide as the terminal (a long failure wraps)
    console = Console(width=stdout_width(), record=True, file=io.StringIO())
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


def config_origins_line(rows: Sequence[TakeRow]) -> str:
    """Which config an archive's takes got, one line: how many takes from each origin (a
    derived file's own path left out, so the takes that kept theirs count together); each
    take's own is its row's ``config_origin``."""
    origins = collections.Counter(
        re.sub(
            r"^recorded in .*?(, with --set|$)",
            r"recorded in the take's derived file\1",
            r.config_origin or "not decided",
        )
        for r in rows
    )
    parts = [f"{n} take{'s' if n != 1 else ''} {origin}" for origin, n in origins.most_common()]
    return "config: " + ("; ".join(parts) if parts else "no takes")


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
