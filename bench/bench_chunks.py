"""What small chunks cost a batch-written take: bytes and read time of 64 KiB chunks
(``TAKE_CHUNK_SIZE``) against the writer's default 1 MiB, for a synthetic take.

Small chunks bound what one bad byte costs (``demoreel recover`` drops the chunk it is in, or
keeps what of it still parses): about 5 s of a Kinect take instead of 30 s or the whole take.
Goal: at most 5 % more bytes and 25 % more read time. Run:
``.venv/bin/python bench/bench_chunks.py [--minutes 10] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from demoreel.recorder.synthetic import synthesize
from demoreel.schemas import take as take_module
from demoreel.schemas.take import read_take
from demoreel.schemas.writer import CHUNK_SIZE

GOAL_BYTES, GOAL_READ = 1.05, 1.25


def best_read(path: Path, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        read_take(path)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    st = synthesize("pour", seed=0, duration_s=60 * args.minutes)
    small_size = take_module.TAKE_CHUNK_SIZE
    with tempfile.TemporaryDirectory() as tmp:
        sizes, reads = {}, {}
        for name, chunk in (("1 MiB", CHUNK_SIZE), ("64 KiB", small_size)):
            take_module.TAKE_CHUNK_SIZE = chunk  # write_take reads it at each call
            path = st.write(Path(tmp) / f"{chunk}.mcap")
            sizes[name], reads[name] = path.stat().st_size, best_read(path, args.repeat)
        take_module.TAKE_CHUNK_SIZE = small_size
    ratio_bytes, ratio_read = sizes["64 KiB"] / sizes["1 MiB"], reads["64 KiB"] / reads["1 MiB"]
    print(f"{args.minutes:g} min take; best of {args.repeat} reads")
    for name in sizes:
        print(f"  {name:>6} chunks: {sizes[name] / 1e6:7.2f} MB, read_take {reads[name] * 1e3:7.1f} ms")
    print(f"  bytes x{ratio_bytes:.3f} (goal <= {GOAL_BYTES}), read x{ratio_read:.3f} (goal <= {GOAL_READ})")


if __name__ == "__main__":
    main()
