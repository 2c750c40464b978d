"""The report's figures as plotly figure specs (``{"data": [...], "layout": {...}}``).

Each function returns a :class:`Figure` whose ``spec`` plotly.js draws as it is (the page
embeds plotly.js once and calls ``Plotly.newPlot(div, spec.data, spec.layout)``). The specs
are built as plain dicts, not ``plotly.graph_objects`` (whose validation costs ~50 ms a
figure, more than reading a take); the tests check each spec with ``plotly.graph_objects``.
Long series are cut to at most ``max_points`` points for display: the minimum and maximum of
each of ``max_points / 2`` bins, so spikes stay visible, and the figure says so.

The thesis's figures for a take: raw coordinates (5.1, 5.9) with the discarded records
marked, the cleaned pose (5.5, 5.13), the histograms per window of the discarded fraction
(5.2, 5.10), of the max - min range (5.3, 5.11) and of the std (5.4, 5.12), and source
against planned joint trajectories (5.6-5.8, 5.14-5.17), each plan with its status; beside
them what it could not show: the hand orientation over time and against the truth with its
outlier windows and the kept records' spread, the spread's histogram, IK joint trajectories
against the limits, IK residuals, the IK's joint speeds against the velocity limits, the
planned endpoint paths against the demonstration's, and, when ``demoreel experiments`` ran,
the early-turn study (5.17 as a number).

The modules:

- :mod:`~demoreel.replay.report.figures.parts` what every figure is built of
- :mod:`~demoreel.replay.report.figures.clean` the cleaning's figures
- :mod:`~demoreel.replay.report.figures.ik` the IK stage's figures
- :mod:`~demoreel.replay.report.figures.dmp` the DMP stage's figures
- :mod:`~demoreel.replay.report.figures.take` a take's figures in order, and its overview
- :mod:`~demoreel.replay.report.figures.archive` the distributions across an archive's takes
- :mod:`~demoreel.replay.report.figures.task` a task's takes on its phase, scores and plans
"""

from demoreel.replay.report.figures.archive import archive_distributions
from demoreel.replay.report.figures.clean import (
    clean_pose,
    discarded_histogram,
    hand_orientation,
    raw_coordinates,
    spread_histogram,
    spread_histograms,
)
from demoreel.replay.report.figures.dmp import early_turn, endpoint_paths, plans_vs_source
from demoreel.replay.report.figures.ik import ik_joints, ik_residuals, ik_speed
from demoreel.replay.report.figures.parts import Figure, Rounded, decimate, downsample, truth_on_windows, values
from demoreel.replay.report.figures.take import overview, take_figures
from demoreel.replay.report.figures.task import task_figures, task_plans, task_scores, task_takes

__all__ = [
    "Figure",
    "Rounded",
    "archive_distributions",
    "clean_pose",
    "decimate",
    "discarded_histogram",
    "downsample",
    "early_turn",
    "endpoint_paths",
    "hand_orientation",
    "ik_joints",
    "ik_residuals",
    "ik_speed",
    "overview",
    "plans_vs_source",
    "raw_coordinates",
    "spread_histogram",
    "spread_histograms",
    "take_figures",
    "task_figures",
    "task_plans",
    "task_scores",
    "task_takes",
    "truth_on_windows",
    "values",
]
