"""A take's batch cost: CPU seconds per 60 s take with every stage on, in one batch.

``--takes`` synthetic takes (default 20) of ``--seconds`` (default 60), pick-and-place and pour
alternating, Kinect noise, each processed with its demonstration's preset (cleaning, IK, the
DMP stage and its 3-5 plans, each with its IK), the takes of one preset in one batch as
``reprocess`` runs them, the derived files written. CPU seconds of this process (one thread,
as the archive workers run), reading and writing included, divided by the takes; the goal is
0.25 s a take. ``--profile`` prints the 25 functions with the most cumulative time.

    .venv/bin/python bench/bench_take_cpu.py [--takes 20] [--seconds 60] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import tempfile
import time
from pathlib import Path

from demoreel.schemas.threads import one_thread_environ

one_thread_environ()  # before numpy loads its BLAS, as the archive workers start

from demoreel.pipeline.config import load_config  # noqa: E402
from demoreel.pipeline.runner import process_takes  # noqa: E402
from demoreel.recorder.synthetic import synthesize  # noqa: E402

GOAL_S = 0.25
DEMOS = ("pick-place", "pour")


def make_takes(folder: Path, takes: int, seconds: float) -> dict[str, list[Path]]:
    by_demo: dict[str, list[Path]] = {d: [] for d in DEMOS}
    for i in range(takes):
        demo = DEMOS[i % 2]
        path = folder / f"take{i:03d}.mcap"
        synthesize(demo, seed=1000 + i, duration_s=seconds).write(path)
        by_demo[demo].append(path)
    return by_demo


def run(by_demo: dict[str, list[Path]], out: Path) -> None:
    out.mkdir()
    for demo, paths in by_demo.items():
        process_takes(paths, load_config(preset=demo), out_dir=out / demo, force=True, batch=len(paths))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        by_demo = make_takes(Path(tmp), args.takes, args.seconds)
        print(f"load average before: {os.getloadavg()}")
        profile = cProfile.Profile() if args.profile else None
        t0 = time.process_time()
        if profile:
            profile.enable()
        run(by_demo, Path(tmp) / "out")
        if profile:
            profile.disable()
        cpu = time.process_time() - t0
        per = cpu / args.takes
        print(
            f"{args.takes} takes of {args.seconds:g} s: {cpu:.2f} s CPU, {per:.3f} s a take ({per / GOAL_S:.2f} of the goal {GOAL_S} s)"
        )
        print(f"load average after: {os.getloadavg()}")
        if profile:
            pstats.Stats(profile).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
