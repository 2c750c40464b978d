"""``demoreel import | record | stream-synth | recover``: thin click layers over the recorder."""

from __future__ import annotations

from pathlib import Path

import click

_META_OPTIONS = (
    click.option("--subject", default=None, help="who demonstrated (take metadata)"),
    click.option("--label", default=None, help="demonstration label, e.g. pick-place"),
    click.option("--take", "take_no", type=int, default=None, help="take number"),
    click.option("--notes", default=None, help="free notes"),
)


def _meta_options(fn):
    for opt in reversed(_META_OPTIONS):
        fn = opt(fn)
    return fn


def _address(value: str) -> tuple[str, int]:
    host, sep, port = value.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise click.BadParameter(f"{value!r} is not HOST:PORT")
    return host.strip("[]"), int(port)


@click.command("import")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="the take to write (TAKE.mcap)")
@click.option("--format", "fmt", type=click.Choice(["kinect-csv", "ntu"]), default=None,
              help="input format; guessed from the content when not given")
@click.option("--body", type=click.IntRange(min=0), default=0, show_default=True,
              help="NTU: which body, numbered from 0 in order of appearance")
@_meta_options
def import_(file: Path, out: Path, fmt: str | None, body: int, subject, label, take_no, notes) -> None:
    """Import a Kinect CSV or NTU RGB+D .skeleton FILE as a take."""
    from recorder.importers import import_take

    path, frames = import_take(file, out, fmt, body=body, subject=subject, label=label,
                               take=take_no, notes=notes)
    span = (frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9
    tracked = int((frames.tracking_state != 0).any(axis=0).sum())
    click.echo(f"{path}: {len(frames)} frames, {span:.2f} s, {tracked} joints with data")
