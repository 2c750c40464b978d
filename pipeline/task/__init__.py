"""A task learned from many takes of one label: a probabilistic primitive over their joint
trajectories, the takes that disagree, plans conditioned on new starts and goals.

The modules, from the primitive up:

- :mod:`~demoreel.pipeline.task.promp` the ProMP: basis, learning with the full covariance over
  the joints, exact conditioning, sampling, likelihood
- :mod:`~demoreel.pipeline.task.align` the takes on one phase: time normalisation, DTW after it
- :mod:`~demoreel.pipeline.task.outliers` leave-one-out scores, the flag and its reason
- :mod:`~demoreel.pipeline.task.learn` a take's samples from its derived arrays, and the task
- :mod:`~demoreel.pipeline.task.plan` a query's poses, their IK, the conditioned plan and band
- :mod:`~demoreel.pipeline.task.evaluate` the held-out evaluation: ProMP against single-take DMPs
  and the noise-free truth

The archive run that feeds it takes is :mod:`demoreel.pipeline.archive.learn`; the file it is
kept in is :mod:`demoreel.pipeline.taskfile`.
"""

from demoreel.pipeline.task.evaluate import Evaluation, HeldOut, leave_one_out
from demoreel.pipeline.task.learn import TakeSamples, TaskStats, learn_task, take_samples
from demoreel.pipeline.task.plan import TaskPlan, Via, plan_task, with_plans
from demoreel.pipeline.task.promp import condition, learn, likelihood, mean_trajectory, sample, std_trajectory

__all__ = [
    "Evaluation",
    "HeldOut",
    "TakeSamples",
    "TaskPlan",
    "TaskStats",
    "Via",
    "condition",
    "learn",
    "learn_task",
    "leave_one_out",
    "likelihood",
    "mean_trajectory",
    "plan_task",
    "sample",
    "std_trajectory",
    "take_samples",
    "with_plans",
]
