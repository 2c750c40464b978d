"""``demoreel recover``: a proper take from what a killed recorder left."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("recover")
@click.argument("take", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="the recovered take to write"
)
def recover(take: Path, out: Path) -> None:
    """Rewrite what a killed recorder left (TAKE.mcap or TAKE.mcap.part) as a complete take."""
    from demoreel.recorder.recover import recover as run_recovery

    result = run_recovery(take, out)
    click.echo(result.summary())
