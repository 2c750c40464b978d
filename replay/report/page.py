"""The report page as HTML: one section per take (:func:`take_section`) and, for several takes,
the archive part before them (:func:`archive_part`: the takes flagged by the thresholds, worst
first, the distributions across takes and a sortable table of every take).

Each section's figure specs travel as one gzip-compressed, base64 JSON block that the page's
own script (``assets/report.js``) inflates (``DecompressionStream``) and draws with
``Plotly.newPlot`` when the figure comes near the viewport, so a report of hundreds of takes
opens as fast as one of a single take. A Content-Security-Policy forbids every request the
page could make: it works offline by construction. ``window.demoreel.drawAll()`` (a promise)
draws every figure at once; ``firstScreen`` resolves when the figures in view at load are
drawn, with the milliseconds since navigation started.
"""

from __future__ import annotations

import html
import math
import shlex
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from demoreel.pipeline.contents import PLAN_OK, PlanStatus
from demoreel.pipeline.taskfile.contents import Task
from demoreel.replay.report.assets import css, page_script, plotly_js, plotly_js_version
from demoreel.replay.report.checks import fmt
from demoreel.replay.report.figures import Figure
from demoreel.replay.report.packing import payload
from demoreel.replay.report.rows import TABLE_COLUMNS, summary_rows, table_row
from demoreel.replay.report.take import TakeReport
from demoreel.replay.report.windows import inspect_command, view_command
from demoreel.schemas.outputs import REPORT_MARK
from demoreel.schemas.version import __version__

CSP = "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:; font-src data:"


# The head's record of what the report was made from (inputs_digest): a rerun with the same
# inputs need not write it again.
INPUTS_META = "demoreel-inputs"


# How the tests and bench/bench_report.py start Debian's headless Chromium on a report: nothing
# in the background reaches the network (plus a new, empty --user-data-dir each time).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
)


@dataclass(frozen=True)
class Section:
    """One take's part of a page: its report, its figures, and where its files are."""

    report: TakeReport
    figures: Sequence[Figure]


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _anchor(i: int) -> str:
    return f"take-{i}"


def _figure_html(fig: Figure, payload_id: str, dom_id: str) -> str:
    return (
        f'<figure class="fig"><figcaption>{_e(fig.title)}</figcaption>'
        f'<div class="plot" id="{dom_id}" data-payload="{payload_id}" data-key="{_e(fig.key)}" '
        f'style="height:{fig.height_px}px">drawn when scrolled into view…</div></figure>'
    )


