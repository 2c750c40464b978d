"""The ``demoreel`` command, the top floor: one module per subcommand, each a thin layer over
library functions.

A subcommand's module is imported only when it is invoked, and imports the library inside the
command, so ``--help`` and light commands (``info``, ``inspect``) never pay for torch or rerun.

- :mod:`~demoreel.cli.demo` ``demo``: what a new user runs first
- :mod:`~demoreel.cli.synth`, :mod:`~demoreel.cli.import_`, :mod:`~demoreel.cli.record`,
  :mod:`~demoreel.cli.stream_synth`, :mod:`~demoreel.cli.recover`, :mod:`~demoreel.cli.info`:
  takes
- :mod:`~demoreel.cli.process`, :mod:`~demoreel.cli.config`, :mod:`~demoreel.cli.plan`,
  :mod:`~demoreel.cli.experiments`, :mod:`~demoreel.cli.export`, :mod:`~demoreel.cli.reprocess`,
  :mod:`~demoreel.cli.learn`: derived files, archives and tasks
- :mod:`~demoreel.cli.view`, :mod:`~demoreel.cli.inspect`, :mod:`~demoreel.cli.report`: replay
- :mod:`~demoreel.cli.options` what several subcommands share: option types, the config and
  metadata options, the progress bar
- :mod:`~demoreel.cli.text` results as terminal text
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import logging
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TextIO

import click

from demoreel import __version__
from demoreel.schemas.errors import InputError
from demoreel.schemas.threads import one_thread_environ


@dataclass(frozen=True)
class Entry:
    """A subcommand: its click command as ``module:attribute``, and its one-line help as the
    command's docstring starts (a test checks they agree), so ``demoreel --help`` lists every
    command without importing one."""

    target: str
    help: str


COMMANDS = {
    "demo": Entry(
        "demoreel.cli.demo:demo",
        "Make the thesis's two demonstrations (synthetic Kinect takes), process them (cleaning, IK, DMPs and the "
        "thesis's plans), run the thesis's experiments and save a recording of each.",
    ),
    "synth": Entry(
        "demoreel.cli.synth:synth", "Write a synthetic Kinect v2 take of DEMO (pick-place or pour) with ground truth."
    ),
    "import": Entry("demoreel.cli.import_:import_", "Import a Kinect CSV, NTU RGB+D .skeleton or BVH FILE as a take."),
    "record": Entry(
        "demoreel.cli.record:record",
        "Record frames sent over UDP (one JSON object per datagram) until Ctrl-C or SIGTERM.",
    ),
    "stream-synth": Entry(
        "demoreel.cli.stream_synth:stream_synth",
        "Send a synthetic take to HOST:PORT in real time, in `record`'s wire format.",
    ),
    "recover": Entry(
        "demoreel.cli.recover:recover",
        "Rewrite what a killed recorder left (TAKE.mcap or TAKE.mcap.part), or a damaged take, as a complete take.",
    ),
    "info": Entry(
        "demoreel.cli.info:info", "Channels, duration, layout, metadata, right-arm tracking and frame gaps of FILE."
    ),
    "process": Entry(
        "demoreel.cli.process:process",
        "Clean TAKES into NAME.derived.mcap: /clean/windows, /clean/pose, /clean/histograms, then solve Baxter "
        "right-arm IK for every pose: /ik/joint_states, /ik/status ([ik] in the config), then learn DMPs and plan: "
        "/dmp/model, /dmp/plan/NAME ([dmp]).",
    ),
    "config": Entry("demoreel.cli.config:config", "The stage config: the one a take gets, and the presets."),
    "plan": Entry(
        "demoreel.cli.plan:plan",
        "Plan a new start and goal from DERIVED's DMP and add it to DERIVED (rewritten atomically): "
        "/dmp/plan/NAME, its endpoint path and status.",
    ),
    "experiments": Entry(
        "demoreel.cli.experiments:experiments",
        "The thesis's generalisation queries for DERIVED's demonstration (its label), planned in joint and "
        "cartesian mode side by side, the early-turn measure, and the reachability boundary.",
    ),
    "export": Entry("demoreel.cli.export:export", "Export a plan for a robot."),
    "reprocess": Entry(
        "demoreel.cli.reprocess:reprocess_cmd",
        "Process every take (*.mcap, not *.derived.mcap) under the folders and globs given, skipping those whose "
        "derived file is up to date, and write summary.parquet, summary.csv and the quality report of every take, "
        "report.html.",
    ),
    "learn": Entry(
        "demoreel.cli.learn:learn",
        "Learn one task from the takes labelled LABEL under ARCHIVE (folders, globs, takes): their derived files are "
        "run or reused as `reprocess` does, their IK joints time-normalised and learned as a ProMP (mean and full "
        "covariance over the joints), each take scored against the others and the outliers listed with why.",
    ),
    "view": Entry(
        "demoreel.cli.view:view", "Show takes in Rerun: skeleton, cleaned poses, the Baxter arm, DMP plans and series."
    ),
    "inspect": Entry(
        "demoreel.cli.inspect:inspect",
        "One frame of a take: joints and states, its window, the cosine filter's verdict and why, the window's "
        "pose, IK solution and residual.",
    ),
    "report": Entry(
        "demoreel.cli.report:report",
        "Write one self-contained HTML quality report of PATHS: takes, derived files, task files, folders or quoted globs.",
    ),
}


class LazyGroup(click.Group):
    """Subcommands imported when one is run, never to list them."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in COMMANDS if self._available(name)]

    @staticmethod
    def _available(name: str) -> bool:
        module = COMMANDS[name].target.partition(":")[0]
        return importlib.util.find_spec(module) is not None

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS or not self._available(name):
            return None
        module, _, attr = COMMANDS[name].target.partition(":")
        return getattr(importlib.import_module(module), attr)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands and their one-line help from :data:`COMMANDS`, laid out as click does."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(name) for name in names)
        # shortened as click shortens a command's own help
        rows = [(name, click.Command(name, help=COMMANDS[name].help).get_short_help_str(limit)) for name in names]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="demoreel")
