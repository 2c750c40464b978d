"""DMP planning speed: demoreel's batched rollout against movement_primitives' DMP, side by side.

The same 7-joint trajectory (a smooth path inside Baxter's right-arm limits, 12 s, sampled
every 0.5 s like a demo take's IK joints) is learned by both with 13 basis functions; then
2,000 goal variations (the goal moved by N(0, 0.1 rad) per joint) are planned at dt = 0.01 s.
demoreel plans all 2,000 at once (:func:`demoreel.pipeline.dmp.primitive.rollout`, the model's responses
included in the time); movement_primitives (a development dependency: ``bash .ci/install
--bench``) plans one goal per ``configure`` + ``open_loop``, timed on a subset and given per
goal, with its default internal step (int_dt = 0.001 s) and with int_dt = dt.

Run: ``.venv/bin/python bench/bench_dmp.py [--goals 2000] [--subset 40]``. Goals: 2,000
variations in <= 0.5 s CPU; per-goal ratio >= 50x.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from demoreel.pipeline.config import DmpConfig
from demoreel.pipeline.dmp import primitive as dmp
from demoreel.pipeline.dmp.learn import Demonstration, learn
from demoreel.pipeline.robot.baxter import RIGHT_ARM_JOINTS
from demoreel.pipeline.robot.reachable import smooth_joint_paths

TAU_S, SAMPLE_S, DT_S, BASIS = 12.0, 0.5, 0.01, 13


def cpu(fn, repeat: int = 3) -> tuple[float, object]:
    """Best CPU seconds of ``repeat`` calls, and the last result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--goals", type=int, default=2000)
    ap.add_argument("--subset", type=int, default=40, help="movement_primitives goals timed (per goal)")
    args = ap.parse_args()
    from movement_primitives.dmp import DMP

    n = round(TAU_S / SAMPLE_S) + 1
    q = smooth_joint_paths(1, n, 0.15, seed=3)[0]
    t = np.linspace(0.0, TAU_S, n)
    demo = Demonstration((t * 1e9).astype(np.int64), t, q, np.ones(n, bool), RIGHT_ARM_JOINTS)
    model, _, _ = learn(demo, DmpConfig(basis_functions=BASIS, dt_s=DT_S))
    rng = np.random.default_rng(0)
    goals = model.goal + rng.normal(0.0, 0.1, (args.goals, len(RIGHT_ARM_JOINTS)))
    starts = np.broadcast_to(model.start, goals.shape)

    ours_s, r = cpu(lambda: dmp.rollout(model, starts, goals))
    print(
        f"demoreel: {args.goals} goals x {r.position.shape[1]} samples x 7 joints in {ours_s:.3f} s CPU (goal <= 0.5 s)"
    )
    ours_per_goal = ours_s / args.goals

    # movement_primitives imitates a densely sampled demonstration: the same trajectory at dt.
    tt = np.linspace(0.0, TAU_S, round(TAU_S / DT_S) + 1)
    yy = np.stack([np.interp(tt, t, q[:, j]) for j in range(q.shape[1])], axis=1)
    sub = goals[: args.subset]
    for int_dt in (0.001, DT_S):
        mp = DMP(n_dims=7, execution_time=TAU_S, dt=DT_S, n_weights_per_dim=BASIS, int_dt=int_dt)
        mp.imitate(tt, yy)

        def plan_subset(mp=mp):
            for g in sub:
                mp.configure(start_y=model.start, goal_y=g)
                mp.open_loop()

        mp_s, _ = cpu(plan_subset, repeat=1)
        per_goal = mp_s / len(sub)
        print(
            f"movement_primitives (int_dt {int_dt:g} s): {1000 * per_goal:.1f} ms per goal "
            f"({len(sub)} timed; {args.goals} would take {per_goal * args.goals:.1f} s); "
            f"per-goal ratio {per_goal / ours_per_goal:.0f}x (aim >= 50x)"
        )


if __name__ == "__main__":
    main()
