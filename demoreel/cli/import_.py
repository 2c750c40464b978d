"""``demoreel import``: a Kinect CSV or NTU RGB+D file as a take."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, meta_options


@click.command("import")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="the take to write (TAKE.mcap)"
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["kinect-csv", "ntu"]),
    default=None,
    help="input format; guessed from the content when not given",
)
@click.option(
    "--body",
    type=Bounded(0, 1000, kind=int),
    default=0,
    show_default=True,
    help="which body to import, numbered from 0 in order of appearance (a take follows one person; "
    "the other bodies' frames are dropped and counted)",
)
@click.option(
    "--max-jump",
    "max_jump_s",
    type=Bounded(0, 60, lo_open=True),
    default=60.0,
    show_default=True,
    help="refuse a file whose body's consecutive frames are further apart than this many seconds",
)
@meta_options
def import_(
    file: Path, out: Path, fmt: str | None, body: int, max_jump_s: float, subject, label, take_no, notes
) -> None:
    """Import a Kinect CSV or NTU RGB+D .skeleton FILE as a take."""
    from demoreel.recorder.importers.formats import import_take

    path, imported = import_take(
        file, out, fmt, body=body, max_jump_s=max_jump_s, subject=subject, label=label, take=take_no, notes=notes
    )
    frames = imported.frames
    span = (frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9
    tracked = int((frames.tracking_state != 0).any(axis=0).sum())
    others = imported.other_body_frames
    dropped = f"; body {int(frames.body_id[0])} kept, {others} frames of other bodies dropped" if others else ""
    click.echo(f"{path}: {len(frames)} frames, {span:.2f} s, {tracked} joints with data{dropped}")
