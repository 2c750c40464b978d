"""``demoreel view``: takes in Rerun, spawned, sent to a running viewer, served or saved."""

from __future__ import annotations

import functools
import os
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import quote, urlparse

import click

from demoreel.cli.options import Bounded
from demoreel.schemas.errors import InputError

if TYPE_CHECKING:
    from collections.abc import Callable

    import rerun as rr
    import rerun.blueprint as rrb

    from demoreel.pipeline.taskfile.contents import Task
    from demoreel.replay.rerun import ViewOptions
    from demoreel.replay.rerun.save import Build
    from demoreel.replay.take_view import TakeView


def take_paths(paths: tuple[Path, ...]) -> list[Path]:
    """The takes named: files as given, folders as their ``*.mcap`` takes (not derived files,
    not task files), sorted by name."""
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            found = sorted(f for f in p.glob("*.mcap") if not f.name.endswith((".derived.mcap", ".task.mcap")))
            if not found:
                raise InputError(p, "", "folder holds no take (*.mcap)")
            out += found
        else:
            out.append(p)
    return out


@click.command()
@click.argument("takes", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--derived",
    "derived",
    type=click.Path(path_type=Path),
    help="The derived file (one take only). Default: NAME.derived.mcap beside the take, if there.",
)
@click.option(
    "--save",
    "save",
    type=click.Path(path_type=Path),
    help="Write OUT.rrd (blueprint embedded) instead of showing; with several takes, OUT.rrd holds "
    "each as its own recording, and a folder (any other path) gets NAME.rrd per take.",
)
@click.option("--web", is_flag=True, help="Serve the web viewer (and its gRPC server) until Ctrl-C.")
@click.option(
    "--no-spawn", is_flag=True, help="Send to an already running viewer at --connect instead of starting one."
)
@click.option(
    "--connect",
    "url",
    default="rerun+http://127.0.0.1:9876/proxy",
    show_default=True,
    help="Viewer to send to with --no-spawn.",
)
@click.option("--plan", help="Drive a ghost arm with this DMP plan (/dmp/plan/NAME).")
@click.option(
    "--person-offset",
    nargs=3,
    type=Bounded(-100, 100),
    default=(0.0, -1.3, 0.0),
    show_default=True,
    help="Where the demonstrator's SpineBase stands in the robot's base frame, metres (x y z).",
)
def view(
    takes: tuple[Path, ...],
    derived: Path | None,
    save: Path | None,
    web: bool,
    no_spawn: bool,
    url: str,
    plan: str | None,
    person_offset: tuple[float, float, float],
) -> None:
    """Show takes in Rerun: skeleton, cleaned poses, the Baxter arm, DMP plans and series.

    Each take is its own recording in the same viewer. TAKES are take files or folders of them,
    or task files (`demoreel learn`): the takes on the task's phase, its mean and band, its plans
    on the arm.
    """
    from demoreel.replay.rerun.recording import ViewOptions, build_recording
    from demoreel.replay.take_view import load_view

    paths = take_paths(takes)
    tasks = [p for p in paths if p.name.endswith(".task.mcap")]
    paths = [p for p in paths if p not in tasks]
    if derived is not None and len(paths) + len(tasks) > 1:
        raise click.UsageError("--derived names the derived file of one take; give one take")
    if sum(bool(x) for x in (save, web, no_spawn)) > 1:
        raise click.UsageError("--save, --web and --no-spawn exclude each other")
    options = ViewOptions(person_offset_m=person_offset, plan=plan)
    if save is not None:
        _save(paths, derived, save, options, tasks)
        return
    if not (web or no_spawn):
        _need_a_display()
    elif no_spawn:
        _need_a_viewer(url)
    views = [load_view(p, derived) for p in paths]
    read_tasks = [_read_task(p) for p in tasks]

    import rerun as rr

    from demoreel.replay.rerun.task import build_task_recording

    # `rec.spawn` runs the `rerun` found on PATH: the one installed beside this interpreter
    # (.venv/bin) goes first, so `.venv/bin/demoreel view` works without activating the venv.
    bindir = str(Path(sys.executable).parent)
    if (Path(bindir) / "rerun").exists() and bindir not in os.environ.get("PATH", "").split(os.pathsep):
        os.environ["PATH"] = bindir + os.pathsep + os.environ.get("PATH", "")
    server: dict[str, str] = {}

    def sink(rec: rr.RecordingStream, bp: rrb.Blueprint) -> None:
        if web:
            if "url" not in server:
                server["url"] = rec.serve_grpc(default_blueprint=bp)
            else:
                rec.connect_grpc(server["url"], default_blueprint=bp)
        elif no_spawn or server:
            rec.connect_grpc(url if no_spawn else None, default_blueprint=bp)
        else:
            rec.spawn(default_blueprint=bp)
            server["url"] = "spawned"
            # a viewer that cannot open its window never listens: say so instead of waiting
            _need_a_viewer(SPAWNED_VIEWER, wait_s=20.0, what="the spawned Rerun viewer did not start")

    recs = [build_recording(v, options, sink=sink) for v in views]
    recs += [build_task_recording(t, sink=sink) for t in read_tasks]
    for rec in recs:
        rec.flush()
    if web:
        rr.serve_web_viewer(web_port=9090, connect_to=server["url"], open_browser=True)
        click.echo(
            f"serving {len(recs)} recording(s): open http://localhost:9090/?url={quote(server['url'], safe='')}"
            "  (Ctrl-C to stop)"
        )
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    for rec in recs:
        rec.disconnect()
    click.echo(f"sent {len(recs)} recording(s) to the viewer")