def cli() -> None:
    """Record, clean, retarget (Baxter IK), learn (DMP) and replay arm demonstrations."""


# The logger a library warning goes to; DEMOREEL_DEBUG=1 prints its lines on stderr.
LOG = logging.getLogger("demoreel")


@contextlib.contextmanager
def warnings_as_debug_lines() -> Iterator[None]:
    """Inside the block a warning a library raises (numpy, pandas, ...) is a debug line of
    :data:`LOG`, not text printed beside the command's own output or its one error line; the
    causes the commands know of are checked before they arise (a value float32 cannot hold)."""

    def log(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        LOG.debug("%s:%s: %s: %s", filename, lineno, category.__name__, message)

    if os.environ.get("DEMOREEL_DEBUG") and not LOG.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("demoreel debug: %(message)s"))
        LOG.addHandler(handler)
        LOG.setLevel(logging.DEBUG)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # each warning once per place, as Python shows them
        warnings.showwarning = log
        yield


def main(argv: list[str] | None = None) -> int:
    """Entry point: bad input, a bad option and a failed write (a full disk, a read-only
    folder) are each one ``demoreel:`` line on stderr and exit status 2, never a traceback;
    a library's warning is a debug line (:func:`warnings_as_debug_lines`), never printed."""
    one_thread_environ()  # before a command imports numpy
    with warnings_as_debug_lines():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        # without standalone mode click returns a command's `Exit(code)` instead of raising it
        status = cli.main(args=argv, prog_name="demoreel", standalone_mode=False)
    except InputError as err:
        click.echo(f"demoreel: {err}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("demoreel: aborted", err=True)
        return 130
    except click.UsageError as err:
        where = err.ctx.command_path if err.ctx is not None else "demoreel"
        click.echo(f"demoreel: {err.format_message()} (see `{where} --help`)", err=True)
        return 2
    except click.ClickException as err:
        click.echo(f"demoreel: {err.format_message()}", err=True)
        return 2 if err.exit_code in (1, 2) else err.exit_code
    except OSError as err:  # a write the disk refused: every writer names its file
        what = (err.strerror or str(err)).lower()
        click.echo(f"demoreel: {err.filename}: {what}" if err.filename else f"demoreel: {what}", err=True)
        return 2
    return status if isinstance(status, int) else 0
