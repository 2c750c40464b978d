"""``demoreel stream-synth``: a synthetic take sent in real time in ``record``'s wire format."""

from __future__ import annotations

import contextlib
from pathlib import Path

import click

from demoreel.cli.options import Address, Bounded


@click.command("stream-synth")
@click.argument("address", metavar="HOST:PORT", type=Address())
@click.argument("demo", type=click.Choice(["pick-place", "pour"]), default="pick-place")
@click.option(
    "--seed", type=Bounded(0, 2**32 - 1, kind=int), default=0, show_default=True, help="synthetic take's seed"
)
@click.option(
    "--speed",
    type=Bounded(0.001, 1000),
    default=1.0,
    show_default=True,
    help="playback speed, 0.001 to 1000: 2 sends twice as fast as real time",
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
    from demoreel.recorder.live import send_frames
    from demoreel.recorder.synthetic import synthesize
    from demoreel.schemas.atomic import written_atomically
    from demoreel.schemas.outputs import check_output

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
