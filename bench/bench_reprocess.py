"""Archive reprocessing: takes per second on 1 and 2 local workers, on a Dask LocalCluster of 2
workers, and a rerun with nothing changed.

The archive: ``--takes`` synthetic takes (default 200) of ``--seconds`` each (default 60),
pick-and-place and pour alternating, Kinect noise, written once into ``--dir`` (kept, so a
second run of the bench skips making them). Every run below processes all of them through
every stage (the ``pick-place`` preset: cleaning and Baxter IK) into its own output folder,
wall-clock seconds from the call to the summary written, worker start-up included:

1. the local pool with 1 worker, then with 2 (goal: at least 1.7x the takes per second of 1
   worker on 2 cores);
2. a Dask ``LocalCluster`` of 2 worker processes, 1 thread each, on loopback, started before
   the clock (as a user's cluster is running already), its workers fresh (goal: within 15% of
   the local pool of 2);
3. ``demoreel reprocess`` run again as a command over the output of step 1's 2-worker run,
   nothing changed: the whole command, interpreter start included (goal: at most 2 s); its
   archive report is current, so it is left alone.

Each processing run also writes the archive report after the summary (in the parent process
alone); its seconds are printed apart and left out of the takes per second.

Outputs of the three processing runs are compared message for message on a sample of takes.
The machine's load average is printed before and after: on a shared machine the ratios move.

    .venv/bin/python bench/bench_reprocess.py [--takes 200] [--seconds 60] [--dir /tmp/demoreel-bench-archive]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from demoreel.pipeline.archive import reprocess
from demoreel.pipeline.config import load_config
from demoreel.recorder.synthetic import synthesize
from demoreel.replay.report import archive_report
from demoreel.schemas.reader import read_mcap

PRESET = "pick-place"
GOAL_SCALING = 1.7
GOAL_DASK = 0.15
GOAL_RERUN_S = 2.0


def make_archive(folder: Path, takes: int, seconds: float) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(takes):
        path = folder / f"session{i // 50:02d}" / f"take{i:04d}.mcap"
        if not path.exists():
            path.parent.mkdir(exist_ok=True)
            synthesize(("pick-place", "pour")[i % 2], seed=1000 + i, duration_s=seconds).write(path)
        paths.append(path)
    return paths


def timed(label: str, takes: int, **kw) -> tuple[float, float]:
    """Takes per second up to the summary written (the archive report, written after it in the
    parent alone, is timed apart), and the report's seconds."""
    t0 = time.perf_counter()
    run = reprocess(**kw)
    wall = time.perf_counter() - t0
    report = archive_report(run, kw["config"].report)
    assert run.ok and run.counts()["processed"] == takes, run.counts()
    assert not report.up_to_date
    batches = {r.timing.batch: r.timing for r in run.rows}
    busy = sum(b.batch_wall_s for b in batches.values()) / run.workers
    cpu = sum(b.batch_cpu_s for b in batches.values()) / run.workers
    # a worker's wall time beyond its CPU time is time it waited for a core (other load)
    print(
        f"{label:30s} {wall:6.1f} s  {takes / wall:6.2f} takes/s  ({run.workers} workers, {len(batches)} batches;"
        f" per worker {busy:.1f} s busy, {cpu:.1f} s CPU); then the archive report "
        f"{report.wall_s:.1f} s ({report.path.stat().st_size / 1e6:.1f} MB)",
        flush=True,
    )
    return takes / wall, report.wall_s


def same_messages(a: Path, b: Path) -> bool:
    ma, mb = (read_mcap(p) for p in (a, b))
    return {t: c.payloads for t, c in ma.channels.items()} == {t: c.payloads for t, c in mb.channels.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--dir", type=Path, default=Path(tempfile.gettempdir()) / "demoreel-bench-archive")
    args = ap.parse_args()

    from distributed import LocalCluster

    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    t0 = time.perf_counter()
    takes = make_archive(args.dir / "takes", args.takes, args.seconds)
    print(
        f"archive: {len(takes)} takes of {args.seconds:.0f} s in {args.dir / 'takes'} ({time.perf_counter() - t0:.1f} s)"
    )
    outs = {k: args.dir / f"out-{k}" for k in ("local1", "local2", "dask2")}
    for out in outs.values():
        shutil.rmtree(out, ignore_errors=True)
    config = load_config(preset=PRESET)
    common = dict(inputs=[args.dir / "takes"], config=config)
    rate1, report_s = timed("local pool, 1 worker", len(takes), out_dir=outs["local1"], workers=1, **common)
    rate2, _ = timed("local pool, 2 workers", len(takes), out_dir=outs["local2"], workers=2, **common)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        rate_dask, _ = timed(
            "Dask LocalCluster, 2 workers",
            len(takes),
            out_dir=outs["dask2"],
            scheduler=cluster.scheduler_address,
            **common,
        )
    t0 = time.perf_counter()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "demoreel.cli",
            "reprocess",
            str(args.dir / "takes"),
            "--preset",
            PRESET,
            "--out",
            str(outs["local2"]),
        ],
        capture_output=True,
        text=True,
    )
    rerun = time.perf_counter() - t0
    assert proc.returncode == 0 and " 0 processed" in proc.stdout, proc.stdout + proc.stderr
    assert "is up to date (made from these files)" in proc.stdout, proc.stdout  # the report was left alone
    print(f"{'rerun, nothing changed (command)':34s} {rerun:7.2f} s")

    sample = [takes[0], takes[len(takes) // 2], takes[-1]]
    for t in sample:
        rel = t.relative_to(args.dir / "takes").with_name(t.name.replace(".mcap", ".derived.mcap"))
        assert same_messages(outs["local1"] / rel, outs["local2"] / rel) and same_messages(
            outs["local1"] / rel, outs["dask2"] / rel
        ), rel
    print(f"outputs equal message for message on {len(sample)} sampled takes")

    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"2 workers / 1 worker: {rate2 / rate1:.2f}x (goal >= {GOAL_SCALING}x)")
    print(
        f"Dask / local pool, 2 workers: {rate_dask / rate2:.2f} (goal within {GOAL_DASK:.0%}: >= {1 - GOAL_DASK:.2f})"
    )
    print(f"rerun: {rerun:.2f} s (goal <= {GOAL_RERUN_S} s), {rerun / GOAL_RERUN_S:.2f} of the goal")
    print(
        f"the archive report of {len(takes)} takes, written after every run that changed something: {report_s:.1f} s "
        f"({report_s / GOAL_RERUN_S:.1f}x the rerun goal, so a rerun that changed nothing leaves it alone)"
    )


if __name__ == "__main__":
    main()
