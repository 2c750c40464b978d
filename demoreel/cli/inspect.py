"""``demoreel inspect``: one frame of a take in the terminal."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, echo_json


@click.command()
@click.argument("take", type=click.Path(path_type=Path))
@click.option("--at", "at_s", type=Bounded(-1e9, 1e9), required=True, help="Seconds since the take's first frame.")
@click.option(
    "--derived",
    "derived",
    type=click.Path(path_type=Path),
    help="The derived file. Default: NAME.derived.mcap beside the take, if there.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def inspect(take: Path, at_s: float, derived: Path | None, as_json: bool) -> None:
    """One frame of a take: joints and states, its window, the cosine filter's verdict and why,
    the window's pose, IK solution and residual."""
    from demoreel.replay.frame import format_report, frame_report
    from demoreel.replay.take_view import load_view

    report = frame_report(load_view(take, derived), at_s)
    if as_json:
        echo_json(report)
    else:
        click.echo(format_report(report))
