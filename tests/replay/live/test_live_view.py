"""The live view: the live cleaning equals the batch stage, the take is written as without a
view, a viewer that stalls never stalls the recording, and the Rerun recording has the
entities of ``demoreel view``."""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
import pytest
from helpers.rerun import read_rrd

from demoreel.pipeline.clean.incremental import IncrementalClean, context_windows
from demoreel.pipeline.clean.orientation import angle_deg
from demoreel.pipeline.clean.stage import clean_take
from demoreel.pipeline.config import PipelineConfig, load_config
from demoreel.pipeline.contents import WindowStats
from demoreel.recorder import live
from demoreel.recorder.synthetic import synthesize
from demoreel.replay.live import BLOCK_FRAMES, LiveView
from demoreel.schemas.reader import read_mcap

# fields whose live value is final the moment the window closes (the outlier flag looks ahead)
FINAL_FIELDS = [f for f in WindowStats.__dataclass_fields__ if f != "orientation_outlier"]


class Capture:
    """A sink that keeps what it is given (and can be made to stall)."""

    def __init__(self, gate: threading.Event | None = None) -> None:
        self.shown, self.closed_windows, self.gate, self.closed = [], [], gate, False

    def start(self, joint_names):
        self.names = joint_names

    def frames(self, frames):
        if self.gate is not None:
            self.gate.wait()
        self.shown.extend(frames.index.tolist())

    def windows(self, windows):
        self.closed_windows.append(windows)

    def status(self, stats):
        pass

    def close(self, timeout_s):
        self.closed = True


def _feed(frames, config):
    inc = IncrementalClean(frames_names(), config.clean, layout="kinect_v2", frame_id="cam")
    out = []
    for i in range(len(frames)):
        closed = inc.add(int(frames.stamp_ns[i]), frames.positions[i], frames.tracking_state[i])
        if closed is not None:
            out.append(closed)
    out.append(inc.finish())
    return out


def frames_names():
    from demoreel.schemas.layouts import KINECT_V2_JOINTS

    return KINECT_V2_JOINTS


@pytest.mark.parametrize("preset", ["pour", "pick-place"])
def test_live_windows_equal_the_batch_stage_and_the_poses_settle(preset):
    st = synthesize(preset, seed=4)
    cfg = load_config(preset=preset)
    batch, _ = clean_take(st.frames, st.joint_names, cfg.clean)
    closed = _feed(st.frames, cfg)
    for name in FINAL_FIELDS:
        got = np.concatenate([getattr(c.windows, name) for c in closed])
        want = getattr(batch.windows, name)
        assert got.shape == want.shape and np.array_equal(got, want, equal_nan=got.dtype.kind == "f"), name
    # the newest pose is provisional: the filters along time have no later windows yet
    pos = np.concatenate([c.pose.position for c in closed])
    quat = np.concatenate([c.pose.quat_xyzw for c in closed])
    np.testing.assert_array_equal(np.concatenate([c.pose.stamp_ns for c in closed]), batch.pose.stamp_ns)
    err_cm = 100 * np.linalg.norm(pos - batch.pose.position, axis=1)
    err_deg = angle_deg(quat, batch.pose.quat_xyzw)
    assert np.median(err_cm) < 1.5 and err_cm.max() < 8.0, err_cm
    assert np.median(err_deg) < 8.0 and err_deg.max() < 40.0, err_deg
    # without the filters along time there is nothing to look ahead for: every pose is final
    still = dataclasses.replace(cfg.clean, gaussian_sigma=0.0, orientation_sigma=0.0, orientation_outlier_deg=0.0)
    batch0, _ = clean_take(st.frames, st.joint_names, still)
    closed0 = _feed(st.frames, dataclasses.replace(cfg, clean=still))
    np.testing.assert_array_equal(np.concatenate([c.pose.position for c in closed0]), batch0.pose.position)
    np.testing.assert_array_equal(np.concatenate([c.pose.quat_xyzw for c in closed0]), batch0.pose.quat_xyzw)


