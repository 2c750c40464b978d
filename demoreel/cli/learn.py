"""``demoreel learn``: the takes of one label in an archive -> one task file (a ProMP over their
joint trajectories, every take's verdict), and the held-out evaluation; a thin layer over
:func:`demoreel.pipeline.archive.learn.learn_archive`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import click

from demoreel.cli.options import ARCHIVE_BATCH, MAX_BATCH, Bounded, config_options, echo_json, progress_bar

if TYPE_CHECKING:
    from demoreel.pipeline.archive.learn import LearnRun

MAX_WORKERS = 256


def _num(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def learn_json(run: LearnRun) -> dict:
    """What ``--json`` prints: the task, every take with its verdict (and, with
    ``--leave-one-out``, its held-out errors), the medians at the top level."""
    held = {h.take: h for h in run.evaluation.takes} if run.evaluation is not None else {}
    takes = []
    for t in run.task.takes:
        row = {
            "take": t.name,
            "sha256": t.take_sha256,
            "used": t.used,
            "log_likelihood": _num(t.log_likelihood),
            "score": _num(t.score),
            "outlier": t.outlier,
            "reason": t.reason or None,
            "worst_joints": list(t.worst_joints),
        }
        if t.name in held:
            row.update({k: v for k, v in held[t.name].to_json().items() if k != "take"})
        takes.append(row)
    s = run.stats
    out: dict = {
        "task": str(run.out),
        "label": run.task.model.label,
        "takes": takes,
        "outliers": s.outliers,
        "used": s.used,
        "basis_functions": s.basis.count,
        "basis_reason": s.basis.reason,
        "alignment": s.alignment,
        "noise_std_rad": list(s.noise_std_rad),
        "skipped": [{"take": str(p), "error": e} for p, e in run.skipped],
        "wall_s": run.wall_s,
    }
    if run.evaluation is not None:
        out.update({k: v for k, v in run.evaluation.to_json().items() if k != "takes"})
    return out


def learn_lines(run: LearnRun) -> list[str]:
    """The text form: the task, its outliers with their reasons, the held-out table."""
    from demoreel.cli.text import task_lines

    lines = task_lines(run.task, run.stats)
    lines += [f"left out: {e}" for _, e in run.skipped]
    ev = run.evaluation
    if ev is not None:
        truth = any(math.isfinite(h.promp_truth_rmse_rad) for h in ev.takes)
        head = f"{'held out':<28} {'ProMP rad':>10} {'DMP rad':>10} {'ratio':>6}"
        head += f" {'ProMP truth':>12} {'DMP truth':>10}" if truth else ""
        lines.append(head)
        for h in ev.takes:
            line = f"{h.take:<28} {h.promp_rmse_rad:>10.4f} {h.dmp_rmse_rad:>10.4f} {h.promp_rmse_rad / h.dmp_rmse_rad:>6.2f}"
            if truth:
                line += f" {h.promp_truth_rmse_rad:>12.4f} {h.dmp_truth_rmse_rad:>10.4f}"
            lines.append(line)
        line = (
            f"{'median':<28} {ev.median('promp_rmse_rad'):>10.4f} {ev.median('dmp_rmse_rad'):>10.4f} {ev.ratio:>6.2f}"
        )
        if truth:
            line += f" {ev.median('promp_truth_rmse_rad'):>12.4f} {ev.median('dmp_truth_rmse_rad'):>10.4f}"
        lines.append(line)
    lines.append(f"wrote {run.out} in {run.wall_s:.1f} s")
    return lines


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="ARCHIVE...")
@click.option(
    "--label", required=True, help="The demonstration label of the takes to learn from (their take record's)."
)
@click.option(
    "-o", "--out", "out", required=True, type=click.Path(path_type=Path), help="The task file to write: NAME.task.mcap."
)
@config_options
@click.option(
    "--workers", type=Bounded(1, MAX_WORKERS, kind=int), help="Local worker processes for the takes' derived files."
)
@click.option("--scheduler", metavar="ADDRESS", help="Process the takes on this Dask distributed scheduler.")
@click.option(
    "--derived-dir",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Where the derived files are, or go (as reprocess --out). Default: beside the takes.",
)
@click.option("--force", is_flag=True, help="Process every take again, even those whose derived file is up to date.")
@click.option(
    "--batch",
    default=ARCHIVE_BATCH,
    show_default=True,
    type=Bounded(1, MAX_BATCH, kind=int),
    help="At most this many takes per task.",
)
@click.option(
    "--skip-failed", is_flag=True, help="Leave out takes that cannot be read or whose IK failed, instead of stopping."
)
@click.option(
    "--leave-one-out",
    "evaluate",
    is_flag=True,
    help="Also predict each take from the others: ProMP vs single-take DMPs.",
)
@click.option(
    "--json", "as_json", is_flag=True, help="Print the task, its takes and (with --leave-one-out) the errors as JSON."
)
def learn(
    inputs: tuple[str, ...],
    label: str,
    out: Path,
    config_path: Path | None,
    preset: str | None,
    overrides: tuple[str, ...],
    workers: int | None,
    scheduler: str | None,
    out_dir: Path | None,
    force: bool,
    batch: int,
    skip_failed: bool,
    evaluate: bool,
    as_json: bool,
) -> None:
    """Learn one task from the takes labelled LABEL under ARCHIVE (folders, globs, takes): their
    derived files are run or reused as `reprocess` does, their IK joints time-normalised and
    learned as a ProMP (mean and full covariance over the joints), each take scored against the
    others and the outliers listed with why. Writes OUT (a task file: `plan`, `view`,
    `report` and `export` read it)."""
    from rich.console import Console

    from demoreel.pipeline.archive.learn import learn_archive
    from demoreel.pipeline.config import ConfigRequest, resolve_config

    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers is for the local pool; a cluster's workers are its own")
    # one config for every take of the task: the command line's (with --set), else the defaults
    config = resolve_config(ConfigRequest.of(config_path, preset, overrides)).config
    err = Console(stderr=True)
    with progress_bar("learn", err) as bar:
        task = bar.add_task("takes", total=None)
        run = learn_archive(
            inputs,
            label,
            out,
            config,
            out_dir=out_dir,
            workers=workers,
            scheduler=scheduler,
            force=force,
            batch=batch,
            skip_failed=skip_failed,
            evaluate=evaluate,
            on_rows=lambda rows, total: bar.update(task, total=total, advance=len(rows)),
        )
    if as_json:
        echo_json(learn_json(run))
    else:
        for line in learn_lines(run):
            click.echo(line)
