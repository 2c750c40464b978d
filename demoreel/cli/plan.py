"""``demoreel plan``: a new start and goal planned from a derived file's DMP and added to it."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from demoreel.cli.text import status_line
from demoreel.pipeline.config import PLAN_MODES, REPRODUCE, PlanQuery, section_from_dict
from demoreel.pipeline.contents import SOURCE_COMMAND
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
    from demoreel.schemas.outputs import DERIVED, check_output, locked

    query = parse_query(name, start_offset, goal_offset, goal_rotate, mode)
    check_output(derived, DERIVED, replace=True, hint="give a derived file")
    with locked(derived):  # read, add, write: another plan (or process) meanwhile would be lost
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
