"""``demoreel record``: frames sent over UDP into a take, written as they arrive; optionally
watched live in Rerun, and optionally as a session of episodes, one take each."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from demoreel.cli.options import Address, Bounded, config_options, echo_json, meta_options, note, status_spinner

if TYPE_CHECKING:
    from collections.abc import Callable

    from demoreel.pipeline.config import PipelineConfig
    from demoreel.recorder.live import LiveStatus, Received, RecordStats, SessionStats
    from demoreel.replay.live import LiveView

# Seconds a take's live view may take to show its last data once the take is safe on disk.
CLOSE_S = 5.0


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
    type=click.Path(path_type=Path),
    required=True,
    help="the take to write (TAKE.mcap.part until a clean stop); with --episodes, the folder of the takes",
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
@click.option("--view", is_flag=True, help="watch live: spawn a Rerun viewer (or use the one on --viewer-port)")
@click.option(
    "--connect",
    "connect_url",
    metavar="URL",
    help="watch live in the Rerun viewer at URL (rerun+http://HOST:PORT/proxy)",
)
@click.option("--web", is_flag=True, help="watch live in a browser: serve the Rerun web viewer from this machine")
@click.option(
    "--viewer-port",
    type=Bounded(1, 65535, kind=int),
    default=9876,
    show_default=True,
    help="gRPC port of the spawned viewer (--view) or of the served data (--web)",
)
@click.option(
    "--web-port", type=Bounded(1, 65535, kind=int), default=9090, show_default=True, help="HTTP port of --web"
)
@click.option(
    "--episodes", type=Bounded(1, 9999, kind=int), default=None, help="record this many takes, LABEL-001.mcap, ..."
)
@click.option(
    "--episode-s",
    type=Bounded(0, 86400, lo_open=True),
    default=60.0,
    show_default=True,
    help="an episode's length, seconds (a key ends it sooner)",
)
@click.option(
    "--reset-s",
    type=Bounded(0, 3600),
    default=10.0,
    show_default=True,
    help="seconds between episodes, not recorded (the demonstrator goes back to the start)",
)
@click.option(
    "--first", type=Bounded(1, 9999, kind=int), default=1, show_default=True, help="number of the first episode"
)
@click.option("--json", "as_json", is_flag=True, help="print what was recorded as JSON (stdout) at the end")
@config_options
@meta_options
def record(
    address: tuple[str, int],
    out: Path,
    max_jump_s: float,
    body: int | None,
    view: bool,
    connect_url: str | None,
    web: bool,
    viewer_port: int,
    web_port: int,
    episodes: int | None,
    episode_s: float,
    reset_s: float,
    first: int,
    as_json: bool,
    config_path: Path | None,
    preset: str | None,
    overrides: tuple[str, ...],
    subject: str | None,
    label: str | None,
    take_no: int | None,
    notes: str | None,
) -> None:
    """Record frames sent over UDP (one JSON object per datagram) until Ctrl-C or SIGTERM.

    With --view, --connect or --web, the skeleton, the cleaning of each closed 0.5 s window
    and Baxter's arm on its IK are shown live in Rerun (what `demoreel view` shows later).
    With --episodes, one take per episode; keys on the terminal: n (or Enter, right) ends
    the episode, r (or left) records the last one again, q (or Esc) stops.

    On a terminal a status line shows the frames received, the frame rate, the share with the
    right hand tracked and the drops, updated twice a second; elsewhere (a log) only the
    start and end lines are written.
    """
    import signal

    from demoreel.schemas.outputs import TAKE, check_output

    modes = [m for m, on in (("--view", view), ("--connect", connect_url is not None), ("--web", web)) if on]
    if len(modes) > 1:
        raise click.UsageError(f"{' and '.join(modes)}: choose one way to watch")
    meta = dict(subject=subject, label=label, take=take_no, notes=notes)
    if episodes is not None:
        if not label:
            raise click.UsageError("--episodes needs --label: the takes are named LABEL-001.mcap, ...")
        if take_no is not None:
            raise click.UsageError("--episodes numbers the takes itself (--first); drop --take")
        if out.exists() and not out.is_dir():
            raise click.UsageError(f"-o {out}: with --episodes, -o is a folder")
    else:
        check_output(out, TAKE)  # and its .part: what a killed recording left is only safe once recovered
    stop: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))

    request = (config_path, preset, overrides)
    watch = _watcher(modes[0] if modes else None, connect_url, viewer_port, web_port, request, label)
    try:
        if episodes is None:
            _one_take(address, out, meta, max_jump_s, body, watch, stop, as_json)
        else:
            out.mkdir(parents=True, exist_ok=True)
            _episodes(address, out, meta, max_jump_s, body, watch, stop, episodes, episode_s, reset_s, first, as_json)
    finally:
        if watch is not None:
            watch.close()


def _say(text: str) -> None:
    click.echo(f"demoreel record: {text}", err=True)


class _Watch:
    """The live view of each take of a session, all in one viewer."""

    def __init__(self, mode: str, url: str | None, viewer_port: int, web_port: int, config: PipelineConfig) -> None:
        from demoreel.replay.rerun.live import Viewer, ViewerTarget

        kind = {"--view": "spawn", "--connect": "connect", "--web": "web"}[mode]
        port = viewer_port
        self.viewer = Viewer(ViewerTarget(kind, url=url, port=port, web_port=web_port))  # type: ignore[arg-type]
        self.config = config
        self.view: LiveView | None = None
        self._announced = False

    def start(self, path: Path) -> Callable[[Received], None]:
        """A live view of the take ``path``: its ``on_frame`` hook."""
        from demoreel.replay.live import LiveView
        from demoreel.replay.rerun.live import LiveRecording

        sink = LiveRecording(self.viewer, path.name.removesuffix(".mcap"), window_s=self.config.clean.window_s)
        view = self.view = LiveView(sink, self.config)
        if not self._announced:
            self._announced = True
            if self.viewer.web_url:
                _say(f"view: open {self.viewer.web_url} in a browser (data served at {self.viewer.url})")
            else:
                _say(f"view: streaming to {self.viewer.url}")
        return view.on_frame

    def end(self) -> None:
        if self.view is not None:
            _say(self.view.close(CLOSE_S).summary())
            self.view = None

    def close(self) -> None:
        self.end()
        self.viewer.close()


def _watcher(
    mode: str | None,
    url: str | None,
    viewer_port: int,
    web_port: int,
    request: tuple[Path | None, str | None, tuple[str, ...]],
    label: str | None,
) -> _Watch | None:
    """The live view of ``mode``, its config the one a take of ``label`` gets from ``request``
    (``--config``, ``--preset``, ``--set``: :func:`~demoreel.pipeline.config.resolve_config`)."""
    config_path, preset, overrides = request
    if mode is None:
        if config_path is not None or preset is not None or overrides:
            raise click.UsageError(
                "--config, --preset and --set set the live view's cleaning and IK: add --view, --connect or --web"
            )
        return None
    from demoreel.pipeline.config import ConfigRequest, resolve_config

    if mode == "--connect" and not (
        url is not None
        and url.startswith(("rerun://", "rerun+http://", "rerun+https://"))
        and url.rstrip("/").endswith("/proxy")
    ):
        raise click.UsageError(f"--connect {url!r}: expected rerun+http://HOST:PORT/proxy")
    config = resolve_config(ConfigRequest.of(config_path, preset, overrides), label=label or "")
    return _Watch(mode, url, viewer_port, web_port, config.config)


def _take_json(stats: RecordStats) -> dict:
    """What ``--json`` prints of one take."""
    return {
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


def _one_take(
    address: tuple[str, int],
    out: Path,
    meta: dict,
    max_jump_s: float,
    body: int | None,
    watch: _Watch | None,
    stop: list,
    as_json: bool = False,
) -> None:
    from rich.console import Console

    from demoreel.recorder.live import record_udp
    from demoreel.schemas.outputs import part_path_for

    host, port = address
    part = part_path_for(out)
    on_frame = watch.start(out) if watch is not None else None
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
            meta,
            should_stop=lambda: bool(stop),
            on_listening=listening,
            max_jump_s=max_jump_s,
            body=body,
            on_frame=on_frame,
            on_status=status,
        )
    _say(stats.summary())
    if as_json:
        echo_json(_take_json(stats))


def _episodes(
    address: tuple[str, int],
    out: Path,
    meta: dict,
    max_jump_s: float,
    body: int | None,
    watch: _Watch | None,
    stop: list,
    count: int,
    episode_s: float,
    reset_s: float,
    first: int,
    as_json: bool = False,
) -> None:
    from demoreel.recorder.live import EpisodeEvent, TerminalKeys, record_episodes

    host, port = address
    keys = TerminalKeys(sys.stdin) if sys.stdin is not None and sys.stdin.isatty() else None

    def event(e: EpisodeEvent) -> None:
        if e.kind == "listening":
            assert e.address is not None
            how = "keys: n end the episode, r record the last one again, q stop" if keys else "no terminal: no keys"
            _say(f"listening on {e.address[0]}:{e.address[1]}, {count} episodes of {episode_s:g} s into {out} ({how})")
        elif e.kind == "start":
            _say(f"episode {e.number}: recording {e.path}")
        elif e.kind == "end":
            if watch is not None:
                watch.end()
            assert e.stats is not None
            _say(f"episode {e.number}: {e.stats.summary()}")
        elif e.kind == "empty":
            if watch is not None:
                watch.end()
            _say(f"episode {e.number}: no frame came; nothing written, the number is recorded again")
        elif e.kind == "rejected":
            _say(f"episode {e.number}: moved to {e.path}; recording it again")
        elif e.kind == "reset":
            _say(f"reset: {reset_s:g} s before episode {e.number} (n: start it now)")

    with keys if keys is not None else contextlib.nullcontext():
        stats = record_episodes(
            host,
            port,
            out,
            meta["label"],
            count,
            {k: v for k, v in meta.items() if k not in ("label", "take")},
            episode_s=episode_s,
            reset_s=reset_s,
            command=keys.command if keys is not None else lambda: None,
            should_stop=lambda: bool(stop),
            on_event=event,
            observer=(lambda path, n: watch.start(path)) if watch is not None else (lambda path, n: None),
            max_jump_s=max_jump_s,
            first=first,
            body=body,
        )
    dropped = f"; {stats.between_episodes} frames between episodes not recorded" if stats.between_episodes else ""
    rejected = f", {len(stats.rejected)} moved to {out / '.rejected'}" if stats.rejected else ""
    _say(f"done: {len(stats.takes)} takes in {out}{rejected}{dropped}")
    if as_json:
        echo_json(_session_json(stats))


def _session_json(stats: SessionStats) -> dict:
    """What ``--json`` prints of a session of episodes."""
    return {
        "takes": [str(p) for p in stats.takes],
        "rejected": [str(p) for p in stats.rejected],
        "between_episodes": stats.between_episodes,
    }
