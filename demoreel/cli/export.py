"""``demoreel export baxter-csv``: a plan as the CSV Baxter's trajectory playback reads."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, echo_json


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
@click.option("--json", "as_json", is_flag=True, help="Print what was written as JSON.")
def baxter_csv(derived: Path, plan_name: str, out: Path, grippers: float | None, as_json: bool) -> None:
    """Write plan NAME as the CSV Baxter's joint_trajectory_file_playback plays: `time` and the
    joint names, one row per waypoint, every row within the URDF's limits."""
    from demoreel.pipeline.dmp.export import export_baxter_csv

    path = export_baxter_csv(derived, plan_name, out, grippers)
    if as_json:
        header, *rows = path.read_text(encoding="utf-8").splitlines()  # what was written, read back
        doc = {"csv": str(path), "derived": str(derived), "plan": plan_name, "columns": header.split(",")}
        echo_json({**doc, "rows": len(rows), "duration_s": float(rows[-1].split(",", 1)[0]) if rows else None})
    else:
        click.echo(f"wrote {path}")
