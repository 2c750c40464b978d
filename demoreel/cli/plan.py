"""``demoreel plan``: a new start and goal planned from a derived file's DMP, or from a task
file's ProMP (conditioned on them and on via-points), and added to the file."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import click

from demoreel.cli.options import echo_json, status_spinner
from demoreel.cli.text import status_line
from demoreel.pipeline.config import PLAN_MODES, REPRODUCE, PlanQuery, section_from_dict
from demoreel.schemas.errors import InputError, check_input_file

if TYPE_CHECKING:
    from demoreel.pipeline.task.plan import Via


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


def parse_via(text: str) -> Via:
    """A ``--via T:DX,DY,DZ``: seconds from the start, and an offset in metres."""
    from demoreel.pipeline.task.plan import Via

    at, sep, offset = text.partition(":")
    try:
        time_s = float(at)
    except ValueError:
        time_s = math.nan
    if not sep or not math.isfinite(time_s):
        raise click.BadParameter(f"must be T:DX,DY,DZ (seconds, metres), not {text!r}", param_hint="--via")
    values = _vector(offset, "--via")
    if not all(abs(v) <= 5.0 for v in values):
        raise click.BadParameter(f"offsets must be within 5 m, not {text!r}", param_hint="--via")
    return Via(time_s, (values[0], values[1], values[2]))


@click.command()
@click.argument("derived", type=click.Path(path_type=Path))
@click.option("--name", required=True, help="The plan's name: /dmp/plan/NAME (letters, digits, _ - .).")
@click.option("--start-offset", default="0,0,0", show_default=True, help="DX,DY,DZ metres, base (+y left, +z up).")
@click.option("--goal-offset", default="0,0,0", show_default=True, help="DX,DY,DZ metres, base.")
@click.option("--goal-rotate", default=None, help="AXIS:DEG, the goal turned about hand axis n, o or a.")
@click.option("--mode", type=click.Choice(PLAN_MODES), default="joint", show_default=True, help="Planning mode.")
@click.option(
    "--via",
    "vias",
    multiple=True,
    metavar="T:DX,DY,DZ",
    help="Task files: pass DX,DY,DZ metres (base) from the mean path's endpoint T seconds in (repeatable).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the plan's status as JSON.")
def plan(
    derived: Path,
    name: str,
    start_offset: str,
    goal_offset: str,
    goal_rotate: str | None,
    mode: str,
    vias: tuple[str, ...],
    as_json: bool,
) -> None:
    """Plan a new start and goal from DERIVED's DMP and add it to DERIVED (rewritten atomically):
    /dmp/plan/NAME, its endpoint path and status. The query is recorded: a later `process`
    of the take plans it again.

    DERIVED may be a task file (`demoreel learn`): the task's distribution is conditioned on
    the new start and goal joints (and the --via points) and the conditioned mean, its band,
    path and status go into the task file as /task/plan/NAME."""
    from rich.console import Console

    from demoreel.pipeline.contents import SOURCE_COMMAND
    from demoreel.pipeline.derived.file import read_derived, write_derived
    from demoreel.pipeline.dmp.experiments import status_json
    from demoreel.pipeline.dmp.stage import add_plans, derived_config, require_models
    from demoreel.schemas.outputs import DERIVED, check_output, locked

    query = parse_query(name, start_offset, goal_offset, goal_rotate, mode)
    via = tuple(parse_via(v) for v in vias)
    from demoreel.schemas.outputs import TASK, file_kind

    if file_kind(derived) == TASK:
        _plan_task(derived, query, via, as_json)
        return
    if via:
        raise click.BadParameter("via-points are for task files (demoreel learn)", param_hint="--via")
    check_input_file(derived)  # a FIFO or a device: refused now, never opened
    with status_spinner("plan", Console(stderr=True)) as spinner, locked(derived):
        # read, add, write under the lock: another plan (or process) meanwhile would be lost
        task = spinner.add_task(f"reading {derived}")
        d = read_derived(derived)  # first: a take given here is told to give its derived file
        check_output(derived, DERIVED, replace=True, hint="give a derived file")
        require_models(d, cartesian=query.mode == "cartesian")
        config = derived_config(d)
        if name == REPRODUCE or name in {q.name for q in config.dmp.plan}:
            raise click.BadParameter(
                f"plan {name!r} comes from the config ([[dmp.plan]] or always planned)", param_hint="--name"
            )
        spinner.update(task, description=f"{name}: planning ({mode} mode), the IK of its poses")
        (new,) = add_plans([(d, [(query, SOURCE_COMMAND)])], config)
        spinner.update(task, description=f"writing {derived}")
        write_derived(derived, new)
    assert new.dmp_plan_status is not None  # add_plans recorded the plan's status
    st = new.dmp_plan_status[name]
    if as_json:
        echo_json(status_json(st))
    else:
        click.echo(status_line(st))
        click.echo(f"wrote {derived}")


def _plan_task(path: Path, query: PlanQuery, vias: tuple, as_json: bool) -> None:
    """``plan`` on a task file: conditioned, recorded in the file (rewritten atomically)."""
    from demoreel.schemas.outputs import TASK, check_output, locked

    check_output(path, TASK, replace=True, hint="give a task file")
    with locked(path):  # read, add, write: another plan meanwhile would be lost
        _plan_task_locked(path, query, vias, as_json)


def _plan_task_locked(path: Path, query: PlanQuery, vias: tuple, as_json: bool) -> None:
    """:func:`_plan_task` with the task file's lock held."""
    from demoreel.pipeline.config import config_from_dict
    from demoreel.pipeline.contents import SOURCE_COMMAND
    from demoreel.pipeline.dmp.experiments import status_json
    from demoreel.pipeline.task.plan import plan_task, with_plans
    from demoreel.pipeline.taskfile.file import read_task, write_task
    from demoreel.schemas.errors import untrusted_json

    task = read_task(path)
    try:
        config = config_from_dict(
            {
                **untrusted_json(task.provenance.get("config", "{}")),
                "task": untrusted_json(task.provenance.get("task_config", "{}")),
            },
            f"{path}:provenance",
        )
    except ValueError as err:
        raise InputError(path, "provenance", f"config is not JSON ({err})") from None
    (planned,) = plan_task(task, [(query, vias, SOURCE_COMMAND)], config.ik, config.dmp, config.task)
    write_task(path, with_plans(task, [planned]))
    if as_json:
        echo_json(status_json(planned.status))
    else:
        click.echo(status_line(planned.status))
        click.echo(f"wrote {path}")
