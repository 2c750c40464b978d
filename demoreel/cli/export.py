"""``demoreel export baxter-csv``: a plan as the CSV Baxter's trajectory playback reads."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded


@click.group()
def export() -> None:
    """Export a plan for a robot."""


@export.command("baxter-csv")
@click.argument("derived", type=click.Path(path_type=Path))
@click.option(
    "--plan", "plan_name", required=True, help="The plan: /dmp/plan/NAME of DERIVED (/task/plan/NAME of a task file)."
)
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
