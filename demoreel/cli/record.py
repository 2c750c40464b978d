"""``demoreel record``: frames sent over UDP into a take, written as they arrive."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Address, Bounded, meta_options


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
    type=Bounded(0, 60, lo_open=True),
    default=60.0,
    show_default=True,
    help="drop a frame stamped more than this many seconds away from the frames around it (at most 60: "
    "the longest gap a take holds)",
)
@click.option(
    "--body",
    type=Bounded(0, 2**64 - 1, kind=int),
    default=None,
    help="record this tracker body id only (default: the first frame's body)",
)
@meta_options
def record(
    address: tuple[str, int], out: Path, max_jump_s: float, body: int | None, subject, label, take_no, notes
) -> None:
    """Record frames sent over UDP (one JSON object per datagram) until Ctrl-C or SIGTERM."""
    import signal

    from demoreel.recorder.live import record_udp
    from demoreel.schemas.outputs import TAKE, check_output, part_path_for

    host, port = address
    part = part_path_for(out)
    check_output(out, TAKE)  # and its .part: what a killed recording left is only safe once recovered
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
        body=body,
    )
    click.echo(f"demoreel record: {stats.summary()}", err=True)
