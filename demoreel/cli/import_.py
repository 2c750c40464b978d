"""``demoreel import``: a Kinect CSV or NTU RGB+D file as a take."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Bounded, echo_json, meta_options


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
    help="NTU: which body, numbered from 0 in order of appearance",
)
@meta_options
@click.option("--json", "as_json", is_flag=True, help="print what was written as JSON")
def import_(file: Path, out: Path, fmt: str | None, body: int, subject, label, take_no, notes, as_json: bool) -> None:
    """Import a Kinect CSV or NTU RGB+D .skeleton FILE as a take."""
    from demoreel.recorder.importers.formats import guess_format, import_take

    fmt = fmt or guess_format(file)
    path, frames = import_take(file, out, fmt, body=body, subject=subject, label=label, take=take_no, notes=notes)
    span = (frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9
    tracked = int((frames.tracking_state != 0).any(axis=0).sum())
    if as_json:
        doc = {"take": str(path), "source": str(file), "format": fmt, "frames": len(frames), "duration_s": span}
        echo_json({**doc, "joints_with_data": tracked})
    else:
        click.echo(f"{path}: {len(frames)} frames, {span:.2f} s, {tracked} joints with data")
