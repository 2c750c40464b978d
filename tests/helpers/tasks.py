"""Task files made from arrays: a small task with takes, an outlier and a plan, with no IK to
wait for, so a test controls every channel."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from demoreel.pipeline.config import PipelineConfig
from demoreel.pipeline.contents import JointPlan, PlanStatus
from demoreel.pipeline.robot.baxter import NEUTRAL_RAD, RIGHT_ARM_JOINTS
from demoreel.pipeline.task import promp as pm
from demoreel.pipeline.taskfile.contents import PlanBand, Pose, Task, TaskModel, TaskTake
from demoreel.pipeline.taskfile.file import task_provenance


def small_task() -> Task:
    """Three takes of a swing of two joints around the neutral pose (the last an outlier),
    learned, with one plan ``p`` and its band."""
    rng = np.random.default_rng(0)
    t = np.linspace(0, 4, 9)
    z = t / t[-1]
    values = []
    for _ in range(3):
        q = np.tile(NEUTRAL_RAD, (len(t), 1))
        q[:, 0] += 0.4 * np.sin(np.pi * z) + rng.normal(0, 0.01, len(t))
        q[:, 3] += 0.3 * z + rng.normal(0, 0.01, len(t))
        values.append(q)
    promp = pm.learn(
        [z] * 3, values, RIGHT_ARM_JOINTS, 4, overlap=0.7, ridge=1e-6, covariance_ridge=0.01, duration_s=4.0
    )
    pose = Pose(np.array([0.7, -0.3, 0.2]), np.array([0.0, 0.0, 0.0, 1.0]))
    model = TaskModel("swing", "right_gripper", promp, pose, pose, "time", "4 from the config", 3.5)
    why = "right_s0 off by up to 9.0 sd over 20-60% of the movement"
    takes = tuple(
        TaskTake(
            f"t{i}.mcap", f"{i}" * 64, 10**9 * i, t, q, z, np.ones(len(t), bool), pose, pose,
            used=i < 2, log_likelihood=1.2 - 5.0 * (i == 2), score=-9.0 if i == 2 else 0.1 * i, outlier=i == 2,
            reason=why if i == 2 else "", worst_joints=("right_s0",) if i == 2 else (),
            worst_from=0.2 if i == 2 else float("nan"), worst_to=0.6 if i == 2 else float("nan"),
        )
        for i, q in enumerate(values)
    )  # fmt: skip
    mean = pm.mean_trajectory(promp, z)
    plan = JointPlan(0, RIGHT_ARM_JOINTS, t, mean, pm.mean_trajectory(promp, z, rates=True) / 4.0)
    band = PlanBand(0, RIGHT_ARM_JOINTS, t, mean - 0.1, mean + 0.1, 2.0, np.array([2.0]), np.array([[0.0, 0.0, 0.02]]),
                    np.array([0.0, 1.0]), mean[[0, -1]])  # fmt: skip
    status = PlanStatus("p", "command", "joint", 0, (0.0, 0.0, 0.0), (0.0, 0.1, 0.0), "a", 0.0, "ok")
    provenance = task_provenance(
        PipelineConfig(), "swing", [(Path(f"t{i}.mcap"), "0" * 64, Path("d")) for i in range(3)]
    )
    return Task(model, takes, provenance, {"p": plan}, {}, {"p": band}, {"p": status})
