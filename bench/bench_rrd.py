"""Writing a take's .rrd: columnar blocks (replay.recording) against one ``rr.log`` per row.

    .venv/bin/python bench/bench_rrd.py [--minutes 60] [--baseline-minutes 10]

Makes a synthetic pick-and-place take (30 Hz skeleton) with a derived file (2 Hz windows,
poses, IK joint states and status, the preset's DMP plans at 100 Hz), then writes the same
recording twice in this process and prints CPU seconds side by side: columnar without the DMP
plans against the per-row baseline, which logs those same entities with the same components,
row by row (the ratio compares equal work), and the columnar recording with its plans, the
one ``demoreel view`` writes (the goal's figure); it can run on a shorter take (``--baseline-minutes``), and its cost
is then scaled to the full length (it is linear in rows). Goal: the columnar .rrd of a
1-hour take in at most 5 s of CPU, at least 10x faster than per-row logging.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np


def make_inputs(folder: Path, minutes: float) -> Path:
    """A synthetic pick-and-place take of ``minutes`` and its derived file, made by the real
    pipeline (every stage, with the demonstration's preset)."""
    from demoreel.pipeline.config import load_config
    from demoreel.pipeline.runner import process_take
    from demoreel.recorder.synthetic import write_synthetic

    path = write_synthetic(folder / f"take_{minutes:g}min.mcap", "pick-place", seed=1, duration_s=60.0 * minutes)
    process_take(path, load_config(preset="pick-place"))
    return path


def per_row(view, out: Path) -> None:
    """The recording of :func:`demoreel.replay.rerun.save.save_rrd`, one ``rec.log`` per row."""
    import rerun as rr
    from scipy.spatial.transform import Rotation

    from demoreel.pipeline.robot import baxter
    from demoreel.replay.rerun import recording as R
    from demoreel.replay.rerun import robot

    rec = rr.RecordingStream(R.APPLICATION_ID, recording_id="per-row", make_default=False)
    rr.set_log_time_enabled(False, recording=rec)
    rec.save(out, default_blueprint=R.blueprint(view))
    joints = R._log_robot(rec, robot.robot_assets())
    take, d = view.take, view.derived
    pts = view.skeleton_robot_m.astype(np.float32)
    colors = R.STATE_RGBA[np.clip(take.skeleton.tracking_state, 0, 2)]
    names = take.joint_names
    ends = np.array([(names.index(a), names.index(b)) for a, b in R.KINECT_V2_BONES])
    hand_idx = [names.index(h) for h in R.HAND_JOINTS]
    wi = names.index("WristRight")
    raw = view.skeleton_robot_m[:, wi] + np.asarray(view.clean.offsets)
    kept = view.verdict == R.KEPT
    rec.log(
        "/tf/person",
        rr.Transform3D(translation=(0.0, -1.3, 0.0), parent_frame="base", child_frame=R.PERSON_FRAME),
        static=True,
    )
    for e in ("/skeleton/joints", "/skeleton/bones", "/skeleton/right_hand", "/skeleton/discarded"):
        rec.log(e, rr.CoordinateFrame(R.PERSON_FRAME), static=True)
    for i, t in enumerate(view.time_s):
        rec.set_time(R.TIME, duration=float(t))
        rec.set_time(R.FRAME, sequence=i)
        rec.log("/skeleton/joints", rr.Points3D(pts[i], colors=colors[i], radii=0.02))
        rec.log("/skeleton/bones", rr.LineStrips3D(pts[i][ends]))
        rec.log("/skeleton/right_hand", rr.Points3D(pts[i, hand_idx]))
        rec.log("/skeleton/discarded", rr.Points3D(pts[i, hand_idx[1:2]] if not kept[i] else np.zeros((0, 3))))
        for a, axis in enumerate("xyz"):
            rec.log(f"/series/wrist/{axis}/raw", rr.Scalars(raw[i, a]))
            if kept[i]:
                rec.log(f"/series/wrist/{axis}/kept", rr.Scalars(raw[i, a]))
    rec.reset_time()
    pose, ws, js, st = d.pose, d.windows, d.ik_joint_states, d.ik_status
    rot = Rotation.from_quat(pose.quat_xyzw).as_matrix()
    q = js.position[:, [list(js.name).index(n) for n in baxter.RIGHT_ARM_JOINTS]]
    for k, t in enumerate(view.seconds(pose.stamp_ns)):
        rec.set_time(R.TIME, duration=float(t))
        rec.log("/clean/pose", rr.Arrows3D(origins=np.repeat(pose.position[k : k + 1], 3, 0), vectors=0.12 * rot[k].T))
        rec.log("/clean/pose/trail", rr.LineStrips3D([pose.position[max(k - 4, 0) : k + 1]]))
        for a, axis in enumerate("xyz"):
            rec.log(f"/series/wrist/{axis}/clean", rr.Scalars(pose.position[k, a]))
        for c, comp in enumerate("xyzw"):
            rec.log(f"/series/quat/{comp}/clean", rr.Scalars(pose.quat_xyzw[k, c]))
    for k, t in enumerate(view.seconds(ws.stamp_ns)):
        rec.set_time(R.TIME, duration=float(t))
        rec.log("/series/windows/discarded_fraction", rr.Scalars(float(ws.discarded_fraction[k])))
        for stat, arr in (("range_cm", ws.range_m), ("std_cm", ws.std_m)):
            for p, point in enumerate(R.POINTS):
                for a, axis in enumerate(R.AXES):
                    rec.log(f"/series/windows/{stat}/{point}/{axis}", rr.Scalars(100 * arr[k, p, a]))
    for k, t in enumerate(view.seconds(js.stamp_ns)):
        rec.set_time(R.TIME, duration=float(t))
        for i, joint in enumerate(joints):
            rec.log(f"/robot/joints/{joint.name}", joint.compute_transform(float(q[k, i])))
            rec.log(f"/series/joints/{joint.name}/ik", rr.Scalars(q[k, i]))
    for k, t in enumerate(view.seconds(st.stamp_ns)):
        rec.set_time(R.TIME, duration=float(t))
        rec.log("/series/ik/position_residual_mm", rr.Scalars(1000 * st.position_residual_m[k]))
        rec.log("/series/ik/orientation_residual_deg", rr.Scalars(st.orientation_residual_deg[k]))
        rec.log("/series/ik/failed", rr.Scalars(float(not st.success[k])))
    rec.log("/summary", rr.TextDocument(R.summary_markdown(view), media_type=rr.MediaType.MARKDOWN), static=True)
    rec.flush()
    rec.disconnect()


def without_plans(view):
    """The view with its DMP plans left out: the entities :func:`per_row` logs."""
    d = dataclasses.replace(view.derived, dmp_plans=None, dmp_plan_paths=None, dmp_plan_status=None)
    return dataclasses.replace(view, derived=d, plan_paths={})


def cpu(fn) -> tuple[float, float]:
    c, w = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c, time.perf_counter() - w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--baseline-minutes", type=float, default=10.0)
    args = ap.parse_args()

    import rerun as rr

    from demoreel.replay.rerun.robot import robot_assets
    from demoreel.replay.rerun.save import save_rrd
    from demoreel.replay.take_view import load_view

    robot_assets()  # GLB conversion is cached: not part of either figure
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        warm = rr.RecordingStream("warm-up", make_default=False)  # the first log call of a process costs ~0.5 s
        warm.log("/x", rr.Scalars(0.0))
        view = load_view(make_inputs(tmp, args.minutes))
        base_view = (
            view if args.baseline_minutes == args.minutes else load_view(make_inputs(tmp, args.baseline_minutes))
        )
        n = len(view.take.skeleton)
        col_cpu, col_wall = cpu(lambda: save_rrd(view, tmp / "columnar.rrd"))
        bare_cpu, bare_wall = cpu(lambda: save_rrd(without_plans(view), tmp / "bare.rrd"))
        row_cpu, row_wall = cpu(lambda: per_row(base_view, tmp / "per_row.rrd"))
        scale = args.minutes / args.baseline_minutes
        size_c = (tmp / "columnar.rrd").stat().st_size / 1e6
        size_b = (tmp / "bare.rrd").stat().st_size / 1e6
        plans = len(view.derived.dmp_plans or {})
        size_r = (tmp / "per_row.rrd").stat().st_size / 1e6 * scale

    print(
        f"take: {args.minutes:g} min, {n} skeleton frames at 30 Hz, {len(view.derived.pose)} poses and joint states at 2 Hz"
    )
    print(f"{'':<28}{'CPU s':>10}{'wall s':>10}{'MB':>10}")
    print(f"{'columnar, without plans':<28}{bare_cpu:>10.2f}{bare_wall:>10.2f}{size_b:>10.1f}")
    label = "per-row rr.log" + (f" (x{scale:g})" if scale != 1 else "")
    print(f"{label:<28}{row_cpu * scale:>10.2f}{row_wall * scale:>10.2f}{size_r:>10.1f}")
    print(f"{f'columnar, {plans} DMP plans':<28}{col_cpu:>10.2f}{col_wall:>10.2f}{size_c:>10.1f}")
    if scale != 1:
        print(f"  (per-row measured on {args.baseline_minutes:g} min: {row_cpu:.2f} s CPU, scaled linearly)")
    print(f"ratio per-row / columnar CPU, same entities: {row_cpu * scale / bare_cpu:.1f}x  (goal >= 10x)")
    print(f"columnar CPU per hour of take: {col_cpu * 60 / args.minutes:.2f} s  (goal <= 5 s)")


if __name__ == "__main__":
    main()