def test_the_context_covers_the_filters_reach():
    assert context_windows(PipelineConfig().clean) == 49  # 4 sigma of 4 windows, 2 x 4 outlier passes: twice, + 1


def _record(tmp_path, name, on_frame, grams):
    take = live.LiveTake(tmp_path / name, {"subject": "ann"}, source="test", on_frame=on_frame)
    for i, g in enumerate(grams):
        take.receive(g, 1_000_000 + 33_000_000 * i)
    take.close()
    return read_mcap(tmp_path / name)


@pytest.mark.slow  # the IK's torch start and a take's solves: seconds
def test_the_take_is_written_exactly_as_without_a_view(tmp_path):
    st = synthesize("pour", seed=5)
    grams = live.frame_datagrams(st.frames)
    plain = _record(tmp_path, "plain.mcap", None, grams)
    sink = Capture()
    view = LiveView(sink, load_config(preset="pour"))
    watched = _record(tmp_path, "watched.mcap", view.on_frame, grams)
    stats = view.close(60)
    assert stats.frames_shown == len(st.frames) and stats.frames_dropped == 0 and not stats.errors
    a, b = plain.channels["/skeleton"], watched.channels["/skeleton"]
    assert a.payloads == b.payloads  # byte for byte, message for message
    np.testing.assert_array_equal(a.log_time_ns, b.log_time_ns)
    meta = lambda c: {k: v for k, v in c.metadata["take"].items() if k != "recorded_at"}
    assert meta(plain) == meta(watched)
    # and the view saw every window the batch stage makes, with its IK
    ws = [w for lw in sink.closed_windows for w in lw.closed.windows.index]
    batch, _ = clean_take(st.frames, st.joint_names, load_config(preset="pour").clean)
    np.testing.assert_array_equal(ws, batch.windows.index)
    sols = [s for lw in sink.closed_windows for s in lw.solutions]
    assert len(sols) == len(batch.pose) and all(s.success for s in sols)
    assert sink.closed


def test_a_stalled_viewer_never_stalls_the_recording(tmp_path):
    st = synthesize("pick-place", seed=6)
    grams = live.frame_datagrams(st.frames)
    gate = threading.Event()  # the sink blocks on its first frame until the take is done
    sink = Capture(gate)
    cfg = dataclasses.replace(PipelineConfig(), ik=dataclasses.replace(PipelineConfig().ik, enabled=False))
    view = LiveView(sink, cfg, queue_frames=16)
    start = time.perf_counter()
    watched = _record(tmp_path, "w.mcap", view.on_frame, grams)
    recording_s = time.perf_counter() - start
    plain = _record(tmp_path, "p.mcap", None, grams)
    assert watched.channels["/skeleton"].payloads == plain.channels["/skeleton"].payloads
    # the queue held 16 (and the worker a block of at most BLOCK_FRAMES): the rest were
    # dropped and counted, not waited for
    dropped = view.stats.frames_dropped
    assert len(grams) - 16 - BLOCK_FRAMES <= dropped <= len(grams) - 17
    gate.set()
    stats = view.close(60)
    assert stats.frames_dropped == dropped and stats.frames_shown + dropped == len(grams)
    assert "not shown" in stats.summary()
    assert recording_s < 30  # a generous bound on a loaded machine: the gate never opened meanwhile


def test_a_failing_viewer_is_detached_and_the_take_goes_on(tmp_path):
    class Broken(Capture):
        def frames(self, frames):
            raise ConnectionError("viewer gone")

    st = synthesize("pick-place", seed=7)
    grams = live.frame_datagrams(st.frames)
    cfg = dataclasses.replace(PipelineConfig(), ik=dataclasses.replace(PipelineConfig().ik, enabled=False))
    view = LiveView(Broken(), cfg)
    watched = _record(tmp_path, "w.mcap", view.on_frame, grams)
    stats = view.close(30)
    assert len(watched.channels["/skeleton"].payloads) == len(grams)
    assert stats.errors and "viewer gone" in stats.errors[0] and "the view stopped" in stats.summary()


