"""``demoreel recover``: a proper take from what a killed recorder left."""

from __future__ import annotations

from pathlib import Path

import click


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
def recover(take: Path, out: Path, keep_damaged: bool) -> None:
    """Rewrite what a killed recorder left (TAKE.mcap or TAKE.mcap.part), or a damaged take, as
    a complete take: every complete chunk, and what of the chunk a cut runs through still
    decompresses and parses."""
    from demoreel.recorder.recover import recover as run_recovery

    result = run_recovery(take, out, keep_damaged=keep_damaged)
    click.echo(result.summary())
