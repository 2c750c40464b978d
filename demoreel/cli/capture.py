"""``demoreel import | record | stream-synth | recover``: thin click layers over the recorder."""

from __future__ import annotations

import contextlib
from pathlib import Path

import click

from demoreel.cli.options import Address, Bounded

_META_OPTIONS = (
    click.option("--subject", default=None, help="who demonstrated (take metadata)"),
    click.option("--label", default=None, help="demonstration label, e.g. pick-place"),
    click.option("--take", "take_no", type=Bounded(0, 2**31 - 1, kind=int), default=None, help="take number"),
    click.option("--notes", default=None, help="free notes"),
)


def _meta_options(fn):
    for opt in reversed(_META_OPTIONS):
        fn = opt(fn)
    return fn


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
@_meta_options
def import_(file: Path, out: Path, fmt: str | None, body: int, subject, label, take_no, notes) -> None:
    """Import a Kinect CSV or NTU RGB+D .skeleton FILE as a take."""
    from demoreel.recorder.importers.formats import import_take

    path, frames = import_take(file, out, fmt, body=body, subject=subject, label=label, take=take_no, notes=notes)
    span = (frames.stamp_ns[-1] - frames.stamp_ns[0]) / 1e9
    tracked = int((frames.tracking_state != 0).any(axis=0).sum())
    click.echo(f"{path}: {len(frames)} frames, {span:.2f} s, {tracked} joints with data")


@click.command("record")
@click.option(
    "--listen",
    "address",
    type=Address(any_port=True),
    required=True,
    metavar="HOST:PORT",
    help="UDP address to receive frames on (port 0: any free port, printed)",
)
@click.option(
    "-o",
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="the take to write; TAKE.mcap.part until a clean stop",
)
@click.option(
    "--max-jump",
    "max_jump_s",
    type=Bounded(0, 86400, lo_open=True),
    default=60.0,
    show_default=True,
    help="drop a frame stamped more than this many seconds after the previous one",
)
@_meta_options
def record(address: tuple[str, int], out: Path, max_jump_s: float, subject, label, take_no, notes) -> None:
    """Record frames sent over UDP (one JSON object per datagram) until Ctrl-C or SIGTERM."""
    import signal

    from demoreel.recorder.live.wire import record_udp
    from demoreel.schemas.outputs import TAKE, check_output

    host, port = address
    part = out.with_name(out.name + ".part")
    check_output(out, TAKE)
    # a .part is what a killed recording left: its frames are only safe once recovered
    check_output(part, TAKE, hint=f"run `demoreel recover {part}` on it first")
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))

    def listening(bound: tuple[str, int]) -> None:
        click.echo(f"demoreel record: listening on {bound[0]}:{bound[1]}, writing {part}", err=True)

    stats = record_udp(
        host,
        port,
        out,
        dict(subject=subject, label=label, take=take_no, notes=notes),
        should_stop=lambda: bool(stop),
        on_listening=listening,
        max_jump_s=max_jump_s,
    )
    click.echo(f"demoreel record: {stats.summary()}", err=True)


@click.command("stream-synth")
@click.argument("address", metavar="HOST:PORT", type=Address())
@click.argument("demo", type=click.Choice(["pick-place", "pour"]), default="pick-place")
@click.option(
    "--seed", type=Bounded(0, 2**32 - 1, kind=int), default=0, show_default=True, help="synthetic take's seed"
)
@click.option(
    "--speed",
    type=Bounded(0, 1000, lo_open=True),
    default=1.0,
    show_default=True,
    help="playback speed: 2 sends twice as fast as real time",
)
@click.option("--noise", type=click.Choice(["kinect", "none"]), default="kinect", show_default=True)
@click.option(
    "--log",
    "log_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="write 'stamp_ns,sent_ns' per frame sent (sender's log)",
)
def stream_synth(
    address: tuple[str, int], demo: str, seed: int, speed: float, noise: str, log_path: Path | None
) -> None:
    """Send a synthetic take to HOST:PORT in real time, in `record`'s wire format."""
    from demoreel.recorder.live.wire import send_frames
    from demoreel.recorder.synthetic import synthesize
    from demoreel.schemas.outputs import check_output, written_atomically

    host, port = address
    if log_path is not None:
        check_output(log_path, "log")  # never over anything: a take, or another run's log
    take = synthesize(demo, seed=seed, noise=noise)
    hello = {"subject": "synthetic", "label": demo, "notes": f"stream-synth seed {seed} noise {noise}"}
    with (
        written_atomically(log_path) if log_path else contextlib.nullcontext() as tmp,
        open(tmp, "w", buffering=1) if tmp else contextlib.nullcontext() as log,
    ):
        if log:
            log.write("stamp_ns,sent_ns\n")
        sent = send_frames(
            take.frames,
            host,
            port,
            speed=speed,
            hello=hello,
            on_sent=(lambda s, t: log.write(f"{s},{t}\n")) if log else None,
        )
    click.echo(f"sent {sent} frames of {demo} (seed {seed}) to {host}:{port}", err=True)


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
