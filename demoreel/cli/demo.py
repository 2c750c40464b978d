"""``demoreel demo``: what a new user runs first.

One function, :func:`run_demo`, runs a list of steps over a shared summary dict; the click
command prints as the steps go. Steps so far: make the thesis's two demonstrations as synthetic
takes (kinect noise, fixed seeds), summarise them as ``demoreel info`` would, then clean them
as ``demoreel process --preset DEMO`` would (derived files beside the takes, Baxter IK
included), print each one's IK line and DMP line (the ``[dmp]`` stage learned both and planned
the preset's thesis queries), run the thesis's experiments on each and print their tables, save
a Rerun recording per take, and write the quality report of both (``DIR/report.html``, as
``demoreel report`` would).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import click

from demoreel.schemas.errors import InputError

# The thesis's demonstrations with the seeds the demo always uses (same files every run).
DEMO_TAKES: tuple[tuple[str, int], ...] = (("pick-place", 1), ("pour", 2))

Echo = Callable[[str], None]


def make_takes(out: Path, summary: dict, echo: Echo) -> None:
    """Write ``DIR/pick-place.mcap`` and ``DIR/pour.mcap``; an existing identical take is kept."""
    from demoreel.recorder.synthetic import synthesize
    from demoreel.schemas.reader import read_mcap

    for demo, seed in DEMO_TAKES:
        path = out / f"{demo}.mcap"
        st = synthesize(demo, seed=seed, noise="kinect")
        wanted = json.loads(json.dumps(st.generator, sort_keys=True))
        status = "wrote"
        if path.exists():
            # a take is never modified: only the demo's own, identical take may stand there
            if read_mcap(path, topics=[]).json_metadata("generator", "params") != wanted:
                raise InputError(path, "", "exists and is not this demo's take; choose another --out")
            status = "kept"
        else:
            st.write(path)
        span = (st.frames.stamp_ns[-1] - st.frames.stamp_ns[0]) / 1e9
        summary["takes"].append(
            {
                "demo": demo,
                "seed": seed,
                "path": str(path),
                "frames": len(st.frames),
                "duration_s": round(float(span), 3),
                "status": status,
            }
        )
        echo(f"{status} {path}: {demo}, {len(st.frames)} frames, {span:.2f} s (synthetic, kinect noise, seed {seed})")


def summarise_takes(out: Path, summary: dict, echo: Echo) -> None:
    """The ``demoreel info`` essentials of each take: tracking of hand and thumb, gaps."""
    from demoreel.recorder.info import take_info

    for entry in summary["takes"]:
        info = take_info(entry["path"])
        tr = info["tracking"]
        entry["info"] = {
            "hand_tracked": tr["HandRight"]["tracked"],
            "thumb_tracked": tr["ThumbRight"]["tracked"],
            "gaps": len(info["gaps"]),
            "channels": {c["topic"]: c["messages"] for c in info["channels"]},
        }
        gen = info["metadata"]["generator"]["params"]["events"]
        echo(
            f"  {Path(entry['path']).name}: hand tracked {100 * tr['HandRight']['tracked']:.1f}%, "
            f"thumb tracked {100 * tr['ThumbRight']['tracked']:.1f}%, {len(gen['spikes_s'])} wrist spikes, "
            f"{len(gen['bursts_s'])} bad-hand bursts, {len(info['gaps'])} gaps > 0.2 s"
        )


def process_takes(out: Path, summary: dict, echo: Echo) -> None:
    """Clean each take with its demonstration's preset into ``NAME.derived.mcap`` (skipped when
    up to date) and report cleaning statistics and accuracy against the ground truth."""
    from demoreel.cli.text import _cm
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.runner import process_take

    for entry in summary["takes"]:
        res = process_take(entry["path"], load_config(preset=entry["demo"]))
        s, acc = res.summary, res.summary.accuracy
        # the demo's own synthetic takes: ground truth, and windows with records
        assert acc is not None and s.discarded_fraction.mean is not None
        entry["result"] = res
        entry["derived"] = {"path": str(res.derived), "skipped": res.skipped, **s.to_json()}
        wstd = " ".join(_cm(s.std_m["wrist"][a].median) for a in "xyz")
        echo(
            f"{'up to date' if res.skipped else 'cleaned'} {res.derived}: {s.windows} windows, "
            f"{s.windows_without_pose} without a pose, {s.records_discarded} of {s.records_in} "
            f"records discarded ({100 * s.discarded_fraction.mean:.0f}% a window on average), wrist std {wstd} cm "
            f"(median x y z); against ground truth {acc.position_rmse_cm:.2f} cm and "
            f"{acc.orientation_rmse_deg:.1f} deg RMSE, largest orientation change between poses "
            f"{acc.max_orientation_step_deg:.1f} deg (the truth's {acc.truth_max_orientation_step_deg:.1f} deg), "
            f"{s.orientation_outlier_windows} orientation outlier windows"
        )


def report_ik(out: Path, summary: dict, echo: Echo) -> None:
    """The ``[ik]`` stage's outcome per take (it ran in ``process``): success, residuals, and
    the joint speeds against the URDF's velocity limits."""
    from demoreel.cli.text import ik_line

    for entry in summary["takes"]:
        ik = entry["result"].summary.ik if "result" in entry else None
        if ik is not None:
            echo("  " + ik_line(Path(entry["path"]).name, ik))


def report_dmp(out: Path, summary: dict, echo: Echo) -> None:
    """The ``[dmp]`` stage's outcome per take (it ran in ``process``): the model, the
    reproduction and the thesis's plans of the preset."""
    from demoreel.cli.text import dmp_line

    for entry in summary["takes"]:
        dmp = entry["result"].summary.dmp if "result" in entry else None
        if dmp is not None:
            echo("  " + dmp_line(Path(entry["path"]).name, dmp))


