"""``demoreel config``: the config a run would use, with each value's source, and the presets."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import click

from demoreel.cli.options import config_options, echo_json


@click.group("config")
def config() -> None:
    """The stage config: the one a take gets, and the presets."""


@config.command("show")
@click.argument("file", required=False, type=click.Path(path_type=Path))
@config_options
@click.option(
    "--derived-dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Where FILE's derived file is (process -o DIR). Default: beside it.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the config, its origin and each key's source as JSON.")
def show(
    file: Path | None,
    config_path: Path | None,
    preset: str | None,
    overrides: tuple[str, ...],
    derived_dir: Path | None,
    as_json: bool,
) -> None:
    """Print the effective config as TOML, each value's source after it (default, preset NAME,
    file PATH, recorded in FILE, --set); `--config` reads the output back as the same config.

    FILE, a take, gets what `process FILE` would give it: the command line's config, else the
    one its derived file records, else the preset of its label, else the defaults. FILE, a
    derived file, shows the config it was made with."""
    from demoreel.pipeline.config import ConfigRequest, config_toml, resolve_config
    from demoreel.pipeline.derived.file import derived_path_for
    from demoreel.pipeline.runner import take_config
    from demoreel.schemas.errors import InputError
    from demoreel.schemas.outputs import DERIVED, TAKE, file_kind

    request = ConfigRequest.of(config_path, preset, overrides)
    if file is None:
        resolved = resolve_config(request)
    else:
        kind = file_kind(file)
        if kind is None:
            raise InputError(file, "", "no such file")
        if kind == DERIVED:
            resolved = take_config(request, file, file, label="")
        elif kind == TAKE:
            resolved = take_config(request, file, derived_path_for(file, derived_dir))
        else:
            raise InputError(file, "", "not a take or a derived file")
    if as_json:
        echo_json(
            {
                "file": None if file is None else str(file),
                "origin": resolved.origin,
                "kind": resolved.kind,
                "config": dataclasses.asdict(resolved.config),
                "sources": resolved.every_source(),
            }
        )
    else:
        click.echo(config_toml(resolved, "the config" if file is None else f"the config of {file}"), nl=False)


@config.command("presets")
@click.option("--json", "as_json", is_flag=True, help="Print the presets as JSON.")
def presets(as_json: bool) -> None:
    """List the presets (`--preset NAME`), one line each."""
    from demoreel.pipeline.config import PRESET_DIR, preset_descriptions

    described = preset_descriptions()
    if as_json:
        echo_json([{"name": n, "description": d, "file": str(PRESET_DIR / f"{n}.toml")} for n, d in described.items()])
        return
    width = max(map(len, described), default=0)
    for name, description in described.items():
        click.echo(f"{name:{width}}  {description}")
