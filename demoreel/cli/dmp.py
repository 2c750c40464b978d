"""``demoreel plan``, ``demoreel experiments`` and ``demoreel export baxter-csv``: thin layers
over :mod:`demoreel.pipeline.dmp.stage`, :mod:`demoreel.pipeline.dmp.experiments` and
:mod:`demoreel.pipeline.dmp.export`."""

from __future__ import annotations

import io
import json
import math
import sys
from pathlib import Path

import click

from demoreel.cli.options import Bounded
from demoreel.pipeline.config import PLAN_MODES, REPRODUCE, PlanQuery, section_from_dict
from demoreel.pipeline.derived.contents import SOURCE_COMMAND, PlanStatus
from demoreel.schemas.errors import InputError


def _vector(text: str, option: str) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise click.BadParameter(f"must be three numbers DX,DY,DZ (metres), not {text!r}", param_hint=option)
    return values


def parse_query(name: str, start_offset: str, goal_offset: str, goal_rotate: str | None, mode: str) -> PlanQuery:
    """The :class:`PlanQuery` of ``plan``'s options, checked like a ``[[dmp.plan]]`` table."""
    data: dict = {
        "name": name,
        "start_offset_m": _vector(start_offset, "--start-offset"),
        "goal_offset_m": _vector(goal_offset, "--goal-offset"),
        "mode": mode,
    }
    if goal_rotate is not None:
        axis, sep, deg = goal_rotate.partition(":")
        try:
            data["goal_rotate_deg"] = float(deg) if sep else math.nan
        except ValueError:
            data["goal_rotate_deg"] = math.nan
        if not math.isfinite(data["goal_rotate_deg"]):
            raise click.BadParameter(
                f"must be AXIS:DEG with AXIS n, o or a, not {goal_rotate!r}", param_hint="--goal-rotate"
            )
        data["goal_rotate_axis"] = axis
    try:
        return section_from_dict(PlanQuery, data, "command line", "")
    except InputError as err:
        option = {"name": "--name", "goal_rotate_axis": "--goal-rotate", "goal_rotate_deg": "--goal-rotate"}.get(
            err.where.split("[")[0], "--" + err.where.split("[")[0].removesuffix("_m").replace("_", "-")
        )
        raise click.BadParameter(err.what, param_hint=option) from None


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


@click.command()
@click.argument("derived", type=click.Path(path_type=Path))
@click.option("--name", required=True, help="The plan's name: /dmp/plan/NAME (letters, digits, _ - .).")
@click.option("--start-offset", default="0,0,0", show_default=True, help="DX,DY,DZ metres, base (+y left, +z up).")
@click.option("--goal-offset", default="0,0,0", show_default=True, help="DX,DY,DZ metres, base.")
@click.option("--goal-rotate", default=None, help="AXIS:DEG, the goal turned about hand axis n, o or a.")
@click.option("--mode", type=click.Choice(PLAN_MODES), default="joint", show_default=True, help="Planning mode.")
@click.option("--json", "as_json", is_flag=True, help="Print the plan's status as JSON.")
def plan(
    derived: Path, name: str, start_offset: str, goal_offset: str, goal_rotate: str | None, mode: str, as_json: bool
) -> None:
    """Plan a new start and goal from DERIVED's DMP and add it to DERIVED (rewritten atomically):
    /dmp/plan/NAME, its endpoint path and status. The query is recorded: a later `process`
    of the take plans it again."""
    from demoreel.pipeline.derived.file import read_derived, write_derived
    from demoreel.pipeline.dmp.experiments import status_json
    from demoreel.pipeline.dmp.stage import add_plans, derived_config, require_models
    from demoreel.schemas.outputs import DERIVED, check_output

    query = parse_query(name, start_offset, goal_offset, goal_rotate, mode)
    check_output(derived, DERIVED, replace=True, hint="give a derived file")
    d = read_derived(derived)
    require_models(d)
    config = derived_config(d)
    if name == REPRODUCE or name in {q.name for q in config.dmp.plan}:
        raise click.BadParameter(
            f"plan {name!r} comes from the config ([[dmp.plan]] or always planned)", param_hint="--name"
        )
    (new,) = add_plans([(d, [(query, SOURCE_COMMAND)])], config)
    write_derived(derived, new)
    st = new.dmp_plan_status[name]
    if as_json:
        json.dump(status_json(st), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        click.echo(status_line(st))
        click.echo(f"wrote {derived}")


def _cell(st: PlanStatus) -> str:
    if st.status != "ok" and not math.isfinite(st.joint_mse_rad2):
        return f"{st.status}: {st.ik_failed_end} {st.ik_reason}"
    why = "" if st.status == "ok" else f" ({st.violated_joint} {st.violated_kind} at {st.violated_time_s:.1f} s)"
    return (
        f"{st.status}{why} rho {_f(st.rho, '.2f')}/{_f(st.rho_relative, '.2f')} "
        f"end {1000 * st.final_position_error_m:.0f} mm {st.final_orientation_error_deg:.1f} deg"
    )


@click.command()
@click.argument("derived", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def experiments(derived: Path, as_json: bool) -> None:
    """The thesis's generalisation queries for DERIVED's demonstration (its label), planned in
    joint and cartesian mode side by side, the early-turn measure, and the reachability
    boundary. Reads DERIVED only."""
    from demoreel.pipeline.derived.file import read_derived
    from demoreel.pipeline.dmp.experiments import run_experiments
    from demoreel.pipeline.dmp.stage import derived_config, require_models

    d = read_derived(derived)
    require_models(d)
    report = run_experiments(d, derived_config(d))
    if as_json:
        json.dump(report.to_json(), sys.stdout, indent=2)
        sys.stdout.write("\n")
        return
    for line in report_lines(report):
        click.echo(line)


def report_lines(report) -> list[str]:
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
        table.add_row(e.description, _cell(e.joint), _cell(e.cartesian))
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


@click.group()
def export() -> None:
    """Export a plan for a robot."""


@export.command("baxter-csv")
@click.argument("derived", type=click.Path(path_type=Path))
@click.option("--plan", "plan_name", required=True, help="The plan: /dmp/plan/NAME of DERIVED.")
@click.option("-o", "--out", type=click.Path(path_type=Path), required=True, help="The CSV to write (never replaced).")
@click.option(
    "--grippers",
    type=Bounded(0, 100),
    default=None,
    help="Add left_gripper and right_gripper columns at this position (0 closed, 100 open).",
)
def baxter_csv(derived: Path, plan_name: str, out: Path, grippers: float | None) -> None:
    """Write plan NAME as the CSV Baxter's joint_trajectory_file_playback plays: `time` and the
    joint names, one row per waypoint, every row within the URDF's limits."""
    from demoreel.pipeline.dmp.export import export_baxter_csv

    path = export_baxter_csv(derived, plan_name, out, grippers)
    click.echo(f"wrote {path}")