def _task_recording(task: Task, sink: Callable[[rr.RecordingStream, rrb.Blueprint], None] | None) -> rr.RecordingStream:
    from demoreel.replay.rerun.task import build_task_recording

    return build_task_recording(task, sink=sink)


def _read_task(path: Path) -> Task:
    from demoreel.pipeline.taskfile.file import read_task

    return read_task(path)


def _save(
    paths: list[Path], derived: Path | None, save: Path, options: ViewOptions, tasks: Sequence[Path] = ()
) -> None:
    """``view --save``: a path ending in ``.rrd`` (or any path, for one take) is one file holding
    every take and task as its own recording; any other path, or an existing folder, is a
    folder of ``NAME.rrd``, one per take or task; a folder made here goes again on failure."""
    items = [*paths, *tasks]
    if not save.is_dir() and (len(items) == 1 or save.suffix == ".rrd"):
        _save_one_file(paths, derived, save, options, tasks)
        return
    from demoreel.replay.rerun.save import save_recording, save_rrd, viewer_command
    from demoreel.replay.take_view import load_view
    from demoreel.schemas.outputs import RRD, check_distinct, check_output, made_output_folder

    with made_output_folder(save) as folder:
        assert folder is not None
        outs = [folder / f"{p.name.removesuffix('.mcap')}.rrd" for p in items]
        check_distinct(outs)
        for out in outs:
            check_output(out, RRD, inputs=items, replace=True, hint="choose another --save")
        views = [load_view(p, derived) for p in paths]
        for v, out in zip(views, outs, strict=False):
            save_rrd(v, out, options)
            click.echo(f"wrote {out}  (open it: {viewer_command()} {out})")
        for p, out in zip(tasks, outs[len(paths) :], strict=True):
            task = _read_task(p)
            save_recording(functools.partial(_task_recording, task), out, [p])
            click.echo(f"wrote {out}  (open it: {viewer_command()} {out})")


def _take_recording(
    view: TakeView, options: ViewOptions, sink: Callable[[rr.RecordingStream, rrb.Blueprint], None] | None
) -> rr.RecordingStream:
    from demoreel.replay.rerun.recording import build_recording

    return build_recording(view, options, sink=sink)


def _save_one_file(
    paths: list[Path], derived: Path | None, save: Path, options: ViewOptions, tasks: Sequence[Path]
) -> None:
    """``view --save X.rrd``: every take and task in the one file ``X.rrd``."""
    from demoreel.replay.rerun.save import save_recordings, viewer_command
    from demoreel.replay.take_view import load_view

    views = [load_view(p, derived) for p in paths]
    builds: list[Build] = [functools.partial(_take_recording, v, options) for v in views]
    builds += [functools.partial(_task_recording, _read_task(p)) for p in tasks]
    inputs = [*paths, *tasks] + [v.derived.path for v in views if v.derived is not None and v.derived.path]
    save_recordings(builds, save, inputs)
    n = len(builds)
    click.echo(f"wrote {save}: {n} recording{'s' if n != 1 else ''}  (open it: {viewer_command()} {save})")


def _need_a_display() -> None:
    """The native viewer needs a screen: without one it would wait for a window forever."""
    if sys.platform.startswith("linux") and not any(
        os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")
    ):
        raise click.UsageError(
            "no display for the native viewer (DISPLAY and WAYLAND_DISPLAY are unset): "
            "use --save OUT.rrd, --web, or --no-spawn with a viewer running elsewhere"
        )


SPAWNED_VIEWER = "rerun+http://127.0.0.1:9876/proxy"  # where `rec.spawn` starts the native viewer


def _need_a_viewer(url: str, wait_s: float = 3.0, what: str = "no Rerun viewer answers there") -> None:
    """A viewer must listen at ``url`` (``--no-spawn``, or the one just spawned): check it
    does within ``wait_s`` instead of buffering silently for one that is not there."""
    address = urlparse(url.removeprefix("rerun+"))
    host, port = address.hostname or "127.0.0.1", address.port or 9876
    deadline = time.monotonic() + wait_s
    while True:
        try:
            socket.create_connection((host, port), timeout=max(deadline - time.monotonic(), 0.1)).close()
            return
        except OSError as err:
            if time.monotonic() >= deadline:
                raise InputError(url, "", f"{what} ({err.strerror or err}); start one with `rerun`") from None
            time.sleep(0.2)
