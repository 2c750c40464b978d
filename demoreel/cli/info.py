"""``demoreel info``: what is in a take or derived file."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, echo_json


@click.command("info")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print the summary as JSON")
@click.option(
    "--gap",
    "gap_s",
    type=Bounded(0, 3600),
    default=0.2,
    show_default=True,
    help="warn about gaps between consecutive frames longer than this (s)",
)
def info(file: Path, as_json: bool, gap_s: float) -> None:
    """Channels, duration, layout, metadata, right-arm tracking and frame gaps of FILE."""
    from demoreel.recorder.info import format_info, take_info

    summary = take_info(file, gap_s=gap_s)
    if as_json:
        echo_json(summary)
    else:
        click.echo(format_info(summary))
