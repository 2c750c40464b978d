"""The ``[dmp]`` stage: Dynamic Movement Primitives learned from a take's IK joints, plans for
new starts and goals, the thesis's experiments and the export Baxter plays.

The modules, from the primitive up:

- :mod:`~demoreel.pipeline.dmp.primitive` the DMP itself (Pastor et al. 2009 form): phase,
  basis, exact integration, the weights' least-squares fit, the basis count's choice
- :mod:`~demoreel.pipeline.dmp.learn` a demonstration from the IK stage's output, and its DMPs
- :mod:`~demoreel.pipeline.dmp.cartesian` the ``cartesian`` mode: new end poses on the
  demonstration's own schedule
- :mod:`~demoreel.pipeline.dmp.early_turn` how much of a plan's turn is done when its
  translation is (the thesis's Figure 5.17 as a number)
- :mod:`~demoreel.pipeline.dmp.plan` a query's endpoints, their IK, the trajectory, its
  limits and status
- :mod:`~demoreel.pipeline.dmp.stage` the stage: learn, plan the config's and recorded
  queries, add them to a take's derived arrays
- :mod:`~demoreel.pipeline.dmp.experiments` the thesis's queries, the early-turn study and the
  reachability boundary
- :mod:`~demoreel.pipeline.dmp.export` a plan as the CSV Baxter's trajectory playback reads
"""

from demoreel.pipeline.dmp.cartesian import learn_cartesian
from demoreel.pipeline.dmp.early_turn import EarlyTurn, early_turn
from demoreel.pipeline.dmp.experiments import ExperimentsReport, run_experiments
from demoreel.pipeline.dmp.export import baxter_csv, export_baxter_csv
from demoreel.pipeline.dmp.learn import Demonstration, DemonstrationError, DmpStats, joint_demonstration, learn_joints
from demoreel.pipeline.dmp.plan import Planner, PlanOutcome, plan_batch, planner_of
from demoreel.pipeline.dmp.primitive import Rollout, choose_basis_count, fit_weights, responses, rollout
from demoreel.pipeline.dmp.stage import (
    DmpStageStats,
    add_plans,
    derived_config,
    learn_take,
    recorded_queries,
    require_models,
    run_dmp,
)

__all__ = [
    "Demonstration",
    "DemonstrationError",
    "DmpStageStats",
    "DmpStats",
    "EarlyTurn",
    "ExperimentsReport",
    "PlanOutcome",
    "Planner",
    "Rollout",
    "add_plans",
    "baxter_csv",
    "choose_basis_count",
    "derived_config",
    "early_turn",
    "export_baxter_csv",
    "fit_weights",
    "joint_demonstration",
    "learn_cartesian",
    "learn_joints",
    "learn_take",
    "plan_batch",
    "planner_of",
    "recorded_queries",
    "require_models",
    "responses",
    "rollout",
    "run_dmp",
    "run_experiments",
]
