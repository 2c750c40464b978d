"""What several ``demoreel`` subcommands share: option types (numbers that are finite and in
range, network addresses; a bad value is click's usage error, one ``demoreel:`` line, exit 2),
the take-metadata and config options, the progress bars and JSON on stdout."""

from __future__ import annotations

import ipaddress
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

if TYPE_CHECKING:
    from rich.console import Console
    from rich.progress import Progress, ProgressColumn

_F = TypeVar("_F", bound=Callable[..., Any])  # a command function


class Bounded(click.ParamType):
    """A finite number in ``[lo, hi]`` (``lo_open``: excluding ``lo``); ``kind`` float or int."""

    def __init__(self, lo: float, hi: float, *, kind: type[float] | type[int] = float, lo_open: bool = False) -> None:
        self.lo, self.hi, self.kind, self.lo_open = lo, hi, kind, lo_open
        self.name = "integer" if kind is int else "number"

    def convert(self, value: object, param: click.Parameter | None, ctx: click.Context | None) -> float:
        if isinstance(value, self.kind) and not isinstance(value, bool):
            x = value
        else:
            try:
                x = self.kind(str(value).strip())
            except ValueError:
                self.fail(f"{value!r} is not a {self.name}", param, ctx)
        if isinstance(x, float) and not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        low_ok = x > self.lo if self.lo_open else x >= self.lo
        if not (low_ok and x <= self.hi):
            self.fail(f"{value!r} is not in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]", param, ctx)
        return x


class Address(click.ParamType):
    """``HOST:PORT`` -> ``(host, port)``: a host name, an IPv4 address or an IPv6 address in
    brackets (``[::1]:5005``), and an ASCII port; port 0 only where ``any_port``. An empty
    host (``[]:0``, ``:5005``), an unbracketed or unclosed IPv6 address, and digits of other
    scripts (``１２``) are refused: each would otherwise name another address than the one
    meant."""

    name = "HOST:PORT"

    def __init__(self, *, any_port: bool = False) -> None:
        self.any_port = any_port

    def convert(self, value: object, param: click.Parameter | None, ctx: click.Context | None) -> tuple[str, int]:
        if isinstance(value, tuple):
            return value
        text = str(value)
        lowest = 0 if self.any_port else 1
        host, port = _split_address(text)
        if host is None or not (port.isascii() and port.isdigit()) or not lowest <= int(port) <= 65535:
            self.fail(f"{text!r} is not HOST:PORT (an ASCII port {lowest}-65535; IPv6 hosts in brackets)", param, ctx)
        return host, int(port)


_HOST_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789.-_")


def _split_address(text: str) -> tuple[str | None, str]:
    """(host, port text) of ``HOST:PORT``; host None when it is not a host."""
    if text.startswith("["):
        inner, sep, port = text[1:].partition("]:")
        try:
            ipaddress.IPv6Address(inner.split("%")[0])
        except ValueError:
            return None, port
        return (inner if sep else None), port
    host, sep, port = text.rpartition(":")
    if not sep or not host or not set(host) <= _HOST_CHARS or host.startswith(("-", ".")):
        return None, port
    return host, port


# Takes in one batched IK solve at most: its buffers grow with the batch's poses.
MAX_BATCH = 1000
# The archive's default batch (pipeline.archive.DEFAULT_BATCH, which a test compares it with),
# for the archive commands' --batch: importing the archive to read it would cost --help a second.
ARCHIVE_BATCH = 50


def config_options(command: _F) -> _F:
    """The ``--config``, ``--preset`` and ``--set`` options of every command that runs the
    stages: together a :class:`~demoreel.pipeline.config.ConfigRequest`
    (``ConfigRequest.of(config_path, preset, overrides)``)."""
    from demoreel.pipeline.config import preset_names  # the presets' file names: --help stays cheap

    command = click.option(
        "--set",
        "overrides",
        multiple=True,
        metavar="SECTION.KEY=VALUE",
        help="Set one key, a TOML value (--set clean.offsets=[0.3,-0.45,0]), checked like the file's; repeatable. "
        "It applies to whichever config a take gets.",
    )(command)
    command = click.option(
        "--preset",
        help=f"Start from a named preset: {', '.join(preset_names())} (`demoreel config presets` says what each is).",
    )(command)
    return click.option(
        "--config",
        "config_path",
        type=click.Path(path_type=Path),
        help="Stage config (TOML); keys and defaults in docs/configuration.md. Without --config or --preset "
        "a take gets the config its derived file records, else the preset of its label, else the defaults.",
    )(command)


def progress_bar(name: str, console: Console, *columns: ProgressColumn) -> Progress:
    """One bar over all takes on ``console``: NAME, the bar, done/total, elapsed, ``columns``;
    none when ``console`` is not a terminal (a log or a pipe would get only a blank line, which
    then stood before an error's one line): there the command's own final lines are all."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn(f"[bold]{name}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        *columns,
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )


def note(console: Console, line: str) -> None:
    """One line on a progress bar's ``console``, above the bar: as it is (no markup, so
    ``[clean]`` stays, no highlighting) and never wrapped (a log gets the whole line)."""
    console.print(line, markup=False, highlight=False, soft_wrap=True)


def status_spinner(name: str, console: Console) -> Progress:
    """One line of work without a count on ``console``: a spinner, NAME, what it is doing now
    (the task's description) and the time so far; none when ``console`` is not a terminal, as
    :func:`progress_bar`."""
    from rich.progress import Progress, SpinnerColumn, TaskID, TextColumn, TimeElapsedColumn

    class StepLine(Progress):
        """Draws each new step at once: a step shorter than the refresh interval (a plan's IK
        of a few poses) would otherwise never be seen."""

        def update(self, task_id: TaskID, **fields: Any) -> None:
            super().update(task_id, **{**fields, "refresh": True})

    return StepLine(
        SpinnerColumn(),
        TextColumn(f"[bold]{name}"),
        TextColumn("{task.description}", markup=False),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )


def finite(doc: Any) -> Any:
    """``doc`` with every NaN and infinity as None: JSON has no such numbers (``null``)."""
    if isinstance(doc, float):
        return doc if math.isfinite(doc) else None
    if isinstance(doc, dict):
        return {k: finite(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [finite(v) for v in doc]
    return doc


def echo_json(doc: Any) -> None:
    """What ``--json`` prints on stdout: ``doc`` indented, NaN and infinities as ``null``."""
    json.dump(finite(doc), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


META_OPTIONS = (
    click.option("--subject", default=None, help="who demonstrated (take metadata)"),
    click.option("--label", default=None, help="demonstration label, e.g. pick-place"),
    click.option("--take", "take_no", type=Bounded(0, 2**31 - 1, kind=int), default=None, help="take number"),
    click.option("--notes", default=None, help="free notes"),
)


def meta_options(fn: _F) -> _F:
    """The take-metadata options of every command that writes a take."""
    for opt in reversed(META_OPTIONS):
        fn = opt(fn)
    return fn
