"""``demoreel experiments``: the thesis's queries, the early turn and the reachability boundary."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from demoreel.cli.text import experiments_lines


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
    require_models(d, cartesian=True)  # every query is planned in both modes
    report = run_experiments(d, derived_config(d))
    if as_json:
        json.dump(report.to_json(), sys.stdout, indent=2)
        sys.stdout.write("\n")
        return
    for line in experiments_lines(report):
        click.echo(line)