def run_experiments(out: Path, summary: dict, echo: Echo) -> None:
    """``demoreel experiments`` on each derived file: the thesis's queries in joint and
    cartesian mode, the early-turn study and the reachability boundary, as tables."""
    from demoreel.cli.text import experiments_lines
    from demoreel.pipeline.derived.file import read_derived
    from demoreel.pipeline.dmp.stage import derived_config
    from demoreel.replay.report.cache import experiments_of

    for entry in summary["takes"]:
        derived = read_derived(entry["derived"]["path"])
        if derived.dmp_model is None:
            continue
        report = experiments_of(derived, derived_config(derived))  # a later report of the take reuses it
        entry["experiments"] = report.to_json()
        entry["experiments_report"] = report  # the quality report shows it too
        for line in experiments_lines(report):
            echo(line)


def save_recordings(out: Path, summary: dict, echo: Echo) -> None:
    """``DIR/NAME.rrd`` per demonstration (the Rerun recording, blueprint embedded, its ghost
    arm on the first plan) and how to open it; rerun is imported only here."""
    from demoreel.replay.rerun import ViewOptions, save_rrd, viewer_command
    from demoreel.replay.take_view import load_view

    for entry in summary["takes"]:
        view = load_view(entry["path"])
        plans = sorted((view.derived.dmp_plans or {}) if view.derived else {})
        rrd = save_rrd(view, Path(out) / f"{view.name}.rrd", ViewOptions(plan=plans[0] if plans else None))
        entry["rrd"] = str(rrd)
        echo(f"recording {rrd}: open it with `{viewer_command()} {rrd}` (or `demoreel view {entry['path']}`)")


def write_report(out: Path, summary: dict, echo: Echo) -> None:
    """``DIR/report.html``: the quality report of both demonstrations with their experiments
    (replacing the demo's own earlier report, never another file), and how to open it."""
    from demoreel.pipeline.config import ReportConfig
    from demoreel.replay.report.write import write_report as write_html
    from demoreel.schemas.outputs import REPORT, check_output

    path = check_output(out / "report.html", REPORT, replace=True, hint="choose another --out")
    done = {Path(t["path"]): t["experiments_report"] for t in summary["takes"] if "experiments_report" in t}
    reports = write_html(path, [(Path(t["path"]), None) for t in summary["takes"]], ReportConfig(), experiments=done)
    flagged = [r.name for r in reports if r.flags]
    summary["report"] = str(path)
    echo(
        f"report {path}: {len(reports)} takes, flagged: {', '.join(flagged) or 'none'}; "
        f"open it in a browser: {path.resolve().as_uri()}"
    )


STEPS: list[tuple[str, Callable[[Path, dict, Echo], None]]] = [
    ("takes", make_takes),
    ("info", summarise_takes),
    ("process", process_takes),
    ("ik", report_ik),
    ("dmp", report_dmp),
    ("experiments", run_experiments),
    ("recordings", save_recordings),
    ("report", write_report),
]


def run_demo(out: str | Path, *, echo: Echo = lambda line: None) -> dict:
    """Run every step of the demo into folder ``out``; return the summary.

    Summary keys: ``out``, ``takes`` (per take: demo, seed, path, frames, duration_s, status,
    info, ``result`` the :class:`~demoreel.pipeline.runner.ProcessResult` and ``derived`` its
    summary as ``process --json`` prints it, ``experiments`` the experiments report as
    ``experiments --json`` prints it and ``experiments_report`` the
    :class:`~demoreel.pipeline.dmp.experiments.ExperimentsReport` itself, rrd), ``report`` (the HTML report's path) and ``steps``
    (name and wall seconds of each
    step, in order).
    """
    from demoreel.schemas.outputs import made_output_folder

    out = Path(out)
    summary: dict = {"out": str(out), "takes": [], "steps": []}
    with made_output_folder(out):  # its parent must exist; a folder made here goes again on failure
        check_outputs(out)
        for name, step in STEPS:
            t0 = time.perf_counter()
            step(out, summary, echo)
            summary["steps"].append({"name": name, "seconds": round(time.perf_counter() - t0, 3)})
    return summary


def check_outputs(out: Path) -> None:
    """Every file the demo writes into ``out``, checked before any work (the output policy):
    its takes (a take there must be the demo's own, which :func:`make_takes` compares), derived
    files, recordings and report (the demo's own earlier ones are replaced, nothing else)."""
    from demoreel.schemas.outputs import DERIVED, REPORT, RRD, TAKE, check_output, file_kind

    hint = "choose another --out"
    for demo, _ in DEMO_TAKES:
        take = out / f"{demo}.mcap"
        if file_kind(take) != TAKE:  # a take there is compared with the demo's in make_takes
            check_output(take, TAKE, hint=hint)
        check_output(out / f"{demo}.derived.mcap", DERIVED, replace=True, hint=hint)
        check_output(out / f"{demo}.rrd", RRD, replace=True, hint=hint)
    check_output(out / "report.html", REPORT, replace=True, hint=hint)


@click.command("demo")
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("demo-out"),
    show_default=True,
    help="folder for everything the demo makes",
)
def demo(out: Path) -> None:
    """Make the thesis's two demonstrations (synthetic Kinect takes), process them (cleaning, IK,
    DMPs and the thesis's plans), run the thesis's experiments and save a recording of each."""
    summary = run_demo(out, echo=click.echo)
    total = sum(s["seconds"] for s in summary["steps"])
    click.echo(f"done in {total:.1f} s: {len(summary['takes'])} takes in {summary['out']}")