def _table(head: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    th = "".join(f"<th>{_e(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{cls}"><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>'


# What the tables of a take's section mean: under each of them on a take's page, once before
# the take sections on an archive's.
RUNS_NOTE = (
    "Runs of consecutive windows past a <code>[report]</code> window threshold, the most (window, problem) pairs "
    "first; each command goes to the run's worst window."
)


PLANS_NOTE = (
    "The plans the derived file records (<code>process</code> plans <code>reproduce</code> and the config's "
    "queries, <code>demoreel plan</code> adds more) with their status and measures from "
    "<code>/dmp/plan/NAME/status</code>: joint MSE against the demonstration's IK joints, final error against the "
    "query's goal pose, t_T the time the translation is done, ρ the early-turn measure. Joint change: the largest "
    "|Δq| of the plan's first (last) waypoint against the first (last) IK solution; shift: its endpoint against the "
    "first (last) cleaned pose."
)


def _runs_html(rep: TakeReport, notes: bool = True) -> str:
    if rep.summary is None:
        return ""
    if not rep.runs:
        return "<h3>Worst windows</h3><p>No window crossed a <code>[report]</code> window threshold.</p>"
    rows = [
        [
            f"{r.start_s:.2f}–{r.end_s:.2f} s",
            f"{r.first_window}–{r.last_window}" if r.last_window != r.first_window else str(r.first_window),
            _e(r.what()),
            f"<code>{_e(inspect_command(rep.take, r.at_s, rep.derived))}</code>",
        ]
        for r in rep.runs
    ]
    view = f"<code>{_e(view_command(rep.take, rep.derived))}</code> shows the take in Rerun: seek to a run's time."
    return f"<h3>Worst windows</h3><p>{RUNS_NOTE + ' ' if notes else ''}{view}</p>" + _table(
        ["time", "windows", "what went wrong", "go there"], rows, "runs"
    )


def _cm(v: Sequence[float] | None) -> str:
    return "—" if v is None else " ".join(f"{100 * c:+.1f}" for c in v)


def _n(v: float | None, spec: str, unit: str = "") -> str:
    return "—" if v is None or not math.isfinite(v) else format(v, spec) + unit


def _status_cell(st: PlanStatus | None) -> str:
    """A plan's status, coloured, with why it is not ok."""
    if st is None:
        return '<span class="muted">no status</span>'
    cls = "ok" if st.status == PLAN_OK else "error"
    why = f"<br><small>{_e(st.detail)}</small>" if st.detail and st.status != PLAN_OK else ""
    return f'<span class="{cls}">{_e(st.status)}</span>{why}'


def _query(st: PlanStatus | None) -> str:
    if st is None:
        return "—"
    turn = f", goal turned {st.goal_rotate_deg:+g}° about {st.goal_rotate_axis}" if st.goal_rotate_deg else ""
    return _e(f"{st.mode} ({st.source}); start {_cm(st.start_offset_m)}, goal {_cm(st.goal_offset_m)} cm{turn}")


def _plans_html(rep: TakeReport, notes: bool = True) -> str:
    if not rep.plans:
        return ""
    rows = []
    for p in rep.plans:
        st = p.status
        measured = st if st is not None and math.isfinite(st.joint_mse_rad2) else None
        rows.append(
            [
                _e(p.name),
                _status_cell(st),
                _query(st),
                _n(measured.joint_mse_rad2, ".4g", " rad²") if measured else "—",
                f"{_n(1000 * measured.final_position_error_m, '.1f', ' mm')}, {_n(measured.final_orientation_error_deg, '.2f', '°')}"
                if measured
                else "—",
                _n(measured.max_joint_speed_rad_s, ".2f", " rad/s") if measured else "—",
                _n(measured.translation_done_s, ".2f", " s") if measured else "—",
                _n(measured.rho, ".2f") if measured else "—",
                _n(measured.rho_relative, ".2f") if measured else "—",
                f"{p.waypoints} over {p.duration_s:.2f} s from {p.start_s:.2f} s" if p.waypoints else "none",
                fmt(p.start_change_rad, "rad"),
                fmt(p.goal_change_rad, "rad"),
                _cm(p.start_shift_m),
                _cm(p.goal_shift_m),
                _e(p.endpoint_from or "—"),
            ]
        )
    head = [
        "plan",
        "status",
        "query (offsets cm x y z)",
        "joint MSE",
        "final error",
        "max joint speed",
        "t_T",
        "ρ",
        "ρ relative",
        "trajectory (waypoints)",
        "start Δq max",
        "goal Δq max",
        "start shift (cm x y z)",
        "goal shift (cm x y z)",
        "endpoint from",
    ]
    return (
        "<h3>DMP plans against the demonstration</h3>"
        + (f"<p>{PLANS_NOTE}</p>" if notes else "")
        + '<div class="scroll">'
        + _table(head, rows, "plans")
        + "</div>"
    )


def _mode_cell(st: PlanStatus) -> str:
    if not math.isfinite(st.joint_mse_rad2):
        return _status_cell(st)
    return (
        f"{_status_cell(st)} · ρ {_n(st.rho, '.2f')} / {_n(st.rho_relative, '.2f')} · "
        f"{_n(1000 * st.final_position_error_m, '.1f', ' mm')} {_n(st.final_orientation_error_deg, '.1f', '°')}"
    )


def _experiments_html(rep: TakeReport) -> str:
    ex = rep.experiments
    if ex is None:
        if not rep.experiments_note:
            return ""
        return (
            f"<h3>Experiments</h3><p>Not run: {_e(rep.experiments_note)}. "
            f"<code>{_e(f'demoreel experiments {shlex.quote(str(rep.derived))}')}</code> runs them.</p>"
        )
    valid = (
        ""
        if ex.measure_valid
        else " ρ_demo ≥ 0.3: on this take ρ does not measure the early turn (the reproduction's own orientation "
        "wanders before the turn); the goals use ρ relative, measured from each planner's reproduction."
    )
    intro = (
        f"<h3>Experiments: the thesis's generalisation queries, the early turn and the reachability boundary</h3>"
        f"<p>For {_e(ex.label or 'an unlabelled take')}, as <code>demoreel experiments</code> plans them from the "
        f"derived file (not stored in it): demonstrated turn about a {ex.demo_turn_deg:.1f}°; ρ_demo "
        f"{_n(ex.rho_demo, '.3f')} (cartesian reproduction {_n(ex.rho_demo_cartesian, '.3f')}).{_e(valid)} Each "
        "cell: status · ρ / ρ relative · final error.</p>"
    )
    rows = [[_e(e.description), _e(e.group), _mode_cell(e.joint), _mode_cell(e.cartesian)] for e in ex.experiments]
    rows.insert(0, ["reproduce", "", _mode_cell(ex.reproduce[0]), _mode_cell(ex.reproduce[1])])
    table = _table(["query", "group", "joint DMP (the thesis's)", "cartesian mode"], rows, "experiments")
    bounds = [
        [
            _e(b.direction),
            f"{100 * b.last_ok_m:.0f} cm",
            "none up to " + f"{100 * b.searched_m:.0f} cm"
            if b.first_failure is None
            else f"{_status_cell(b.first_failure)}",
        ]
        for b in ex.boundary
    ]
    out = intro + '<div class="scroll">' + table + "</div>"
    out += "<p>Reachability boundary: the start moved in 1 cm steps (joint mode).</p>"
    out += _table(["direction", "ok up to", "first failure"], bounds, "boundary")
    if ex.goals is not None:
        g = ex.goals
        out += (
            f"<p>Early-turn goals over the {g.queries} study queries in cartesian mode ({_e(g.measure)}): ρ "
            f"{g.rho}/{g.queries}, final error ≤ 1 cm and 2° {g.final_error}/{g.queries}, limits "
            f"{g.limits}/{g.queries}, velocity jumps ≤ 5% of the peak {g.continuity}/{g.queries}.</p>"
        )
    return out


def take_section(i: int, section: Section, notes: bool = True) -> tuple[str, str]:
    """The HTML of take ``i``'s section and its payload script; ``notes``: with what its
    tables mean (an archive's page says it once, :data:`RUNS_NOTE`, :data:`PLANS_NOTE`)."""
    rep = section.report
    pid = f"data-{i}"
    s = rep.summary
    sub = f"{s.facts.label or '—'} · {s.facts.subject}" if s else ""
    parts = [
        f'<section class="take" id="{_anchor(i)}"><h2>{_e(rep.name)} <small>{_e(sub)}</small></h2>',
        f'<p class="files">take <code>{_e(rep.take)}</code>'
        + (f", derived <code>{_e(rep.derived)}</code>" if rep.derived else "")
        + "</p>",
    ]
    if rep.error:
        parts.append(f'<p class="error">could not be read: {_e(rep.error)}</p>')
    if s is not None:
        flags = rep.flags
        parts.append(
            '<ul class="flags">' + "".join(f"<li>{_e(c.text())} <code>{_e(c.key)}</code></li>" for c in flags) + "</ul>"
            if flags
            else '<p class="ok">No take threshold crossed.</p>'
        )
        parts.append(_table(["", ""], [[_e(k), _e(v)] for k, v in summary_rows(rep)], "summary"))
        parts.append(_runs_html(rep, notes))
        parts.append(_plans_html(rep, notes))
        parts.append(_experiments_html(rep))
    parts += [_figure_html(f, pid, f"fig-{i}-{f.key}") for f in section.figures]
    parts.append("</section>")
    script = f'<script type="application/gzip+base64" id="{pid}">{payload(section.figures)}</script>'
    return "".join(parts), script


TASK_NOTE = (
    "A take's score is its log-likelihood under the model learned without it, given its own start and goal, in "
    "robust standard deviations from the takes' median; below minus <code>[task] outlier_z</code> it is an outlier "
    "and the model is learned without it. The reason names the joints furthest from the model and the part of the "
    "movement."
)


def task_section(i: int, task: Task, figures: Sequence[Figure]) -> tuple[str, str]:
    """The HTML of a task's section (``demoreel report TASK.task.mcap``) and its payload script:
    the model, the outliers with their reasons, every take's verdict, the plans, the figures."""
    m, p = task.model, task.model.promp
    pid = f"data-task-{i}"
    flagged = [t for t in task.takes if t.outlier]
    noise = " ".join(f"{1000 * math.sqrt(v):.0f}" for v in p.noise_var)
    summary = [
        ("label · IK tip", f"{m.label} · {m.tip}"),
        ("takes", f"{len(task.takes)}, {len(flagged)} outliers, learned from {sum(t.used for t in task.takes)}"),
        ("model", f"{p.basis_functions} basis functions per joint, full covariance over the {len(p.names)} joints; "
                  f"{m.alignment} alignment; {p.duration_s:.2f} s"),
        ("basis count", m.basis_reason),
        ("observation noise", f"{noise} mrad ({', '.join(n.removeprefix('right_') for n in p.names)})"),
        ("made", f"{task.provenance.get('made_at', '—')} by demoreel {task.provenance.get('code_version', '—')}"),
    ]  # fmt: skip
    parts = [
        f'<section class="task" id="task-{i}"><h2>Task {_e(m.label)} <small>{_e(task.path.name if task.path else "")}'
        "</small></h2>",
        _table(["", ""], [[_e(k), _e(v)] for k, v in summary], "summary"),
        "<h3>Outliers</h3>",
        '<ol class="flagged">'
        + "".join(f"<li>{_e(t.name)}: score {t.score:.1f}: {_e(t.reason)}</li>" for t in flagged)
        + "</ol>"
        if flagged
        else f'<p class="ok">None: every take scores above -{m.outlier_z:g}.</p>',
        f"<p>{TASK_NOTE}</p>",
    ]
    rows = [
        [_e(t.name), f"{t.score:.1f}", f"{t.log_likelihood:.3f}", '<span class="error">yes</span>' if t.outlier else "no",
         "yes" if t.used else "no", f"{t.duration_s:.2f} s", str(int((~t.measured).sum())), _e(t.reason or "—")]
        for t in sorted(task.takes, key=lambda t: t.score)
    ]  # fmt: skip
    head = ["take", "score", "log-likelihood per value", "outlier", "learned from", "duration", "filled in", "reason"]
    parts.append(
        "<h3>Every take, least likely first</h3>" + '<div class="scroll">' + _table(head, rows, "takes") + "</div>"
    )
    if task.plan_status:
        plan_rows = []
        for name, st in sorted(task.plan_status.items()):
            band = task.plan_bands.get(name)
            vias = "none" if band is None or not len(band.via_time_s) else "; ".join(
                f"{t:.2f} s: {_cm(v)} cm" for t, v in zip(band.via_time_s, band.via_offset_m, strict=True))  # fmt: skip
            measured = math.isfinite(st.final_position_error_m)
            plan_rows.append([
                _e(name), _status_cell(st), _query(st), _e(vias),
                f"{_n(1000 * st.final_position_error_m, '.1f', ' mm')}, {_n(st.final_orientation_error_deg, '.2f', '°')}"
                if measured else "—",
                _n(st.max_joint_speed_rad_s, ".2f", " rad/s") if measured else "—",
                _n(st.rho, ".2f") if measured else "—",
            ])  # fmt: skip
        parts.append(
            "<h3>Plans conditioned on new starts and goals</h3>"
            + _table(
                ["plan", "status", "query (offsets cm x y z)", "via-points", "final error", "max joint speed", "ρ"],
                plan_rows,
                "plans",
            )
        )
    parts += [_figure_html(f, pid, f"fig-task-{i}-{f.key}") for f in figures]
    parts.append("</section>")
    script = f'<script type="application/gzip+base64" id="{pid}">{payload(figures)}</script>'
    return "".join(parts), script


def _cell(value: Any, unit: str) -> str:
    if value is None:
        return '<td data-v="">—</td>'
    if unit == "text":
        return f'<td data-v="{_e(value)}">{_e(value)}</td>'
    if isinstance(value, bool):
        value = int(value)
    if unit == "count":
        text = str(value)
    elif unit == "m":
        text = f"{100 * value:.2f} cm"
    elif unit == "":
        text = f"{100 * value:.1f} %"
    elif unit == "num":
        text = f"{value:.3g}"
    else:
        text = f"{value:.3g} {unit}"
    return f'<td data-v="{value!r}">{_e(text)}</td>'


def archive_part(sections: Sequence[Section], distributions: Figure | None) -> tuple[str, str]:
    """The HTML before an archive's take sections: the flagged takes, worst first, the
    distributions across takes and the sortable table; and the distributions' payload script."""
    reps = [s.report for s in sections]
    errors = [i for i, r in enumerate(reps) if r.error]
    flagged = [i for i, r in enumerate(reps) if r.flags or r.error]
    parts = [
        f'<p class="counts">{len(reps)} takes: {len(reps) - len(errors)} read, {len(errors)} could not be read, '
        f"{len([i for i in flagged if not reps[i].error])} flagged by a threshold.</p>",
        '<h2 id="flagged">Flagged takes, worst first</h2>',
    ]
    if flagged:
        items = []
        for i in flagged:
            r = reps[i]
            what = f"could not be read: {r.error}" if r.error else "; ".join(c.text() for c in r.flags)
            items.append(f'<li><a href="#{_anchor(i)}">{_e(r.name)}</a>: {_e(what)}</li>')
        parts.append('<ol class="flagged">' + "".join(items) + "</ol>")
    else:
        parts.append("<p>None: every take is within every <code>[report]</code> threshold.</p>")
    script = ""
    if distributions is not None:
        parts.append("<h2>Distributions across takes</h2>" + _figure_html(distributions, "data-archive", "fig-archive"))
        script = f'<script type="application/gzip+base64" id="data-archive">{payload([distributions])}</script>'
    head = "".join(
        f'<th data-col="{c}" data-type="{"text" if unit == "text" else "num"}" aria-sort="none" title="sort">{_e(h)}</th>'
        for c, (h, _, unit) in enumerate((("take", "", "text"), *TABLE_COLUMNS, ("error", "", "text")))
    )
    rows = []
    for i, r in enumerate(reps):
        row = table_row(r)
        cells = [f'<td data-v="{_e(r.name)}"><a href="#{_anchor(i)}">{_e(r.name)}</a></td>']
        cells += [_cell(row[key], unit) for _, key, unit in TABLE_COLUMNS]
        cells.append(_cell(r.error, "text"))
        rows.append(f'<tr class="{"bad" if r.error else ("flag" if r.flags else "")}">' + "".join(cells) + "</tr>")
    parts.append(
        '<h2 id="all">Every take</h2><p>Click a column to sort (again to reverse); empty cells stay last.</p>'
        f'<div class="scroll"><table class="sortable" id="takes"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table></div>"
    )
    parts.append(
        f'<h2 id="reading">Reading a take\'s section</h2><p><b>Worst windows</b>: {RUNS_NOTE}</p>'
        f"<p><b>DMP plans</b>: {PLANS_NOTE}</p><p>An archive's figures are overviews: at most "
        "<code>[report] archive_max_points</code> points a series, values rounded to what a pixel shows; "
        "<code>demoreel report TAKE</code> gives a take's own page.</p>"
    )
    return "".join(parts), script


def page(title: str, meta: str, body: str, scripts: Sequence[str], inputs: str = "") -> str:
    """The whole file: head (generator mark, the digest of its inputs, CSP, styles), plotly.js
    once, body, payloads, script."""
    return "".join(
        [
            "<!DOCTYPE html>\n",
            f'<html lang="en"><head><meta charset="utf-8">{REPORT_MARK}',
            f'<meta name="{INPUTS_META}" content="{_e(inputs)}">',
            f'<meta http-equiv="Content-Security-Policy" content="{CSP}">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{_e(title)}</title><style>{css()}</style>",
            f"<script>{plotly_js()}</script></head><body>",
            f'<h1>{_e(title)}</h1><p class="meta">{meta}</p>',
            body,
            *scripts,
            f"<script>{page_script()}</script></body></html>\n",
        ]
    )


def render(
    sections: Sequence[Section],
    distributions: Figure | None,
    made_at: str,
    inputs: str = "",
    tasks: Sequence[tuple[Task, Sequence[Figure]]] = (),
) -> str:
    """The page of one take (its section alone) or of several (the archive part first), after
    the sections of ``tasks`` (each with its figures); ``inputs`` is the digest of what it was
    made from (:func:`inputs_digest`)."""
    meta = (
        f"demoreel {_e(__version__)} · plotly.js {_e(plotly_js_version())} · made {_e(made_at)} · "
        "long series are shown as the min and max of bins (each figure says so)"
    )
    bodies, scripts = [], []
    for i, (task, figures) in enumerate(tasks):
        body, script = task_section(i, task, figures)
        bodies.append(body)
        scripts.append(script)
    if not sections:
        title = "demoreel report: " + ", ".join(f"task {t.model.label}" for t, _ in tasks)
    elif len(sections) == 1:
        title = f"demoreel report: {sections[0].report.name}"
    else:
        title = f"demoreel report: {len(sections)} takes"
        body, script = archive_part(sections, distributions)
        bodies.append(body)
        scripts.append(script)
    for i, s in enumerate(sections):
        body, script = take_section(i, s, notes=len(sections) == 1)
        bodies.append(body)
        scripts.append(script)
    return page(title, meta, "".join(bodies), scripts, inputs)
