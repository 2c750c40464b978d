"""The ``demoreel`` command, the top floor: one module per subcommand, each a thin layer over
library functions.

A subcommand's module is imported only when it is invoked, and imports the library inside the
command, so ``--help`` and light commands (``info``, ``inspect``) never pay for torch or rerun.

- :mod:`~demoreel.cli.demo` ``demo``: what a new user runs first
- :mod:`~demoreel.cli.synth`, :mod:`~demoreel.cli.import_`, :mod:`~demoreel.cli.record`,
  :mod:`~demoreel.cli.stream_synth`, :mod:`~demoreel.cli.recover`, :mod:`~demoreel.cli.info`:
  takes
- :mod:`~demoreel.cli.process`, :mod:`~demoreel.cli.plan`, :mod:`~demoreel.cli.experiments`,
  :mod:`~demoreel.cli.export`, :mod:`~demoreel.cli.reprocess`, :mod:`~demoreel.cli.learn`: derived
  files, archives and tasks
- :mod:`~demoreel.cli.view`, :mod:`~demoreel.cli.inspect`, :mod:`~demoreel.cli.report`: replay
- :mod:`~demoreel.cli.options` what several subcommands share: option types, the config and
  metadata options, the progress bar
- :mod:`~demoreel.cli.text` results as terminal text
"""

from __future__ import annotations

import importlib
import importlib.util

import click

from demoreel import __version__
from demoreel.schemas.errors import InputError

# name -> "module:attribute" of a click command.
COMMANDS = {
    "demo": "demoreel.cli.demo:demo",
    "synth": "demoreel.cli.synth:synth",
    "import": "demoreel.cli.import_:import_",
    "record": "demoreel.cli.record:record",
    "stream-synth": "demoreel.cli.stream_synth:stream_synth",
    "recover": "demoreel.cli.recover:recover",
    "info": "demoreel.cli.info:info",
    "process": "demoreel.cli.process:process",
    "plan": "demoreel.cli.plan:plan",
    "experiments": "demoreel.cli.experiments:experiments",
    "export": "demoreel.cli.export:export",
    "reprocess": "demoreel.cli.reprocess:reprocess_cmd",
    "learn": "demoreel.cli.learn:learn",
    "view": "demoreel.cli.view:view",
    "inspect": "demoreel.cli.inspect:inspect",
    "report": "demoreel.cli.report:report",
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for name in COMMANDS if self._available(name)]

    @staticmethod
    def _available(name: str) -> bool:
        module = COMMANDS[name].partition(":")[0]
        return importlib.util.find_spec(module) is not None

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS or not self._available(name):
            return None
        module, _, attr = COMMANDS[name].partition(":")
        return getattr(importlib.import_module(module), attr)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="demoreel")
def cli() -> None:
    """Record, clean, retarget (Baxter IK), learn (DMP) and replay arm demonstrations."""


def main(argv: list[str] | None = None) -> int:
    """Entry point: bad input, a bad option and a failed write (a full disk, a read-only
    folder) are each one ``demoreel:`` line on stderr and exit status 2, never a traceback."""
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
