"""The live view's Rerun recording, and the viewer it streams to.

:class:`LiveRecording` is the :class:`~demoreel.replay.live.Sink` of the live view: the
entity paths, timelines (``time``, ``frame``, ``window``) and blueprint of
:func:`~demoreel.replay.rerun.recording.build_recording`, logged through the same style and
``send_*`` functions, one frame or one closed window at a time, with Rerun's low-latency
batcher (8 ms) so that data reaches the viewer as it is logged.

:class:`Viewer` is where a session's recordings (one per take, so one per episode) go, in one
of Rerun's three operating modes (:class:`ViewerTarget`): ``spawn`` a local viewer (or use
the one already listening on that port), ``connect`` to a running one by URL (on another
machine), or ``web``: serve the data over gRPC and the web viewer over HTTP from this
process, for a headless recording machine. Rerun's SDK sends from its own threads: a viewer
that is slow, closed or unreachable makes no log call wait.
"""

from __future__ import annotations

import socket
import uuid
from collections import deque
from dataclasses import dataclass
from typing import Literal
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from demoreel.pipeline.clean.windows import KEPT
from demoreel.replay.live import LiveFrames, LiveViewStats, LiveWindows
from demoreel.replay.rerun import recording as R
from demoreel.replay.rerun import robot
from demoreel.replay.rerun.blueprint import layout
from demoreel.replay.rerun.save import viewer_command
from demoreel.schemas.arrays import NS

DEFAULT_PORT = 9876  # Rerun's own default gRPC port
DEFAULT_WEB_PORT = 9090


@dataclass(frozen=True)
class ViewerTarget:
    """Where the live view goes.

    Attributes
    ----------
    mode : ``spawn`` a local viewer, ``connect`` to ``url``, or serve the ``web`` viewer
    url : ``rerun+http://HOST:PORT/proxy`` (``connect``)
    port : the spawned viewer's gRPC port, or the gRPC port served (``web``)
    web_port : the web viewer's HTTP port (``web``)
    """

    mode: Literal["spawn", "connect", "web"]
    url: str | None = None
    port: int = DEFAULT_PORT
    web_port: int = DEFAULT_WEB_PORT


class Viewer:
    """A session's viewer: every recording attached to it streams there."""

    def __init__(self, target: ViewerTarget) -> None:
        self.target = target
        self.url: str | None = target.url if target.mode == "connect" else None
        self.web_url: str | None = None
        self._host: rr.RecordingStream | None = None  # serves the gRPC data (web): kept to the end

    def attach(self, rec: rr.RecordingStream, bp: rrb.Blueprint) -> None:
        """Stream ``rec`` to the viewer, ``bp`` its default blueprint."""
        t = self.target
        if self.url is not None:
            rec.connect_grpc(self.url, default_blueprint=bp)
        elif t.mode == "spawn":
            from rerun.sinks import spawn

            spawn(port=t.port, default_blueprint=bp, recording=rec, executable_path=_viewer_path())
            self.url = f"rerun+http://127.0.0.1:{t.port}/proxy"
        else:
            self.url = rec.serve_grpc(grpc_port=t.port, default_blueprint=bp)
            rr.serve_web_viewer(web_port=t.web_port, open_browser=False, connect_to=self.url)
            self._host = rec
            # a browser on another machine reaches this one by its name, not by 127.0.0.1
            remote = self.url.replace("127.0.0.1", socket.gethostname()).replace("0.0.0.0", socket.gethostname())
            self.web_url = f"http://{socket.gethostname()}:{t.web_port}/?url={quote(remote, safe='')}"

    def owns(self, rec: rr.RecordingStream) -> bool:
        return rec is self._host

    def close(self) -> None:
        """Stop serving (``web``); a spawned viewer stays open for the person watching."""
        if self._host is not None:
            self._host.disconnect()
            self._host = None


def _viewer_path() -> str | None:
    """The viewer beside this interpreter (``.venv/bin/rerun``), else None: rerun's PATH search."""
    import shutil

    return shutil.which(viewer_command())


