"""Latency of the live view: from a datagram's receipt to its data in a viewer's store.

    .venv/bin/python bench/bench_live.py [--demo pour] [--speeds 1,4] [--poll-s 0.01] [--device-s 40]

A real headless Rerun viewer (``rerun --headless``, rendering on the CPU through Mesa's
lavapipe) is spawned; ``demoreel record``'s loop (``record_udp``) runs in this process with the
live view streaming to that viewer, and a sender thread plays a synthetic take over UDP at 30 Hz
of device time times each speed. The recorder's hook notes each datagram's receipt
(wall clock); the bench asks the viewer for its store's time ranges every ``--poll-s``
seconds (``ViewerClient.get_state``) and notes when the ``frame`` timeline (the skeleton's)
reaches each frame and the ``window`` timeline (the window's statistics, pose and IK arm,
logged together and last the window's statistics) reaches each window.

Figures, per speed:

- skeleton: receipt of frame f -> frame f in the store (goal: at most 0.2 s);
- window, from its closing datagram (the first of the next window, which closes it) -> its pose
  and arm in the store (goal: at most 0.2 s);
- window, from its first datagram -> its pose and arm in the store (goal: at most one window,
  0.5 s of device time divided by the speed, plus 0.2 s).

Each figure is a median and a 95th percentile over the take; the ratio to its goal is printed
beside it (below 1 meets it). The poll interval is part of every figure (it is printed): a
datagram's data is seen at the first poll after it lands.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from pathlib import Path

import numpy as np

GOAL_S = 0.2


def run(demo: str, speed: float, poll_s: float, viewer, device_s: float) -> dict:
    from demoreel.pipeline.config import load_config
    from demoreel.recorder import live
    from demoreel.recorder.synthetic import synthesize
    from demoreel.replay.live import LiveView
    from demoreel.replay.rerun.live import LiveRecording, Viewer, ViewerTarget

    frames = synthesize(demo, seed=1, duration_s=device_s).frames
    cfg = load_config(preset=demo)
    recording_id = f"bench-live-{demo}-{speed:g}-{os.getpid()}"
    sink = LiveRecording(
        Viewer(ViewerTarget("connect", url=viewer.url)), f"bench {speed:g}x", recording_id=recording_id
    )
    view = LiveView(sink, cfg)
    recv = np.zeros(len(frames), np.int64)

    def hook(r) -> None:
        recv[r.index] = r.recv_ns
        view.on_frame(r)

    stop = threading.Event()
    bound: list = []
    out = Path(f"/tmp/bench-live-{os.getpid()}-{speed:g}.mcap")
    rec_thread = threading.Thread(
        target=live.record_udp,
        args=("127.0.0.1", 0, out),
        kwargs=dict(should_stop=stop.is_set, on_listening=bound.append, on_frame=hook),
        daemon=True,
    )
    rec_thread.start()
    while not bound:
        time.sleep(0.01)
    sender = threading.Thread(
        target=live.send_frames, args=(frames, "127.0.0.1", bound[0][1]), kwargs=dict(speed=speed)
    )
    polls: list[tuple[int, int, int]] = []  # (wall ns, frame end, window end)
    poll_cost: list[float] = []
    sender.start()
    n_windows = None
    give_up = None
    while True:
        t = time.perf_counter()
        state = viewer.get_state()
        poll_cost.append(time.perf_counter() - t)
        now = time.time_ns()
        ends = {"frame": -1, "window": -1}
        for rec in state.recordings:
            if recording_id in rec.store_id:
                for tl in rec.timelines:
                    if tl.name in ends and tl.end is not None:
                        ends[tl.name] = tl.end
        polls.append((now, ends["frame"], ends["window"]))
        if not sender.is_alive() and n_windows is None:
            stop.set()
            rec_thread.join()
            view.close(10)
            n_windows = int((frames.stamp_ns[-1] - frames.stamp_ns[0]) // 500_000_000) + 1
            give_up = time.monotonic() + 30
        if n_windows is not None and ends["window"] >= n_windows - 1 and ends["frame"] >= len(frames) - 1:
            break
        if give_up is not None and time.monotonic() > give_up:
            raise SystemExit(f"the viewer's store did not reach the last frame and window: {ends}")
        time.sleep(poll_s)
    out.unlink(missing_ok=True)
    p = np.array(polls)
    seen_frame = p[np.searchsorted(np.maximum.accumulate(p[:, 1]), np.arange(len(frames))).clip(max=len(p) - 1), 0]
    skeleton = (seen_frame - recv) / 1e9
    k = (frames.stamp_ns - frames.stamp_ns[0]) // 500_000_000
    first_of = np.array([np.flatnonzero(k == w)[0] for w in range(int(k[-1]) + 1)])
    windows = np.arange(int(k[-1]))  # the last window closes at the end, not by a datagram
    seen_window = p[np.searchsorted(np.maximum.accumulate(p[:, 2]), windows, side="left").clip(max=len(p) - 1), 0]
    closing = recv[first_of[windows + 1]]
    return {
        "skeleton": skeleton,
        "from_close": (seen_window - closing) / 1e9,
        "from_first": (seen_window - recv[first_of[windows]]) / 1e9,
        "window_wall_s": 0.5 / speed,
        "poll_s": float(np.median(np.diff(p[:, 0]))) / 1e9,
        "poll_cost_s": float(np.median(poll_cost)),
        "dropped": view.stats.frames_dropped,
        "frames": len(frames),
        "windows": len(windows),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--demo", default="pour", choices=["pour", "pick-place"])
    ap.add_argument("--speeds", default="1,4", help="sending speeds (1 = 30 Hz)")
    ap.add_argument("--poll-s", type=float, default=0.01)
    ap.add_argument("--device-s", type=float, default=40.0, help="the take's length in device time")
    ap.add_argument("--port", type=int, default=9977, help="the headless viewer's gRPC port")
    args = ap.parse_args()
    import sys

    import psutil
    from rerun.experimental import ViewerClient

    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    rerun_bin = str(Path(sys.executable).parent / "rerun")
    viewer = ViewerClient.spawn(headless=True, port=args.port, executable_path=rerun_bin, hide_welcome_screen=True)
    me = psutil.Process()
    try:
        for speed in (float(s) for s in args.speeds.split(",")):
            procs = [me] + list(me.children(recursive=True))
            before = [sum(p.cpu_times()[:2]) for p in procs]
            wall = time.perf_counter()
            r = run(args.demo, speed, args.poll_s, viewer, args.device_s)
            wall = time.perf_counter() - wall
            cpu = [sum(p.cpu_times()[:2]) - b for p, b in zip(procs, before, strict=True)]
            print(
                f"\nCPU per wall second: this process (recorder, view, bench) {cpu[0] / wall:.2f}, "
                f"the headless viewer {sum(cpu[1:]) / wall:.2f}; load average {os.getloadavg()[0]:.2f}"
            )
            goal_first = r["window_wall_s"] + GOAL_S
            print(
                f"\n{args.demo} at {30 * speed:g} Hz ({speed:g}x): {r['frames']} frames, {r['windows']} windows, "
                f"{r['dropped']} frames dropped; poll every {r['poll_s'] * 1e3:.0f} ms "
                f"(a poll costs {r['poll_cost_s'] * 1e3:.0f} ms)"
            )
            for name, values, goal in (
                ("skeleton, receipt -> store", r["skeleton"], GOAL_S),
                ("pose + arm, closing datagram -> store", r["from_close"], GOAL_S),
                ("pose + arm, window's first datagram -> store", r["from_first"], goal_first),
            ):
                med, p95 = np.median(values), np.percentile(values, 95)
                print(
                    f"  {name:46s} median {med * 1e3:6.0f} ms  p95 {p95 * 1e3:6.0f} ms  "
                    f"goal {goal * 1e3:4.0f} ms  ratio p95/goal {p95 / goal:.2f}"
                )
    finally:
        viewer.quit()


if __name__ == "__main__":
    main()
