"""Where a person waits: each command of issue 20's table as a whole process, wall clock,
side by side with ``python -c pass`` (the interpreter's own start-up), and the ratios.

The commands, each run ``--repeat`` times (default 3; the best and the median printed):

1. ``demoreel --help``;
2. ``demoreel plan DERIVED --goal-offset 0,0.1,0`` (one goal) on the demo's pour, a fresh copy
   of its derived file each run (plan rewrites it);
3. ``demoreel process`` of the demo's pour (13 s take, ``--preset pour``, ``--force``);
4. ``demoreel report`` of the pour: once with an empty cache (the experiments planned), then
   with the experiments cached (what a second report of the take costs);
5. ``demoreel reprocess`` of an archive of ``--takes`` takes (default 200) of ``--seconds``
   (default 60) run again with nothing changed; the archive is made and processed once,
   untimed, in ``--dir`` (kept, so a second run of the bench skips making it).

The goals are the issue's: ``--help`` ≤ 0.3 s, plan ≤ 1 s, process ≤ 2 s, report ≤ 2 s with
the experiments cached, the rerun ≤ 0.5 s. On a shared machine the figures move: the load
average is printed before and after. The commands write and reuse bytecode as on a user's
machine, whatever ``PYTHONDONTWRITEBYTECODE`` says.

    .venv/bin/python bench/bench_commands.py [--repeat 3] [--takes 200] [--seconds 60] [--dir /tmp/demoreel-bench-commands]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from demoreel.recorder.synthetic import synthesize

DEMOREEL = [sys.executable, "-m", "demoreel.cli"]
GOALS_S = {"--help": 0.3, "plan": 1.0, "process": 2.0, "report (cached)": 2.0, "reprocess rerun": 0.5}


def wall(argv: list[str], env: dict[str, str], before=None) -> float:
    """Wall seconds of one run of ``argv`` (``before()`` runs first, untimed); it must succeed."""
    if before is not None:
        before()
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True)
    took = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} -> {proc.returncode}\n{proc.stderr}")
    return took


def timed(argv: list[str], env: dict[str, str], repeat: int, before=None) -> list[float]:
    return [wall(argv, env, before) for _ in range(repeat)]


def make_archive(folder: Path, takes: int, seconds: float, env: dict[str, str]) -> Path:
    """``takes`` synthetic takes in ``folder/takes``, processed once into ``folder/out``."""
    src = folder / "takes"
    src.mkdir(parents=True, exist_ok=True)
    for i in range(takes):
        path = src / f"take{i:04d}.mcap"
        if not path.exists():
            synthesize(("pick-place", "pour")[i % 2], seed=1000 + i, duration_s=seconds).write(path)
    wall([*DEMOREEL, "reprocess", str(src), "--preset", "pick-place", "--out", str(folder / "out")], env)
    return src


def row(name: str, times: list[float], base: float) -> str:
    best, median = min(times), statistics.median(times)
    goal = GOALS_S.get(name)
    against = f"{best / goal:.2f} of the goal {goal} s" if goal else ""
    return f"{name:<22} best {best:6.2f} s  median {median:6.2f} s  {best / base:6.1f}x python -c pass  {against}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--takes", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--dir", type=Path, default=Path(tempfile.gettempdir()) / "demoreel-bench-commands")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    work = Path(tempfile.mkdtemp(prefix="bench-commands-"))
    # bytecode written and reused as on a user's machine (some set PYTHONDONTWRITEBYTECODE:
    # then every start compiles demoreel's modules again, 0.2 s of a rerun)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["DEMOREEL_CACHE"] = str(work / "cache")
    synthesize("pour", seed=2, noise="kinect").write(work / "pour.mcap")
    take, derived, copy = work / "pour.mcap", work / "pour.derived.mcap", work / "plan" / "pour.derived.mcap"
    wall([*DEMOREEL, "process", str(take), "--preset", "pour"], env)
    copy.parent.mkdir()
    archive = make_archive(args.dir, args.takes, args.seconds, env)

    base = timed([sys.executable, "-c", "pass"], env, args.repeat)
    results = {
        "--help": timed([*DEMOREEL, "--help"], env, args.repeat),
        "plan": timed(
            [*DEMOREEL, "plan", str(copy), "--name", "g", "--goal-offset", "0,0.1,0"],
            env,
            args.repeat,
            before=lambda: shutil.copyfile(derived, copy),
        ),
        "process": timed([*DEMOREEL, "process", str(take), "--preset", "pour", "--force"], env, args.repeat),
    }
    report = [*DEMOREEL, "report", str(take), "-o", str(work / "pour.html")]
    results["report (planned)"] = timed(report, env, args.repeat, before=lambda: shutil.rmtree(work / "cache", True))
    results["report (cached)"] = timed(report, env, args.repeat)
    rerun = [*DEMOREEL, "reprocess", str(archive), "--preset", "pick-place", "--out", str(args.dir / "out")]
    results["reprocess rerun"] = timed(rerun, env, args.repeat)

    b = min(base)
    print(f"{'python -c pass':<22} best {b:6.2f} s  median {statistics.median(base):6.2f} s")
    for name, times in results.items():
        print(row(name, times, b))
    print(f"reprocess: {args.takes} takes of {args.seconds:g} s; load average after: {os.getloadavg()}")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
