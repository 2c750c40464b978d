"""``demoreel process``: takes -> derived files, a thin layer over :func:`demoreel.pipeline.runner.process_takes`."""

from __future__ import annotations

from pathlib import Path

import click

from demoreel.cli.options import MAX_BATCH, Bounded, config_options, echo_json, note, progress_bar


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
@click.option(
    "--force",
    is_flag=True,
    help="Reprocess even when the derived file is up to date, and replace it even when the new results are worse.",
)
@click.option("--json", "as_json", is_flag=True, help="Print per-take statistics as JSON.")
@click.option("--wide", is_flag=True, help="Every column of the table (it fits 80 columns without).")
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
    overrides: tuple[str, ...],
    force: bool,
    as_json: bool,
    wide: bool,
    batch: int,
) -> None:
    """Clean TAKES into NAME.derived.mcap: /clean/windows, /clean/pose, /clean/histograms, then
    solve Baxter right-arm IK for every pose: /ik/joint_states, /ik/status ([ik] in the config),
    then learn DMPs and plan: /dmp/model, /dmp/plan/NAME ([dmp]).

    Derived files, reports and summaries among TAKES (a shell glob over a folder) are skipped.
    Exit status 1 when a derived file was kept because the new results were worse."""
    from rich.console import Console
    from rich.progress import TextColumn

    from demoreel.cli.text import cleaning_table, config_line, console, dmp_line, ik_line, kept_line, skipped_line
    from demoreel.pipeline.config import ConfigRequest
    from demoreel.pipeline.runner import ProcessResult, TakeProgress, process_takes, split_takes

    request = ConfigRequest.of(config_path, preset, overrides)
    paths, skipped = split_takes(takes)
    if skipped:
        click.echo(skipped_line(skipped), err=True)
    if not paths:
        raise click.UsageError("no take among TAKES, only demoreel's own outputs")
    with progress_bar("process", Console(stderr=True), TextColumn("{task.description}", markup=False)) as bar:
        task = bar.add_task("", total=len(paths))
        done_so_far: dict[Path, float] = {}

        def moved(p: TakeProgress) -> None:
            before = done_so_far.get(p.take, 0.0)
            if p.done > before:
                done_so_far[p.take] = p.done
                bar.update(task, advance=p.done - before, description=f"{p.step} {p.take.name}")

        def done(result: ProcessResult) -> None:
            note(bar.console, config_line(result))
            if result.skipped:
                note(bar.console, f"{result.derived}: up to date, skipped (--force reprocesses)")
            if result.kept:
                note(bar.console, kept_line(result))

        results = process_takes(
            paths, request, out_dir=out_dir, force=force, batch=batch, on_result=done, on_progress=moved
        )
    if as_json:
        echo_json(
            [
                {
                    "take": str(r.take),
                    "derived": str(r.derived),
                    "skipped": r.skipped,
                    "written": not r.skipped and not r.kept,
                    "kept": list(r.kept) or None,
                    "config": r.config.origin if r.config else None,
                    **r.summary.to_json(),
                }
                for r in results
            ]
        )
    else:
        console(wide).print(cleaning_table(results, wide))
        for r in results:
            if r.summary.ik is not None:
                click.echo(ik_line(r.take.name, r.summary.ik))
            if r.summary.dmp is not None:
                click.echo(dmp_line(r.take.name, r.summary.dmp))
            elif "dmp" in r.stats and r.stats["dmp"].message:
                click.echo(f"dmp {r.take.name}: {r.stats['dmp'].message}")
        for r in results:
            if not r.skipped and not r.kept:
                click.echo(f"wrote {r.derived}")
    if any(r.kept for r in results):
        raise click.exceptions.Exit(1)
