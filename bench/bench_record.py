"""How much faster than real time the live recorder takes in frames, and what a flush costs.

A synthetic take's datagrams (wire format of ``demoreel record``) are fed to ``LiveTake`` in
process: JSON parse, checks, CDR encode, MCAP write with the timed flush — everything
``record`` does per datagram except the socket. Beside it, the same frames written as one
batch by ``write_take`` (what an importer does). The ratio to 30 Hz is the recorder's headroom.

    .venv/bin/python bench/bench_record.py [--minutes 5]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from demoreel.recorder import live
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.layouts import KINECT_V2_JOINTS
from demoreel.schemas.take import TakeMeta, write_take
from demoreel.schemas.writer import McapWriter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0)
    args = ap.parse_args()
    frames = synthesize("pour", seed=1, duration_s=60 * args.minutes).frames
    grams = live.frame_datagrams(frames)
    n = len(grams)
    with tempfile.TemporaryDirectory() as tmp:
        take = live.LiveTake(Path(tmp) / "live.mcap")
        t0 = time.perf_counter()
        for i, g in enumerate(grams):
            take.receive(g, 1_000 + i)
        take.close()
        t_live = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_take(Path(tmp) / "batch.mcap", frames, KINECT_V2_JOINTS, TakeMeta())
        t_batch = time.perf_counter() - t0
        w = McapWriter(Path(tmp) / "flush.mcap")
        t0 = time.perf_counter()
        for _ in range(50):
            w.flush()
        t_flush = (time.perf_counter() - t0) / 50
        w.abort()
    rate = n / t_live
    print(f"{n} frames ({args.minutes:g} min at 30 Hz), datagrams of {len(grams[0])} bytes")
    print(f"{'':28} {'seconds':>8} {'frames/s':>10} {'x real time':>12}")
    print(f"{'live: parse+encode+write':28} {t_live:8.2f} {rate:10.0f} {rate / 30:12.0f}")
    print(f"{'batch write_take':28} {t_batch:8.2f} {n / t_batch:10.0f} {n / t_batch / 30:12.0f}")
    print(
        f"live / batch time ratio {t_live / t_batch:.1f}x; flush+fsync of an empty chunk "
        f"{t_flush * 1e3:.2f} ms (twice a second while recording)"
    )


if __name__ == "__main__":
    main()
