"""The live view: a take watched while it is recorded, its cleaning and the robot arm with it.

:class:`LiveView` is what the live recorder calls for each frame it has written (its
``on_frame`` hook, :class:`~demoreel.recorder.live.take.Received`). The call only puts the
frame on a bounded queue and returns; when the queue is full the frame is dropped for the
viewer and counted, never waited for: a viewer that is slow, closed or unreachable costs the
take nothing. One worker thread takes the frames off the queue and, for each:

1. the skeleton in the robot frame with each joint's tracking state, and the cleaning's
   verdict on the record (:func:`~demoreel.pipeline.clean.windows.record_verdicts`, the
   batch stage's rule);
2. when the frame closes a 0.5 s window, that window's statistics and the newest pose
   (:class:`~demoreel.pipeline.clean.incremental.IncrementalClean`: the batch stage's numbers
   for the statistics, a provisional pose), then the pose's IK, seeded by the last solution
   (:class:`~demoreel.pipeline.ik.incremental.IncrementalIk`), with its residuals and its
   joint speed against the velocity limits.

Everything goes to a :class:`Sink` (the Rerun recording of :mod:`demoreel.replay.rerun.live`,
with the entity paths, timelines and blueprint of ``demoreel view``). This module imports
neither rerun nor torch.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from demoreel.pipeline.clean import frames as clean_frames
from demoreel.pipeline.clean.incremental import ClosedWindows, IncrementalClean, merge_closed
from demoreel.pipeline.clean.windows import record_verdicts
from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.ik.incremental import IncrementalIk, PoseSolution
from demoreel.recorder.live import Received
from demoreel.schemas.arrays import NS, SkeletonFrames
from demoreel.schemas.layouts import KINECT_V2_CAMERA_FRAME, LAYOUTS

# Frames the queue holds for the worker: 34 s at 30 Hz, 8 s at four times that.
QUEUE_FRAMES = 1024
# The most frames the worker shows in one block: one log call per entity for all of them,
# so a worker that fell behind (a slow machine, a burst) catches up instead of lagging on.
BLOCK_FRAMES = 64
# After the sink is closed, how long a worker that was stuck in it may take to finish.
CLOSE_GRACE_S = 10.0


@dataclass(frozen=True)
class LiveFrames:
    """N consecutive frames as the view shows them (one, or a block when the worker catches up).

    Attributes
    ----------
    time_s : (N,) seconds since the take's first frame (device time)
    index : (N,) the frames' indices in the take
    points_robot_m : (N, J, 3) every joint in the robot frame, origin each frame's SpineBase
    tracking_state : (N, J) 0 NotTracked, 1 Inferred, 2 Tracked
    verdict : (N,) the cleaning's verdict on each record (``KEPT`` or why it was discarded)
    wrist_m : (N, 3) the wrist in the robot frame with the per-demonstration offsets
    recv_ns : (N,) when the recorder received each (wall clock)
    """

    time_s: np.ndarray
    index: np.ndarray
    points_robot_m: np.ndarray
    tracking_state: np.ndarray
    verdict: np.ndarray
    wrist_m: np.ndarray
    recv_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.time_s)


@dataclass(frozen=True)
class LiveWindows:
    """Windows that closed, with the provisional pose and its IK.

    Attributes
    ----------
    closed : the windows' statistics and provisional poses
    solutions : the IK of each pose in ``closed.pose``, in order
    t0_ns : the take's first stamp (the times' origin)
    """

    closed: ClosedWindows
    solutions: tuple[PoseSolution, ...]
    t0_ns: int


class Sink(Protocol):
    """Where the view goes (the Rerun recording of :mod:`demoreel.replay.rerun.live`)."""

    def start(self, joint_names: tuple[str, ...]) -> None: ...

    def frames(self, frames: LiveFrames) -> None: ...

    def windows(self, windows: LiveWindows) -> None: ...

    def status(self, stats: LiveViewStats) -> None: ...

    def close(self, timeout_s: float) -> None: ...


@dataclass
class LiveViewStats:
    """What the view showed and what it could not.

    Attributes
    ----------
    frames_shown : frames the worker logged
    frames_dropped : frames not shown: the queue was full (a slow viewer or worker), or the
        view had stopped
    windows : windows closed and shown
    poses : poses solved
    ik_failed : poses the IK did not solve
    too_fast : solved steps faster than a joint's velocity limit
    errors : the worker's failures (it stops showing, the recording goes on)
    worker_s : seconds the worker spent on frames
    """

    frames_shown: int = 0
    frames_dropped: int = 0
    windows: int = 0
    poses: int = 0
    ik_failed: int = 0
    too_fast: int = 0
    errors: list[str] = field(default_factory=list)
    worker_s: float = 0.0

    def summary(self) -> str:
        text = f"view: {self.frames_shown} frames shown, {self.windows} windows, "
        text += f"{self.poses - self.ik_failed} of {self.poses} poses solved by IK"
        if self.too_fast:
            text += f" ({self.too_fast} {'step' if self.too_fast == 1 else 'steps'} too fast for the arm)"
        if self.frames_dropped:
            text += f"; {self.frames_dropped} frames not shown (the viewer fell behind)"
        if self.errors:
            text += f"; the view stopped: {self.errors[0]}"
        return text


_STOP = object()  # queued by close(): the worker's last item


class LiveView:
    """Shows a take as it is recorded; pass :meth:`on_frame` as the recorder's ``on_frame``.

    Parameters
    ----------
    sink : where it goes
    config : the stages' config (``[clean]`` for the cleaning, ``[ik]`` for the arm)
    queue_frames : frames the queue holds before it drops
    """

    def __init__(self, sink: Sink, config: PipelineConfig, *, queue_frames: int = QUEUE_FRAMES) -> None:
        self.sink, self.config = sink, config
        self.stats = LiveViewStats()
        self._queue: queue.Queue = queue.Queue(maxsize=queue_frames)
        self._ik = IncrementalIk(config.ik) if config.ik.enabled else None
        self._clean: IncrementalClean | None = None
        self._names: tuple[str, ...] = ()
        self._t0_ns: int | None = None
        self._failed = False
        if self._ik is not None:
            self._ik.warm_up()  # torch and the solver before the first frame, not during the take
        self._worker = threading.Thread(target=self._run, name="demoreel-live-view", daemon=True)
        self._worker.start()

    def on_frame(self, received: Received) -> None:
        """The recorder's hook: queue the frame, or drop and count it when the queue is full."""
        if self._failed:
            return
        try:
            self._queue.put_nowait(received)
        except queue.Full:
            self.stats.frames_dropped += 1

    def close(self, timeout_s: float = 10.0) -> LiveViewStats:
        """Show what is queued and the last window, then close the sink: its data sent within
        about ``timeout_s`` or dropped (the take is already safe).

        A worker still busy then — a viewer that stopped taking data makes Rerun's log calls
        wait once its buffer is full — skips what is left, and the sink is closed from this
        thread, which lets such a call return (Rerun drops what it could not send). Nothing of
        the view runs when this returns, so the process can exit cleanly.
        """
        deadline = time.monotonic() + timeout_s
        try:
            self._queue.put(_STOP, timeout=max(deadline - time.monotonic(), 0.0))
            queued = True
        except queue.Full:
            queued = False
        self._worker.join(max(deadline - time.monotonic(), 0.0))
        stuck = self._worker.is_alive()
        if stuck:
            self._failed = True  # it skips the rest
            self.stats.errors.append(f"the viewer did not take the last data within {timeout_s:g} s")
        try:
            self.sink.close(max(deadline - time.monotonic(), 0.0))
        except Exception as err:  # a viewer gone at the end is no failure of the take
            if not stuck:
                self.stats.errors.append(f"the viewer did not take the last data within {timeout_s:g} s ({err})")
        if stuck:
            if not queued:  # room comes as the failed worker drains
                with contextlib.suppress(queue.Full):
                    self._queue.put(_STOP, timeout=CLOSE_GRACE_S)
            self._worker.join(CLOSE_GRACE_S)
        return self.stats

    # -- the worker ------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            block = [self._queue.get()]
            while block[-1] is not _STOP and len(block) < BLOCK_FRAMES:
                try:
                    block.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            stop = block[-1] is _STOP
            frames = block[:-1] if stop else block
            if self._failed:
                self.stats.frames_dropped += len(frames)  # not shown either
                if stop:
                    return
                continue  # drain: the recorder's puts never block
            start = time.perf_counter()
            try:
                if frames:
                    self._show(frames)
                if stop:
                    self._finish()
            except Exception as err:  # the view is lost; the recording is not
                self._failed = True
                self.stats.errors.append(f"{err.__class__.__name__}: {err}")
            finally:
                self.stats.worker_s += time.perf_counter() - start
            if stop:
                return

    def _show(self, block: list[Received]) -> None:
        first = block[0].frame
        if self._clean is None:
            self._names = LAYOUTS[first.layout]
            self._t0_ns = first.stamp_ns
            self._clean = IncrementalClean(
                self._names, self.config.clean, layout=first.layout, frame_id=KINECT_V2_CAMERA_FRAME
            )
            self.sink.start(self._names)
        assert self._t0_ns is not None
        sk = SkeletonFrames(
            stamp_ns=np.array([r.frame.stamp_ns for r in block], np.int64),
            body_id=np.zeros(len(block), np.uint64),
            positions=np.stack([r.frame.positions for r in block]),
            tracking_state=np.stack([r.frame.states for r in block]),
            layout=first.layout,
            frame_id=KINECT_V2_CAMERA_FRAME,
        )
        arm, _ = clean_frames.arm_in_robot_frame(sk, self._names, "frame")
        verdict, _ = record_verdicts(arm, self.config.clean)  # the batch stage's rule
        sb = self._names.index("SpineBase")
        self.sink.frames(
            LiveFrames(
                time_s=(sk.stamp_ns - self._t0_ns) / NS,
                index=np.array([r.index for r in block], np.int64),
                points_robot_m=clean_frames.camera_to_robot(sk.positions, sk.positions[:, sb : sb + 1]),
                tracking_state=sk.tracking_state,
                verdict=verdict,
                wrist_m=arm.points_robot_m[:, 0] + np.asarray(self.config.clean.offsets),
                recv_ns=np.array([r.recv_ns for r in block], np.int64),
            )
        )
        self.stats.frames_shown += len(block)
        closed = [self._clean.add(r.frame.stamp_ns, r.frame.positions, r.frame.states) for r in block]
        done = [c for c in closed if c is not None]
        if done:  # the windows a block closed go out together: one log call per entity
            self._windows(merge_closed(done))

    def _windows(self, closed: ClosedWindows) -> None:
        solutions = []
        if self._ik is not None:
            pose = closed.pose
            for k in range(len(pose)):
                s = self._ik.solve(pose.position[k], pose.quat_xyzw[k], int(pose.stamp_ns[k]))
                solutions.append(s)
                self.stats.poses += 1
                self.stats.ik_failed += not s.success
                self.stats.too_fast += s.max_speed_ratio > 1.0
        assert self._t0_ns is not None
        self.sink.windows(LiveWindows(closed, tuple(solutions), self._t0_ns))
        self.stats.windows += len(closed.windows)
        self.sink.status(self.stats)

    def _finish(self) -> None:
        if self._clean is not None:
            closed = self._clean.finish()
            if closed is not None:
                self._windows(closed)
        self.sink.status(self.stats)
