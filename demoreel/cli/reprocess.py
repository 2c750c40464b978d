"""``demoreel reprocess``: an archive of takes -> derived files, a summary and the archive's
report; a thin layer over :func:`demoreel.pipeline.archive.reprocess` and
:func:`demoreel.replay.report.archive_report`, which it runs one after the other."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import click

from demoreel.cli.options import MAX_BATCH, Bounded, config_options, progress_bar
from demoreel.pipeline.archive import DEFAULT_BATCH, ERROR, FAILED, ArchiveRun, TakeRow, reprocess
from demoreel.pipeline.archive.table import Value
from demoreel.pipeline.config import load_config
from demoreel.replay.report import ArchiveReport, archive_report

# Local worker processes at most: each is a Python process with torch (~300 MB).
MAX_WORKERS = 256


def _jsonable(v: Value) -> Value:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def run_json(run: ArchiveRun, report: ArchiveReport) -> dict:
    """What ``--json`` prints: the summary's rows, the run's totals and the report."""
    return {
        "takes": [{k: _jsonable(v) for k, v in r.flat().items()} for r in run.rows],
        "counts": run.counts(),
        "summary": {"parquet": str(run.summary_parquet), "csv": str(run.summary_csv)},
        "report": str(report.path),
        "report_up_to_date": report.up_to_date,
        "report_wall_s": report.wall_s,
        "wall_s": run.wall_s + report.wall_s,
        "workers": run.workers,
        "scheduler": run.scheduler,
    }


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="DIR_OR_GLOB...")
@config_options
@click.option(
    "--workers",
    type=Bounded(1, MAX_WORKERS, kind=int),
    help="Local worker processes (default: the cores this process may use).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Run on this Dask distributed scheduler (e.g. tcp://host:8786); its workers must see the same files.",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write derived files (in the takes' sub-folders) and the summary here (default: beside the takes).",
)
@click.option("--force", is_flag=True, help="Process every take, even those whose derived file is up to date.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary (every take's row) as JSON.")
@click.option(
    "--batch",
    default=DEFAULT_BATCH,
    show_default=True,
    type=Bounded(1, MAX_BATCH, kind=int),
    help="At most this many takes per task: their IK is one batched solve.",
)
def reprocess_cmd(
    inputs: tuple[str, ...],
    config_path: Path | None,
    preset: str | None,
    workers: int | None,
    scheduler: str | None,
    out_dir: Path | None,
    force: bool,
    as_json: bool,
    batch: int,
) -> None:
    """Process every take (*.mcap, not *.derived.mcap) under the folders and globs given, skipping
    those whose derived file is up to date, and write summary.parquet, summary.csv and the
    quality report of every take, report.html.

    Exit status 0 when every take is processed or up to date, 1 when any failed (or errored)."""
    from rich.console import Console
    from rich.progress import TextColumn, TimeRemainingColumn

    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers is for the local pool; a cluster's workers are its own")
    config = load_config(config_path, preset)
    err = Console(stderr=True)
    # a log file gets the lines printed at the end, not bar frames
    columns = (TextColumn("{task.description}"), TextColumn("ETA"), TimeRemainingColumn())
    with progress_bar("reprocess", err, *columns) as bar:
        task = bar.add_task("takes", total=None)

        def progress(rows: Sequence[TakeRow], total: int) -> None:
            bar.update(task, total=total, advance=len(rows))

        try:
            run = reprocess(
                inputs,
                config,
                out_dir=out_dir,
                workers=workers,
                scheduler=scheduler,
                force=force,
                batch=batch,
                on_rows=progress,
            )
        except KeyboardInterrupt:
            bar.stop()
            done = int(bar.tasks[0].completed)
            click.echo(f"demoreel reprocess: interrupted after {done} takes; run it again to go on", err=True)
            raise
        bar.update(task, description="report", total=len(run.rows), completed=0)  # the same bar, again
        report = archive_report(run, config.report, lambda _: bar.update(task, advance=1))
    if as_json:
        json.dump(run_json(run, report), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        for line in report_lines(run, report):
            click.echo(line)
    if not run.ok:
        raise click.exceptions.Exit(1)


def report_lines(run: ArchiveRun, report: ArchiveReport) -> list[str]:
    """The text form: the counts, one line per failed take, where the summary and the report are."""
    counts = run.counts()
    n = len(run.rows)
    if not run.workers:
        where = "nothing to process"
    elif run.scheduler:
        where = f"on {run.scheduler}, {run.workers} worker threads"
    else:
        where = f"{run.workers} worker processes"
    wall_s = run.wall_s + report.wall_s
    rate = f", {n / wall_s:.1f} takes/s" if wall_s > 0 else ""
    lines = [
        f"reprocess: {n} takes: " + ", ".join(f"{c} {s}" for s, c in counts.items()) + f" in {wall_s:.1f} s"
        f" ({where}{rate})"
    ]
    lines += [f"{r.status}: {r.error}" for r in run.rows if r.status in (FAILED, ERROR)]
    lines.append(f"wrote {run.summary_parquet} and {run.summary_csv}")
    if report.up_to_date:
        lines.append(f"{report.path} is up to date (made from these files)")
    else:
        lines.append(f"wrote {report.path}")
    return lines
