"""Quality reports: one self-contained HTML page per take or archive, opened in any browser.

The modules, from the numbers to the file:

- :mod:`~demoreel.replay.report.checks` the ``[report]`` thresholds, one :class:`Rule` each
- :mod:`~demoreel.replay.report.windows` bad windows and their runs, worst first
- :mod:`~demoreel.replay.report.plans` the DMP plans as the report shows them
- :mod:`~demoreel.replay.report.cache` a derived file's experiments, kept between reports
- :mod:`~demoreel.replay.report.take` :func:`take_report`: a take's :class:`TakeReport`
- :mod:`~demoreel.replay.report.rows` the report as table rows
- :mod:`~demoreel.replay.report.figures` the figures as plotly figure specs
- :mod:`~demoreel.replay.report.packing` how figure specs travel in the page
- :mod:`~demoreel.replay.report.assets` plotly.js, the page's style sheet and script
- :mod:`~demoreel.replay.report.page` the page as HTML
- :mod:`~demoreel.replay.report.write` :func:`write_report`, :func:`report_is_current`
- :mod:`~demoreel.replay.report.archive` :func:`archive_report`: an archive run's report
"""

from demoreel.replay.report.archive import ArchiveReport, archive_report
from demoreel.replay.report.checks import RULES, Check, Rule, checks
from demoreel.replay.report.plans import PlanInfo, PlanTrack, plan_infos, plan_tracks
from demoreel.replay.report.rows import plan_text, summary_rows, table_row
from demoreel.replay.report.take import TakeReport, failed_report, take_experiments, take_report
from demoreel.replay.report.windows import (
    BadRun,
    WindowProblem,
    bad_runs,
    inspect_command,
    view_command,
    window_problems,
)
from demoreel.replay.report.write import inputs_digest, read_section, report_is_current, write_report

__all__ = [
    "RULES",
    "ArchiveReport",
    "BadRun",
    "Check",
    "PlanInfo",
    "PlanTrack",
    "Rule",
    "TakeReport",
    "WindowProblem",
    "archive_report",
    "bad_runs",
    "checks",
    "failed_report",
    "inputs_digest",
    "inspect_command",
    "plan_infos",
    "plan_text",
    "plan_tracks",
    "read_section",
    "report_is_current",
    "summary_rows",
    "table_row",
    "take_experiments",
    "take_report",
    "view_command",
    "window_problems",
    "write_report",
]