class LiveRecording:
    """One take's live recording: the :class:`~demoreel.replay.live.Sink` of a live view.

    Parameters
    ----------
    viewer : where it streams
    name : the take's name (the recording's ``take`` property)
    options : how the take is shown (as for ``demoreel view``)
    assets : the converted robot model (default: :func:`robot.robot_assets`)
    recording_id : default: a new one per take
    rec : a stream made by the caller (tests: one buffered in memory); default a new one
    window_s : the cleaning's window (``[clean] window_s``): a trail of ``options.trail_s``
        holds that many seconds of poses
    """

    def __init__(
        self,
        viewer: Viewer | None,
        name: str,
        *,
        options: R.ViewOptions = R.ViewOptions(),
        assets: robot.RobotAssets | None = None,
        recording_id: str | None = None,
        rec: rr.RecordingStream | None = None,
        window_s: float = 0.5,
    ) -> None:
        self.viewer, self.options, self.name = viewer, options, name
        self.rec = rec or rr.RecordingStream(
            R.APPLICATION_ID,
            recording_id=recording_id or str(uuid.uuid4()),
            batcher_config=rr.ChunkBatcherConfig.LOW_LATENCY(),
        )
        rr.set_log_time_enabled(False, recording=self.rec)
        if viewer is not None:
            viewer.attach(self.rec, layout(cleaned=True, joints=True, ik=True, live=True))
        self.rec.send_property("take", rr.AnyValues(name=name, live=True))
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.joints = R._log_robot(self.rec, assets or robot.robot_assets())
        R.log_wrist_style(self.rec)
        R.log_window_style(self.rec)
        R.log_pose_style(self.rec)
        R.log_ik_style(self.rec)
        self._names: tuple[str, ...] = ()
        # the trail: the recent poses' times and positions (one pose a window at most)
        self._trail: deque[tuple[float, np.ndarray]] = deque(maxlen=max(int(round(options.trail_s / window_s)) + 1, 2))

    def start(self, joint_names: tuple[str, ...]) -> None:
        self._names = joint_names
        R.log_skeleton_style(self.rec, joint_names, self.options)

    def frames(self, frames: LiveFrames) -> None:
        n = len(frames)
        R.send_skeleton(
            self.rec,
            frames.time_s,
            frames.index,
            frames.points_robot_m,
            frames.tracking_state,
            frames.verdict,
            self._names,
            block=n,
        )
        R.send_wrist_records(self.rec, frames.time_s, frames.index, frames.wrist_m, frames.verdict == KEPT, block=n)

    def windows(self, windows: LiveWindows) -> None:
        ws, pose = windows.closed.windows, windows.closed.pose
        # the arm and the pose first, the statistics after: the window's data lands together
        if len(pose):
            t = (pose.stamp_ns - windows.t0_ns) / NS
            k = R.pose_windows(ws)
            sols = windows.solutions
            if sols:
                q = np.stack([s.q_rad for s in sols])
                R.send_ik(self.rec, self.joints, t, k, q, block=len(t))
                R.send_ik_status(
                    self.rec,
                    t,
                    k,
                    np.array([s.position_residual_m for s in sols]),
                    np.array([s.orientation_residual_deg for s in sols]),
                    np.array([s.success for s in sols]),
                    np.array([s.max_speed_ratio for s in sols]),
                )
            trails = []
            for j in range(len(pose)):
                self._trail.append((float(t[j]), pose.position[j]))
                trails.append(self._trail_now())
            R.send_poses(self.rec, t, k, pose, np.stack(trails), block=len(t))
            R.send_clean_series(self.rec, t, k, pose)
        R.send_window_series(self.rec, (ws.stamp_ns - windows.t0_ns) / NS, ws)

    def _trail_now(self) -> np.ndarray:
        """(m, 3) the trail's positions, padded at the start with the oldest."""
        pts = [p for _, p in self._trail]
        m = self._trail.maxlen or len(pts)
        return np.stack([pts[0]] * (m - len(pts)) + pts)

    def status(self, stats: LiveViewStats) -> None:
        lines = [
            f"# {self.name} (live)",
            "",
            f"- frames shown: {stats.frames_shown}"
            + (f", **{stats.frames_dropped} not shown** (the viewer fell behind)" if stats.frames_dropped else ""),
            f"- windows closed: {stats.windows}",
            f"- poses solved by IK: {stats.poses - stats.ik_failed} of {stats.poses}"
            + (f", **{stats.ik_failed} out of reach**" if stats.ik_failed else ""),
            f"- steps faster than a joint's velocity limit: {stats.too_fast}",
            "",
            "The newest pose is provisional: the filters along time settle it as later windows "
            "arrive. `demoreel process` gives the final cleaning and the whole take's IK path.",
        ]
        self.rec.log("/summary", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True)

    def close(self, timeout_s: float) -> None:
        """Send what is buffered (at most ``timeout_s``); the stream stays open when it serves
        the session's web viewer."""
        try:
            self.rec.flush(timeout_sec=max(timeout_s, 0.0))
        finally:
            if self.viewer is None or not self.viewer.owns(self.rec):
                self.rec.disconnect()
