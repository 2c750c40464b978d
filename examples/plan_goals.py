"""Plan many new goals from one demonstration's DMP, in Python.

A derived file (``demoreel process TAKE --preset pour``) holds the take's joint DMP. This
script moves the demonstration's goal over a grid of offsets in the robot's ``base`` frame
(metres, +y the robot's left, +z up), plans every goal in one batch (one batched IK solve for
all the goals' joint targets), and prints how many plans Baxter can follow and how far the
worst one's hand ends from its goal.

    .venv/bin/python examples/plan_goals.py demo-out/pour.derived.mcap --goals 100

Nothing is written: the plans stay in memory (``demoreel plan`` adds one to the file).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from demoreel.pipeline.config import PlanQuery
from demoreel.pipeline.derived import read_derived
from demoreel.pipeline.dmp import derived_config, joint_demonstration, plan_batch, planner_of, require_models


def goal_offsets(n: int, half_width_m: float) -> np.ndarray:
    """(n, 3) goal offsets on a grid in the y-z plane of ``base``, x fixed (the table's depth)."""
    side = int(np.ceil(np.sqrt(n)))
    y, z = np.meshgrid(np.linspace(-half_width_m, half_width_m, side), np.linspace(-half_width_m, half_width_m, side))
    grid = np.stack([np.zeros(side * side), y.ravel(), z.ravel()], axis=1)
    return grid[:n]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("derived", help="a derived file with a DMP model (NAME.derived.mcap)")
    ap.add_argument("--goals", type=int, default=100)
    ap.add_argument("--half-width", type=float, default=0.10, help="metres either side of the demonstrated goal")
    args = ap.parse_args()

    derived = read_derived(args.derived)
    require_models(derived)
    config = derived_config(derived)  # the config the file was made with: same IK tip and tool
    demo = joint_demonstration(derived.ik_joint_states, derived.ik_status, derived.windows)
    planner = planner_of(derived.dmp_model, derived.dmp_cartesian, demo, derived.pose, config.ik, config.dmp)

    offsets = goal_offsets(args.goals, args.half_width)
    queries = [PlanQuery(f"goal{i:03d}", goal_offset_m=tuple(map(float, d))) for i, d in enumerate(offsets)]
    outcomes = plan_batch([(planner, q, "example") for q in queries])

    statuses = Counter(o.status.status for o in outcomes)
    ok = [o for o in outcomes if o.status.status == "ok"]
    print(
        f"{len(outcomes)} goals within ±{100 * args.half_width:.0f} cm of the demonstrated one: "
        + ", ".join(f"{n} {s}" for s, n in statuses.most_common())
    )
    if ok:
        worst = max(ok, key=lambda o: o.status.final_position_error_m)
        print(
            f"ok plans: {len(ok[0].plan.time_from_start_s)} waypoints each; the worst ends "
            f"{1000 * worst.status.final_position_error_m:.2f} mm and {worst.status.final_orientation_error_deg:.2f} deg "
            f"from its goal ({worst.status.name})"
        )


if __name__ == "__main__":
    main()
