"""Orientation and joint speeds against the ground truth: the thesis's cleaning beside demoreel's.

The set: synthetic Kinect takes of both demonstrations, seeds 0-19 each (``--seeds``), cleaned
with their presets; the demo's two takes (pick-place seed 1, pour seed 2) are reported on
their own. Side by side, with every other key at the preset's value:

- ``position-only``: the thesis's method, smoothing the wrist position only
  (``orientation_source = "medians"``, ``orientation_sigma = 0``, ``orientation_outlier_deg = 0``);
- ``defaults``: the [clean] defaults (SO(3) filter, outliers, the records' robust means);
- the other orientation sources with the same filter (``medians``, ``rotations``), to show why
  ``points`` is the default.

Printed per demonstration: orientation RMSE (mean and worst over the takes, and the ratio of
the means against position-only: goal <= 0.5), position RMSE (goal: not worse), the largest
orientation change between consecutive poses and the steps where it exceeds
max(30 deg, the truth's own change over that step) (goal: none). Then the ``[ik]`` stage on
the same poses (batched, with the poses' stamps, as ``process`` runs it) and on the ground
truth's poses at the same stamps: steps over a URDF velocity limit (goal: none), and steps
where a joint moves more than 0.5 rad per 0.5 s although the truth's IK path does not
(goal: none).

    .venv/bin/python bench/bench_orientation.py [--seeds 20] [--no-ik]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from demoreel.pipeline.clean import clean_take
from demoreel.pipeline.clean.accuracy import accuracy, orientation_steps_deg, truth_at
from demoreel.pipeline.config import CleanConfig, IkConfig, load_config
from demoreel.pipeline.ik.speed import speed_check, step_durations_s
from demoreel.pipeline.robot import kinematics
from demoreel.recorder.synthetic import synthesize

DEMOS = ("pick-place", "pour")
DEMO_SEEDS = {"pick-place": 1, "pour": 2}  # demoreel demo's takes
STEP_GOAL_DEG = 30.0
JOINT_STEP_GOAL_RAD = 0.5  # per 0.5 s
VARIANTS: dict[str, Callable[[CleanConfig], CleanConfig]] = {
    "position-only": CleanConfig.thesis_orientation,
    "defaults": lambda c: c,
    "source medians": lambda c: dataclasses.replace(c, orientation_source="medians"),
    "source rotations": lambda c: dataclasses.replace(c, orientation_source="rotations"),
}


@dataclass(frozen=True)
class TakeResult:
    """One take cleaned (and solved) one way."""

    orientation_rmse_deg: float
    position_rmse_cm: float
    max_step_deg: float
    steps_too_fast: int  # orientation steps > max(30 deg, the truth's step)
    stamp_ns: np.ndarray
    position_m: np.ndarray
    quat_xyzw: np.ndarray
    truth_quat_xyzw: np.ndarray
    truth_position_m: np.ndarray


def clean_one(st, cfg: CleanConfig) -> TakeResult:
    out, _ = clean_take(st.frames, st.joint_names, cfg)
    pose = out.pose
    acc = accuracy(pose, st.ground_truth, cfg.offsets)
    gt_p, gt_r = truth_at(st.ground_truth, pose.stamp_ns)
    step, truth_step = orientation_steps_deg(pose.quat_xyzw), orientation_steps_deg(gt_r)
    return TakeResult(
        acc.orientation_rmse_deg,
        acc.position_rmse_cm,
        float(step.max()),
        int((step > np.maximum(STEP_GOAL_DEG, truth_step)).sum()),
        pose.stamp_ns,
        pose.position,
        pose.quat_xyzw,
        gt_r,
        gt_p + np.asarray(cfg.offsets),
    )


def per_half_second(q_rad: np.ndarray, stamp_ns: np.ndarray) -> np.ndarray:
    """(M - 1,) the largest joint step of each step, in rad per 0.5 s."""
    return np.abs(np.diff(q_rad, axis=0)).max(axis=1) * 0.5 / step_durations_s(stamp_ns)


def ik_checks(results: list[TakeResult], ik: IkConfig) -> list[dict]:
    """Solve the cleaned poses and the truth's, batched with stamps; the velocity checks."""
    from demoreel.pipeline.ik import solve_ik_batch

    limits = kinematics.baxter_right_arm(ik.tip).velocity_limits_rad_s
    stamps = [r.stamp_ns for r in results]
    ours, _ = solve_ik_batch([(r.position_m, r.quat_xyzw) for r in results], ik, stamps)
    truth, _ = solve_ik_batch([(r.truth_position_m, r.truth_quat_xyzw) for r in results], ik, stamps)
    out = []
    for r, a, b in zip(results, ours, truth, strict=True):
        check = speed_check(a.q_rad, r.stamp_ns, limits)
        step, truth_step = per_half_second(a.q_rad, r.stamp_ns), per_half_second(b.q_rad, r.stamp_ns)
        out.append(
            {
                "solved": float(a.success.mean()),
                "over_limit": int((~check.within).sum()),
                "max_ratio": float(check.ratio.max()),
                "max_step": float(step.max()),
                "truth_max_step": float(truth_step.max()),
                "big_steps": int((step > np.maximum(JOINT_STEP_GOAL_RAD, truth_step)).sum()),
                "truth_over_limit": int((~speed_check(b.q_rad, r.stamp_ns, limits).within).sum()),
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--no-ik", action="store_true", help="skip the IK part")
    args = ap.parse_args()
    t0 = time.process_time()
    takes = {d: [synthesize(d, seed=s, noise="kinect") for s in range(args.seeds)] for d in DEMOS}
    demo_takes = {d: synthesize(d, seed=DEMO_SEEDS[d], noise="kinect") for d in DEMOS}
    results: dict[str, dict[str, list[TakeResult]]] = {}
    for name, variant in VARIANTS.items():
        for d in DEMOS:
            cfg = variant(load_config(preset=d).clean)
            results.setdefault(name, {})[d] = [clean_one(st, cfg) for st in takes[d]]
    print(f"{args.seeds} seeds per demonstration, presets; orientation RMSE and position RMSE per take")
    head = f"{'variant':<18}{'demo':<12}{'ori RMSE mean':>14}{'worst':>7}{'ratio':>7}{'pos cm':>8}"
    print(head + f"{'max step deg':>14}{'steps > max(30, truth)':>24}")
    base = {d: np.mean([r.orientation_rmse_deg for r in results["position-only"][d]]) for d in DEMOS}
    for name in VARIANTS:
        for d in DEMOS:
            rs = results[name][d]
            ori = np.array([r.orientation_rmse_deg for r in rs])
            print(
                f"{name:<18}{d:<12}{ori.mean():>14.2f}{ori.max():>7.2f}{ori.mean() / base[d]:>7.2f}"
                f"{np.mean([r.position_rmse_cm for r in rs]):>8.3f}{max(r.max_step_deg for r in rs):>14.1f}"
                f"{sum(r.steps_too_fast for r in rs):>24}"
            )
    for d in DEMOS:
        ratio = np.array(
            [
                a.orientation_rmse_deg / b.orientation_rmse_deg
                for a, b in zip(results["defaults"][d], results["position-only"][d], strict=True)
            ]
        )
        print(
            f"defaults / position-only per take, {d}: median {np.median(ratio):.2f}, worst {ratio.max():.2f}, "
            f"{int((ratio <= 0.5).sum())} of {len(ratio)} takes at most half"
        )
    print("\nthe demo's takes (demoreel demo), presets:")
    for d in DEMOS:
        cfg = load_config(preset=d).clean
        new = clean_one(demo_takes[d], cfg)
        old = clean_one(demo_takes[d], cfg.thesis_orientation())
        goal = {"pick-place": 6.8, "pour": 10.5}[d]
        print(
            f"  {d} seed {DEMO_SEEDS[d]}: orientation RMSE {old.orientation_rmse_deg:.1f} -> "
            f"{new.orientation_rmse_deg:.1f} deg (goal <= {goal}), position {old.position_rmse_cm:.2f} -> "
            f"{new.position_rmse_cm:.2f} cm, largest step {old.max_step_deg:.1f} -> {new.max_step_deg:.1f} deg"
        )
    if not args.no_ik:
        ik = IkConfig()
        print(
            "\n[ik] on the same poses (defaults, stamps), against the truth's poses; per take: steps over a "
            "velocity limit, joint steps > 0.5 rad per 0.5 s the truth's IK does not make"
        )
        print(
            f"{'variant':<18}{'demo':<12}{'solved':>8}{'over limit':>12}{'max ratio':>11}"
            f"{'max rad/0.5s':>14}{'truth':>7}{'big steps':>11}"
        )
        for name in ("position-only", "defaults"):
            for d in DEMOS:
                rows = ik_checks(results[name][d], ik)
                print(
                    f"{name:<18}{d:<12}{100 * np.mean([r['solved'] for r in rows]):>7.1f}%"
                    f"{sum(r['over_limit'] for r in rows):>12}{max(r['max_ratio'] for r in rows):>11.2f}"
                    f"{max(r['max_step'] for r in rows):>14.2f}{max(r['truth_max_step'] for r in rows):>7.2f}"
                    f"{sum(r['big_steps'] for r in rows):>11}"
                )
    print(f"\n{time.process_time() - t0:.1f} s CPU")


if __name__ == "__main__":
    main()