@pytest.mark.slow
def test_the_live_recording_has_the_entities_and_timelines_of_view(tmp_path, processed):
    import rerun as rr

    from demoreel.replay.rerun.live import LiveRecording
    from demoreel.replay.take_view import derived_config, load_view

    take_path, _ = processed
    view = load_view(take_path)
    from demoreel.replay.rerun.save import save_rrd

    batch = save_rrd(view, tmp_path / "batch.rrd")

    rec = rr.RecordingStream("demoreel", batcher_config=rr.ChunkBatcherConfig.LOW_LATENCY())
    out = rec.binary_stream()
    lv = LiveView(LiveRecording(None, "live", rec=rec), derived_config(view.derived))  # what made the derived file
    grams = live.frame_datagrams(view.take.skeleton)
    take = live.LiveTake(tmp_path / "again.mcap", on_frame=lv.on_frame)
    for i, g in enumerate(grams):
        take.receive(g, 1_000 + i)
    take.close()
    stats = lv.close(120)
    assert not stats.errors and stats.frames_shown == len(grams)
    live_rrd = tmp_path / "live.rrd"
    live_rrd.write_bytes(out.read(flush=True) or b"")
    _, _, batch_rows, _ = read_rrd(batch)
    _, bps, live_rows, _ = read_rrd(live_rrd)
    # everything the live view logs is an entity `demoreel view` logs, on the same timelines
    plans = ("/plan", "/series/joints/right_s0/plan", "/plan_arm", "/ground_truth", "/series/wrist/x/truth")
    shared = {e for e in batch_rows if not e.startswith(plans) and "/truth" not in e and "/plan/" not in e}
    assert set(live_rows) - {"/__properties"} <= set(batch_rows) | {"/summary"}
    assert {e for e in shared if not e.startswith(("/robot/baxter", "/robot/tf_static", "/__"))} <= set(live_rows)
    n = len(grams)
    assert live_rows["/skeleton/joints"]["frame"] == n == live_rows["/skeleton/joints"]["time"]
    k = len(view.derived.windows)
    assert live_rows["/series/windows/discarded_fraction"]["window"] == k
    assert live_rows["/clean/pose"]["window"] == len(view.derived.pose)
    assert live_rows["/robot/joints/right_s0"]["window"] == len(view.derived.pose)
    # the windows' numbers are the derived file's: the same rows land on the same window indices
    assert live_rows["/series/windows/range_cm/thumb/z"] == batch_rows["/series/windows/range_cm/thumb/z"]
    assert len(bps) == 0  # no viewer: no blueprint sent (a viewer gets the live layout)


def test_closing_frees_a_worker_stuck_in_the_viewer(tmp_path):
    """Rerun's log calls wait once a viewer stops taking data; closing the stream lets them
    return. The view's close does that from the caller's thread, and comes back."""

    class Stuck(Capture):
        def __init__(self):
            super().__init__(threading.Event())

        def close(self, timeout_s):
            self.gate.set()  # what rec.disconnect() does to a waiting log call
            self.closed = True

    st = synthesize("pick-place", seed=8)
    grams = live.frame_datagrams(st.frames)
    cfg = dataclasses.replace(PipelineConfig(), ik=dataclasses.replace(PipelineConfig().ik, enabled=False))
    sink = Stuck()
    view = LiveView(sink, cfg, queue_frames=8)
    watched = _record(tmp_path, "w.mcap", view.on_frame, grams)
    assert len(watched.channels["/skeleton"].payloads) == len(grams)
    stats = view.close(0.5)
    assert sink.closed and not view._worker.is_alive()
    assert stats.errors and "did not take the last data" in stats.errors[0]
    assert stats.frames_dropped > 0 and stats.frames_shown + stats.frames_dropped == len(grams)
