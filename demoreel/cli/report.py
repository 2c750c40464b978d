"""``demoreel report``: one self-contained HTML quality report of takes, derived files, folders
or globs."""

from __future__ import annotations

import glob
from pathlib import Path

import click

from demoreel.cli.options import echo_json, progress_bar
from demoreel.cli.view import take_paths
from demoreel.schemas.errors import InputError, check_input_file


def _has_glob(p: Path) -> bool:
    return any(c in str(p) for c in "*?[")


def split_tasks(paths: tuple[Path, ...]) -> tuple[tuple[Path, ...], list[Path]]:
    """PATHS less the task files named (``*.task.mcap``), and the task files: those named and
    those in the folders named."""
    tasks = [p for p in paths if p.name.endswith(".task.mcap") and p.is_file()]
    for p in paths:
        if p.is_dir():
            tasks += sorted(p.glob("*.task.mcap"))
    return tuple(p for p in paths if p not in tasks), tasks


def report_inputs(paths: tuple[Path, ...], derived_dir: Path | None = None) -> list[tuple[Path, Path | None]]:
    """The takes a report covers, in order, each once, with its derived file (None: the one
    beside it). PATHS are takes, derived files (standing for the take beside them), folders
    (their takes) or glob patterns (``'archive/*.mcap'``, quoted so the shell leaves them)."""
    from demoreel.pipeline.derived.file import derived_path_for
    from demoreel.schemas.outputs import file_identity

    takes: list[Path] = []
    for p in paths:
        if not p.exists() and _has_glob(p):
            found = sorted(Path(x) for x in glob.glob(str(p)))
            if not found:
                raise InputError(p, "", "the pattern matches no file")
            named = [f for f in found if f.is_dir() or f.suffix == ".mcap"]
            takes += take_paths(tuple(named))
        elif p.is_dir():
            takes += take_paths((p,))
        elif not p.exists():
            raise InputError(p, "", "no such file")
        else:
            takes.append(check_input_file(p))  # a FIFO or a device: refused now, never opened
    out: dict[tuple, Path] = {}  # one entry per file, however it was named
    for t in takes:
        if t.name.endswith(".derived.mcap"):  # a derived file stands for the take beside it
            beside = t.with_name(t.name.removesuffix(".derived.mcap") + ".mcap")
            if not beside.exists():
                raise InputError(t, "", f"is a derived file and its take {beside.name} is not beside it")
            t = beside
        out.setdefault(file_identity(t), t)
    return [(t, None if derived_dir is None else derived_path_for(t, derived_dir)) for t in out.values()]


@click.command()
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", "out", required=True, type=click.Path(path_type=Path), help="The HTML report to write.")
@click.option(
    "--config",
    "config_path",
    type=click.Path(path_type=Path),
    help="TOML whose [report] section sets the thresholds (docs/configuration.md, `[report]`).",
)
@click.option(
    "--derived-dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Where the derived files are (process -o DIR). Default: beside each take.",
)
@click.option("--json", "as_json", is_flag=True, help="Print what the report found, take by take, as JSON.")
def report(
    paths: tuple[Path, ...], out: Path, config_path: Path | None, derived_dir: Path | None, as_json: bool
) -> None:
    """Write one self-contained HTML quality report of PATHS: takes, derived files, task files,
    folders or quoted globs. One take: its section; several: an archive (flagged takes worst
    first, distributions, a sortable table, a section per take). A task file (`demoreel
    learn`) gets its section first (the takes on its phase, the band, the outliers, the plans),
    and the takes it lists show their verdict. Exit status 1 when a take could not be read (its
    row says why), 2 for bad arguments."""
    from rich.console import Console
    from rich.progress import TextColumn

    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.derived.file import derived_path_for
    from demoreel.replay.report.write import write_report
    from demoreel.schemas.outputs import REPORT, check_output

    config = load_config(config_path).report
    if derived_dir is not None and not derived_dir.is_dir():
        raise InputError(derived_dir, "", "no such folder (--derived-dir)")
    paths, tasks = split_tasks(paths)
    takes = report_inputs(paths, derived_dir) if paths else []
    if not takes and not tasks:
        raise InputError(out, "", "nothing to report: no take and no task file")
    inputs = [t for t, _ in takes] + [d for _, d in takes if d is not None] + tasks
    inputs += [derived_path_for(t) for t, d in takes if d is None] + ([config_path] if config_path else [])
    check_output(out, REPORT, inputs=inputs, replace=True, hint="choose another -o")
    out.parent.mkdir(parents=True, exist_ok=True)
    with progress_bar("report", Console(stderr=True), TextColumn("{task.description}", markup=False)) as bar:
        task = bar.add_task("", total=len(takes))

        def step(take: Path | None, name: str) -> None:
            bar.update(task, description=f"{name} {take.name}" if take else f"{name} {out.name}")

        reports = write_report(out, takes, config, tasks=tasks, on_take=lambda _: bar.advance(task), on_step=step)
    failed = [r for r in reports if r.error]
    for r in failed:
        click.echo(
            f"demoreel: {r.error}" if str(r.take) in (r.error or "") else f"demoreel: {r.take}: {r.error}", err=True
        )
    flagged = sum(1 for r in reports if r.flags and not r.error)
    if as_json:
        echo_json(
            {
                "report": str(out),
                "takes": [
                    {
                        "take": str(r.take),
                        "derived": None if r.derived is None else str(r.derived),
                        "flags": [
                            {"key": c.key, "value": c.value, "threshold": c.threshold, "text": c.text()}
                            for c in r.flags
                        ],
                        "error": r.error,
                    }
                    for r in reports
                ],
                "tasks": [str(t) for t in tasks],
                "flagged": flagged,
                "unreadable": len(failed),
            }
        )
    else:
        with_tasks = f", {len(tasks)} task{'s' if len(tasks) != 1 else ''}" if tasks else ""
        click.echo(
            f"wrote {out}: {len(reports)} take{'s' if len(reports) != 1 else ''}{with_tasks}, {flagged} flagged, "
            f"{len(failed)} could not be read  (open it in a browser: file://{out.resolve()})"
        )
    if failed:
        raise click.exceptions.Exit(1)
