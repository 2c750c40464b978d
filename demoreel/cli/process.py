"""``demoreel process``: takes -> derived files, a thin layer over :func:`demoreel.pipeline.runner.process_takes`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from demoreel.cli.options import MAX_BATCH, Bounded, config_options, progress_bar
from demoreel.cli.text import cleaning_table, dmp_line, ik_line
from demoreel.pipeline.config import load_config
from demoreel.pipeline.runner import ProcessResult, process_takes


@click.command()
@click.argument("takes", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write derived files into this folder (default: beside each take).",
)
@config_options
@click.option("--force", is_flag=True, help="Reprocess even when the derived file is up to date.")
@click.option("--json", "as_json", is_flag=True, help="Print per-take statistics as JSON.")
@click.option(
    "--batch",
    default=32,
    show_default=True,
    type=Bounded(1, MAX_BATCH, kind=int),
    help="Takes processed together: their IK is one batched solve (same solutions, more poses/s).",
)
def process(
    takes: tuple[Path, ...],
    out_dir: Path | None,
    config_path: Path | None,
    preset: str | None,
    force: bool,
    as_json: bool,
    batch: int,
) -> None:
    """Clean TAKES into NAME.derived.mcap: /clean/windows, /clean/pose, /clean/histograms, then
    solve Baxter right-arm IK for every pose: /ik/joint_states, /ik/status ([ik] in the config),
    then learn DMPs and plan: /dmp/model, /dmp/plan/NAME ([dmp])."""
    from rich.console import Console
    from rich.progress import TextColumn

    config = load_config(config_path, preset)
    with progress_bar("process", Console(stderr=True), TextColumn("{task.description}")) as bar:
        task = bar.add_task("", total=len(takes))

        def done(result: ProcessResult) -> None:
            if result.skipped:
                bar.console.print(f"{result.derived}: up to date, skipped (--force reprocesses)")
            bar.update(task, advance=1, description=result.take.name)

        results = process_takes(list(takes), config, out_dir=out_dir, force=force, batch=batch, on_result=done)
    if as_json:
        doc = [
            {"take": str(r.take), "derived": str(r.derived), "skipped": r.skipped, **r.summary.to_json()}
            for r in results
        ]
        json.dump(doc, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        Console(width=None if sys.stdout.isatty() else 160).print(cleaning_table(results))
        for r in results:
            if r.summary.ik is not None:
                click.echo(ik_line(r.take.name, r.summary.ik))
            if r.summary.dmp is not None:
                click.echo(dmp_line(r.take.name, r.summary.dmp))
            elif "dmp" in r.stats and r.stats["dmp"].message:
                click.echo(f"dmp {r.take.name}: {r.stats['dmp'].message}")
        for r in results:
            if not r.skipped:
                click.echo(f"wrote {r.derived}")
