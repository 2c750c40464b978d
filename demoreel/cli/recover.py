"""``demoreel recover``: a proper take from what a killed recorder left."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from demoreel.cli.options import echo_json


@click.command("recover")
@click.argument("take", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="the recovered take to write"
)
@click.option(
    "--keep-damaged",
    is_flag=True,
    help="also keep the messages of chunks failing their CRC that still decompress and parse (unverified: "
    "a flipped bit changes values that still parse)",
)
@click.option("--json", "as_json", is_flag=True, help="print what was recovered as JSON")
def recover(take: Path, out: Path, keep_damaged: bool, as_json: bool) -> None:
    """Rewrite what a killed recorder left (TAKE.mcap or TAKE.mcap.part), or a damaged take, as a complete take.

    It keeps every complete chunk, and what of the chunk a cut runs through still decompresses
    and parses."""
    from demoreel.recorder.recover import recover as run_recovery

    result = run_recovery(take, out, keep_damaged=keep_damaged)
    if as_json:
        doc = {k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(result).items()}
        echo_json({**doc, "complete": result.complete})
    else:
        click.echo(result.summary())
