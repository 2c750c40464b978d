"""``demoreel reprocess``: an archive of takes -> derived files, a summary and the archive's
report; a thin layer over :func:`demoreel.pipeline.archive.reprocess` and
:func:`demoreel.replay.report.archive_report`, which it runs one after the other."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import click

from demoreel.cli.options import ARCHIVE_BATCH, MAX_BATCH, Bounded, config_options, echo_json, note, progress_bar

if TYPE_CHECKING:
    from demoreel.pipeline.archive import ArchiveRun
    from demoreel.replay.report import ArchiveReport

# Local worker processes at most: each is a Python process of about 150 MB.
MAX_WORKERS = 256


def run_json(run: ArchiveRun, report: ArchiveReport) -> dict:
    """What ``--json`` prints: the summary's rows, the run's totals and the report."""
    return {
        "takes": [r.flat() for r in run.rows],
        "counts": run.counts(),
        "skipped": dict(run.skipped),
        "summary": {"parquet": str(run.summary_parquet), "csv": str(run.summary_csv), "written": run.summary_written},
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
@click.option(
    "--force",
    is_flag=True,
    help="Process every take, even those whose derived file is up to date, and replace derived files even with "
    "worse results.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary (every take's row) as JSON.")
@click.option(
    "--batch",
    type=Bounded(1, MAX_BATCH, kind=int),
    help=f"At most this many takes per task: their IK is one batched solve.  [default: {ARCHIVE_BATCH}]",
)
def reprocess_cmd(
    inputs: tuple[str, ...],
    config_path: Path | None,
    preset: str | None,
    overrides: tuple[str, ...],
    workers: int | None,
    scheduler: str | None,
    out_dir: Path | None,
    force: bool,
    as_json: bool,
    batch: int | None,
) -> None:
    """Process every take (*.mcap, not *.derived.mcap) under the folders and globs given, skipping
    those whose derived file is up to date, and write summary.parquet, summary.csv and the
    quality report of every take, report.html. Derived files, reports and summaries named among
    the arguments (a shell glob over a folder) are skipped. Each take gets the config the command
    line gives, else the one its derived file records, else the preset of its label, else the
    defaults.

    Exit status 0 when every take is processed or up to date, 1 when any failed (or errored) or
    kept its derived file because the new results were worse."""
    from rich.console import Console
    from rich.progress import TextColumn, TimeRemainingColumn

    from demoreel.cli.text import config_origins_line, skipped_line
    from demoreel.pipeline.archive import DEFAULT_BATCH, PROCESSING, ArchiveProgress, reprocess
    from demoreel.pipeline.config import ConfigRequest
    from demoreel.replay.report import archive_report

    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers is for the local pool; a cluster's workers are its own")
    request = ConfigRequest.of(config_path, preset, overrides)
    err = Console(stderr=True)
    # a log file gets the lines printed at the end, not bar frames
    columns = (TextColumn("{task.description}", markup=False), TextColumn("ETA"), TimeRemainingColumn())
    with progress_bar("reprocess", err, *columns) as bar:
        task = bar.add_task("finding takes", total=None)
        phase = [""]

        def progress(p: ArchiveProgress) -> None:
            if p.phase != phase[0]:  # a new phase: its own count and its own rate for the ETA
                phase[0] = p.phase
                bar.reset(task, total=p.total)
            what = f"{p.step} {Path(p.take).name}" if p.phase == PROCESSING else f"{p.phase} {Path(p.take).name}"
            bar.update(task, completed=p.done, description=what)

        try:
            run = reprocess(
                inputs,
                request,
                out_dir=out_dir,
                workers=workers,
                scheduler=scheduler,
                force=force,
                batch=DEFAULT_BATCH if batch is None else batch,
                on_progress=progress,
            )
        except KeyboardInterrupt:
            bar.stop()
            done = int(bar.tasks[0].completed)
            click.echo(f"demoreel reprocess: interrupted after {done} takes; run it again to go on", err=True)
            raise
        if run.skipped:
            note(bar.console, skipped_line(dict(run.skipped)))
        note(bar.console, config_origins_line(run.rows))
        bar.reset(task, total=len(run.rows), description="report")
        report = archive_report(
            run,
            request.base_config().report,
            lambda r: bar.update(task, advance=1, description=f"report {Path(r.take).name}"),
        )
    if as_json:
        echo_json(run_json(run, report))
    else:
        for line in report_lines(run, report):
            click.echo(line)
    if not run.ok:
        raise click.exceptions.Exit(1)


def report_lines(run: ArchiveRun, report: ArchiveReport) -> list[str]:
    """The text form: the counts, one line per failed or kept take, where the summary and the
    report are."""
    from demoreel.pipeline.archive import ERROR, FAILED, KEPT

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
    lines += [f"{r.status}: {r.error}" for r in run.rows if r.status in (FAILED, ERROR, KEPT)]
    if run.summary_written:
        lines.append(f"wrote {run.summary_parquet} and {run.summary_csv}")
    else:
        lines.append(f"{run.summary_parquet} and {run.summary_csv} are up to date (these rows)")
    if report.up_to_date:
        lines.append(f"{report.path} is up to date (made from these files)")
    else:
        lines.append(f"wrote {report.path}")
    return lines
