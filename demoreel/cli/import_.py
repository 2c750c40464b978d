"""``demoreel import``: a Kinect CSV, NTU RGB+D or BVH motion capture file as a take."""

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
    type=click.Choice(["kinect-csv", "ntu", "bvh"]),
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
@click.option(
    "--map",
    "map_name",
    metavar="NAME|FILE.toml",
    default=None,
    help="BVH: the joint naming, cmu, lafan1, mixamo, biovision or a TOML map; guessed when not given",
)
@click.option(
    "--scale",
    type=Bounded(0, 100, lo_open=True),
    default=None,
    help="BVH: metres per file unit (0.01 for centimetres); from the map or guessed when not given",
)
@meta_options
@click.option("--json", "as_json", is_flag=True, help="print what was written as JSON")
def import_(
    file: Path,
    out: Path,
    fmt: str | None,
    body: int,
    max_jump_s: float,
    map_name: str | None,
    scale: float | None,
    subject: str | None,
    label: str | None,
    take_no: int | None,
    notes: str | None,
    as_json: bool,
) -> None:
    """Import a Kinect CSV, NTU RGB+D .skeleton or BVH FILE as a take."""
    from demoreel.recorder.importers import bvh
    from demoreel.recorder.importers.formats import guess_format, import_take

    bvh_map = None
    if map_name is not None:
        if map_name in bvh.MAPS:
            bvh_map = bvh.MAPS[map_name]
        elif map_name.endswith(".toml"):
            bvh_map = bvh.load_map(map_name)
        else:
            raise click.UsageError(f"--map {map_name!r}: one of {', '.join(bvh.MAPS)} or a FILE.toml")
    fmt = fmt or guess_format(file)
    path, imported = import_take(
        file,
        out,
        fmt,
        body=body,
        max_jump_s=max_jump_s,
        bvh_map=bvh_map,
        scale=scale,
        subject=subject,
        label=label,
        take=take_no,
        notes=notes,
    )
    frames = imported.frames
    span = (frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9
    tracked = int((frames.tracking_state != 0).any(axis=0).sum())
    others = imported.other_body_frames
    if as_json:
        doc = {"take": str(path), "source": str(file), "format": fmt, "frames": len(frames), "duration_s": span}
        echo_json({**doc, "joints_with_data": tracked, "other_body_frames": others})
    else:
        dropped = f"; body {int(frames.body_id[0])} kept, {others} frames of other bodies dropped" if others else ""
        click.echo(f"{path}: {len(frames)} frames, {span:.2f} s, {tracked} joints with data{dropped}")
