"""``demoreel experiments``: the thesis's queries, the early turn and the reachability boundary."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import echo_json, status_spinner
from demoreel.cli.text import experiments_lines


@click.command()
@click.argument("derived", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def experiments(derived: Path, as_json: bool) -> None:
    """The thesis's generalisation queries for DERIVED's demonstration (its label), planned in
    joint and cartesian mode side by side, the early-turn measure, and the reachability
    boundary. Reads DERIVED only."""
    from rich.console import Console

    from demoreel.pipeline.derived.file import read_derived
    from demoreel.pipeline.dmp.stage import derived_config, require_models
    from demoreel.replay.report.cache import experiments_of

    with status_spinner("experiments", Console(stderr=True)) as spinner:
        task = spinner.add_task(f"reading {derived}")
        d = read_derived(derived)
        require_models(d, cartesian=True)  # every query is planned in both modes
        spinner.update(task, description="planning every query in both modes, then the reachability boundary")
        report = experiments_of(d, derived_config(d))
    if as_json:
        echo_json(report.to_json())
        return
    for line in experiments_lines(report):
        click.echo(line)
