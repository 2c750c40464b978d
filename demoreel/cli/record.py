"""``demoreel record``: frames sent over UDP into a take, written as they arrive."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import Address, Bounded, echo_json, meta_options, note, status_spinner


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
@meta_options
@click.option("--json", "as_json", is_flag=True, help="print what was recorded as JSON (stdout) at the end")
def record(
    address: tuple[str, int], out: Path, max_jump_s: float, subject, label, take_no, notes, as_json: bool
) -> None:
    """Record frames sent over UDP (one JSON object per datagram) until Ctrl-C or SIGTERM.

    On a terminal a status line shows the frames received, the frame rate, the share with the
    right hand tracked and the drops, updated twice a second; elsewhere (a log) only the
    start and end lines are written."""
    import signal

    from rich.console import Console

    from demoreel.recorder.live import LiveStatus, record_udp
    from demoreel.schemas.outputs import TAKE, check_output

    host, port = address
    part = out.with_name(out.name + ".part")
    check_output(out, TAKE)
    # a .part is what a killed recording left: its frames are only safe once recovered
    check_output(part, TAKE, hint=f"make it a take first: `demoreel recover {part} -o {out}`")
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))

    with status_spinner("recording", Console(stderr=True)) as spinner:
        task = spinner.add_task("waiting for the first frame")

        def listening(bound: tuple[str, int]) -> None:
            note(spinner.console, f"demoreel record: listening on {bound[0]}:{bound[1]}, writing {part}")

        def status(now: LiveStatus) -> None:
            spinner.update(task, description=now.line())

        stats = record_udp(
            host,
            port,
            out,
            dict(subject=subject, label=label, take=take_no, notes=notes),
            should_stop=lambda: bool(stop),
            on_listening=listening,
            max_jump_s=max_jump_s,
            on_status=status,
        )
    click.echo(f"demoreel record: {stats.summary()}", err=True)
    if as_json:
        echo_json(
            {
                "take": str(stats.path),
                "frames": stats.frames,
                "duration_s": stats.span_s,
                "tracked_fraction": stats.tracked_fraction,
                "dropped": {
                    "malformed": stats.malformed,
                    "out_of_order": stats.out_of_order,
                    "time_jump": stats.time_jump,
                    "late_hello": stats.late_hello,
                },
                "reasons": dict(stats.reasons),
            }
        )
