"""``demoreel process``: takes -> derived files, a thin layer over :mod:`demoreel.pipeline.runner`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from demoreel.cli.options import Bounded
from demoreel.pipeline.clean.accuracy import Accuracy
from demoreel.pipeline.config import load_config
from demoreel.pipeline.ik.summary import IkSummary
from demoreel.pipeline.runner import ProcessResult, process_takes
from demoreel.pipeline.summary import DmpSummary

# Takes in one batched IK solve at most: its buffers grow with the batch's poses.
MAX_BATCH = 1000


def _cm(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f}"


def _step(acc: Accuracy | None) -> str:
    """The largest orientation change between consecutive poses and the truth's own."""
    if acc is None or acc.max_orientation_step_deg is None:
        return "-"
    return f"{acc.max_orientation_step_deg:.1f} ({acc.truth_max_orientation_step_deg:.1f})"


def _table(results: list[ProcessResult]):
    from rich.table import Table

    table = Table(title="cleaning", title_justify="left")
    # medians over windows; RMSE against ground truth where the take has it
    for col in (
        "take",
        "windows",
        "no pose",
        "records",
        "discarded",
        "disc/win mean max",
        "wrist std cm x y z",
        "thumb range cm x y z",
        "RMSE cm",
        "RMSE deg",
        "max step deg (truth)",
        "outliers",
    ):
        table.add_column(col, justify="left" if col == "take" else "right")
    for r in results:
        s = r.summary
        frac, acc = s.discarded_fraction, s.accuracy
        wstd = " ".join(_cm(s.std_m["wrist"][a].median) for a in "xyz")
        trng = " ".join(_cm(s.range_m["thumb"][a].median) for a in "xyz")
        pos, ori = (None, None) if acc is None else (acc.position_rmse_cm, acc.orientation_rmse_deg)
        table.add_row(
            r.take.name + (" (up to date)" if r.skipped else ""),
            str(s.windows),
            str(s.windows_without_pose),
            str(s.records_in),
            str(s.records_discarded),
            "-" if frac.mean is None else f"{frac.mean:.2f} {frac.max:.2f}",
            wstd,
            trng,
            "-" if pos is None else f"{pos:.2f}",
            "-" if ori is None else f"{ori:.1f}",
            _step(acc),
            str(s.orientation_outlier_windows),
        )
    return table


def config_options(command):
    """The ``--config`` and ``--preset`` options of every command that runs the stages."""
    command = click.option("--preset", help="Start from a named preset (pipeline/presets/NAME.toml).")(command)
    return click.option(
        "--config",
        "config_path",
        type=click.Path(path_type=Path),
        help="Stage config (TOML); keys and defaults in the README.",
    )(command)


def progress_bar(name: str, console, *columns):
    """One bar over all takes on ``console``: NAME, the bar, done/total, elapsed, ``columns``;
    none when ``console`` is not a terminal (a log or a pipe would get only a blank line, which
    then stood before an error's one line)."""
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
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        Console(width=None if sys.stdout.isatty() else 160).print(_table(results))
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


def dmp_line(name: str, dmp: DmpSummary) -> str:
    """One line of DMP results for a take: the model, the reproduction and every plan's status."""
    mse = "-" if dmp.reproduction_mse_rad2 is None else f"{dmp.reproduction_mse_rad2:.4f}"
    end = "-" if dmp.goal_error_fraction is None else f"{100 * dmp.goal_error_fraction:.2f}%"
    plans = ", ".join(f"{n} {p.status}" + (f" ({p.detail})" if p.detail else "") for n, p in dmp.plans.items())
    filled = f", {dmp.interpolated} interpolated" if dmp.interpolated else ""
    return (
        f"dmp {name}: {dmp.basis_functions} basis functions over {dmp.tau_s:.1f} s ({dmp.samples} samples{filled}), "
        f"reproduction MSE {mse} rad^2, goal error {end} of a joint's range; plans: {plans}"
    )


def ik_line(name: str, ik: IkSummary) -> str:
    """One line of IK results for a take; says so plainly when the first pose failed."""
    line = f"ik {name}: {ik.solved}/{ik.poses} poses solved ({ik.tip})"
    if ik.poses:
        line += (
            f", max residual {ik.max_position_residual_mm:.2f} mm {ik.max_orientation_residual_deg:.2f} deg,"
            f" max joint step {ik.max_joint_step_rad:.2f} rad"
        )
    if ik.steps_over_velocity_limit is not None and ik.poses > 1:
        line += (
            f"; {ik.steps_over_velocity_limit} of {ik.poses - 1} steps over the velocity limit, fastest"
            f" {ik.worst_joint} {ik.worst_joint_speed_rad_s:.2f} rad/s ({100 * ik.max_speed_ratio:.0f}% of"
            f" {ik.worst_joint_limit_rad_s:g})"
        )
    if ik.failures:
        line += ", failed: " + ", ".join(f"{c} {r}" for r, c in ik.failures.items())
    if ik.first_pose_solved is False:
        line += "; FIRST POSE NOT SOLVED"
    return line
