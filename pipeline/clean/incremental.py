"""The cleaning as frames arrive: each window's statistics the moment it closes, and a
provisional pose of the newest window, from the batch stage's own functions.

A window ``[t0 + k w, t0 + (k + 1) w)`` closes when the first frame of a later window arrives
(or the take ends, :meth:`IncrementalClean.finish`). Each time one closes,
:func:`~demoreel.pipeline.clean.stage.clean_take` runs on the frames of the last
:func:`context_windows` windows, with window 0 of that stretch placed where the whole take's
window falls (``t0_ns``), so:

- **final at once**: a closed window's records, verdicts, medians, ranges, stds, orientation
  spread and whether it has a pose depend on its own records only: they are the numbers the
  batch stage gives for the finished take, bit for bit (``origin = "frame"``; with
  ``"median"`` the origin is the median SpineBase of the stretch, not of the take);
- **provisional**: the orientation-outlier flag and the pose. The outlier check, the filter on
  SO(3) (whose weights also see the take's median spread) and the Gaussian filter on the
  wrist look at windows on both sides; the newest window has none after it, so its pose is
  the filters run with the future padded as the batch stage pads a take's end. It lags the
  final pose while the hand moves, and settles as later windows arrive; the final poses are
  the batch stage's, run on the finished take.

Memory is bounded by the context, not by the take's length.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.clean.frames import TakeError
from demoreel.pipeline.clean.orientation import OUTLIER_PASSES, OUTLIER_RADIUS_WINDOWS
from demoreel.pipeline.clean.stage import clean_take
from demoreel.pipeline.clean.windows import window_ns_of
from demoreel.pipeline.config import CleanConfig
from demoreel.pipeline.contents import WindowStats
from demoreel.schemas.arrays import PoseSeries, SkeletonFrames


def context_windows(config: CleanConfig) -> int:
    """Windows of frames each provisional result is computed from: twice the filters' reach
    into the past (4 sigma of the wider Gaussian, plus the outlier check's neighbourhoods over
    its passes) and the window itself."""
    reach = math.ceil(4 * max(config.orientation_sigma, config.gaussian_sigma))
    return 2 * (reach + OUTLIER_RADIUS_WINDOWS * OUTLIER_PASSES) + 1


@dataclass(frozen=True)
class ClosedWindows:
    """Windows that closed, in index order, with the newest one's provisional pose.

    Attributes
    ----------
    windows : their statistics, the batch stage's numbers (``orientation_outlier`` provisional)
    pose : the provisional pose of each of them that has one (frame ``base``), or empty
    """

    windows: WindowStats
    pose: PoseSeries


def merge_closed(parts: list[ClosedWindows]) -> ClosedWindows:
    """Closed windows of several calls, in order, as one (a block of frames may close several)."""
    if len(parts) == 1:
        return parts[0]
    ws = WindowStats(
        **{name: np.concatenate([getattr(p.windows, name) for p in parts]) for name in WindowStats.__dataclass_fields__}
    )
    pose = PoseSeries(
        np.concatenate([p.pose.stamp_ns for p in parts]),
        np.concatenate([p.pose.position for p in parts]),
        np.concatenate([p.pose.quat_xyzw for p in parts]),
        parts[0].pose.frame_id,
    )
    return ClosedWindows(ws, pose)


def _rows(ws: WindowStats, keep: np.ndarray, shift: int) -> WindowStats:
    """Rows ``keep`` of ``ws``, window indices shifted by ``shift``."""
    fields = {name: getattr(ws, name)[keep] for name in WindowStats.__dataclass_fields__}
    fields["index"] = fields["index"] + shift
    return WindowStats(**fields)


class IncrementalClean:
    """Stages 1-6 fed one frame at a time.

    Parameters
    ----------
    joint_names : the layout's joint names
    config : the ``[clean]`` section
    """

    def __init__(self, joint_names: tuple[str, ...], config: CleanConfig, *, layout: str, frame_id: str) -> None:
        self.joint_names, self.config = joint_names, config
        self.layout, self.frame_id = layout, frame_id
        self.window_ns = window_ns_of(config.window_s)
        self.context = context_windows(config)
        self.t0_ns: int | None = None
        self.open_window = -1  # the window the newest frame fell in
        # (window, stamp, positions, states) of the context's frames, oldest first
        self._frames: deque[tuple[int, int, np.ndarray, np.ndarray]] = deque()

    def add(self, stamp_ns: int, positions_m: np.ndarray, states: np.ndarray) -> ClosedWindows | None:
        """Take one frame (device time ``stamp_ns``, positions (J, 3) metres in the camera
        frame, states (J,)); the windows it closes, or None. Stamps must increase (the live
        recorder drops a frame whose device time does not)."""
        if self.t0_ns is None:
            self.t0_ns = int(stamp_ns)
        k = (int(stamp_ns) - self.t0_ns) // self.window_ns
        self._frames.append((k, int(stamp_ns), positions_m, states))
        closed = None
        if k > self.open_window >= 0:
            closed = self._close(self.open_window, k - 1)
        self.open_window = k
        oldest = k - self.context + 1
        while self._frames and self._frames[0][0] < oldest:
            self._frames.popleft()
        return closed

    def finish(self) -> ClosedWindows | None:
        """Close the open window: the take has ended."""
        if self.open_window < 0:
            return None
        closed = self._close(self.open_window, self.open_window)
        self.open_window = -1
        return closed

    def _close(self, first: int, last: int) -> ClosedWindows | None:
        """Windows ``first .. last`` have closed: the stage on the context that ends with them."""
        assert self.t0_ns is not None
        frames = list(self._frames)
        j = frames[0][0]
        sk = SkeletonFrames(
            stamp_ns=np.array([f[1] for f in frames], np.int64),
            body_id=np.zeros(len(frames), np.uint64),
            positions=np.stack([f[2] for f in frames]).astype(np.float32),
            tracking_state=np.stack([f[3] for f in frames]).astype(np.uint8),
            layout=self.layout,
            frame_id=self.frame_id,
        )
        try:
            out, _ = clean_take(sk, self.joint_names, self.config, t0_ns=self.t0_ns + j * self.window_ns)
        except TakeError:  # e.g. no finite SpineBase for a median origin yet: nothing to show
            return None
        ws = out.windows
        take_index = ws.index + j
        keep = (take_index >= first) & (take_index <= last)
        windows = _rows(ws, keep, j)
        # the poses belong to the windows with one, in order
        with_pose = np.flatnonzero(ws.has_pose)
        mine = keep[with_pose]
        pose = PoseSeries(out.pose.stamp_ns[mine], out.pose.position[mine], out.pose.quat_xyzw[mine], out.pose.frame_id)
        return ClosedWindows(windows, pose)
