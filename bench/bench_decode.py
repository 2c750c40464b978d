"""Decode speed of a 1-hour take (108,000 Kinect v2 frames plus ground truth), side by side.

(a) raw iteration: mcap ``make_reader(...).iter_messages(log_time_order=False)``, touching
    ``message.data`` of every message, decoding nothing;
(b) ``demoreel.schemas.take.read_take``: everything to numpy arrays (bulk CDR decode);
(c) for reference, rosbags' ``deserialize_cdr`` per ``/skeleton`` message.

Goal: (b) / (a) <= 1.5. Run: ``.venv/bin/python bench/bench_decode.py [--minutes 60] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

from demoreel.recorder.synthetic import write_synthetic
from demoreel.schemas import registry
from demoreel.schemas.take import SKELETON_TOPIC, read_take

GOAL = 1.5


def raw_iteration(path: Path) -> int:
    total = 0
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(log_time_order=False):
            total += len(message.data)
    return total


def rosbags_per_message(path: Path) -> int:
    store = registry.typestore()
    n = 0
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[SKELETON_TOPIC], log_time_order=False):
            store.deserialize_cdr(message.data, registry.SKELETON)
            n += 1
    return n


def best_of(fn, path: Path, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(path)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "hour.mcap"
        t0 = time.perf_counter()
        # noise "none" keeps every frame: 108,001 of them in an hour (kinect drops ~3 %)
        write_synthetic(path, "pour", seed=0, noise="none", duration_s=args.minutes * 60)
        made = time.perf_counter() - t0
        take = read_take(path)
        n = len(take.skeleton)
        print(
            f"take: {args.minutes:g} min, {n} frames + {len(take.ground_truth)} poses, "
            f"{path.stat().st_size / 2**20:.1f} MiB (synthesized and written in {made:.2f} s)"
        )
        raw = best_of(raw_iteration, path, args.repeat)
        bulk = best_of(read_take, path, args.repeat)
        print(f"(a) raw iteration, no decode      {raw:7.3f} s")
        print(f"(b) read_take, bulk numpy decode  {bulk:7.3f} s   ratio b/a = {bulk / raw:.2f} (goal <= {GOAL})")
        ref = best_of(rosbags_per_message, path, 1)
        print(
            f"(c) rosbags deserialize_cdr/msg   {ref:7.3f} s   ratio c/a = {ref / raw:.2f}, c/b = {ref / bulk:.2f}"
            f"  ({1e6 * ref / n:.1f} us/frame, /skeleton only)"
        )
        print("goal met" if bulk / raw <= GOAL else "goal NOT met")


if __name__ == "__main__":
    main()
