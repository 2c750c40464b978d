"""The report as one self-contained HTML file: plotly.js embedded once, no network at all.

A page holds one section per take (:func:`take_section`) and, for several takes, the archive
part before them (:func:`archive_part`: the takes flagged by the thresholds, worst first,
the distributions across takes and a sortable table of every take). Each section's figure
specs travel as one gzip-compressed, base64 JSON block that the page's own script inflates
(``DecompressionStream``) and draws with ``Plotly.newPlot`` when the figure comes near the
viewport, so a report of hundreds of takes opens as fast as one of a single take. A
Content-Security-Policy forbids every request the page could make: it works offline by
construction.

``window.demoreel.drawAll()`` (a promise) draws every figure at once; ``firstScreen`` resolves
when the figures in view at load are drawn, with the milliseconds since navigation started.
"""

from __future__ import annotations

import base64
import dataclasses
import datetime as dt
import functools
import gzip
import hashlib
import html
import json
import math
import shlex
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from demoreel import __version__
from demoreel.pipeline.clean.frames import TakeError
from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.derived.contents import PLAN_OK, PlanStatus
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.derived.provenance import code_version
from demoreel.replay.report.figures import Figure, Rounded, archive_distributions, raw_coordinates, take_figures
from demoreel.replay.report.figures import overview as figures_overview
from demoreel.replay.report.take import (
    TABLE_COLUMNS,
    TakeReport,
    failed_report,
    fmt,
    inspect_command,
    plan_tracks,
    summary_rows,
    table_row,
    take_experiments,
    take_report,
    view_command,
)
from demoreel.replay.take_view import load_view
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import REPORT_MARK, same_file, written_atomically

if TYPE_CHECKING:
    from demoreel.pipeline.dmp.experiments import ExperimentsReport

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
ASSETS = Path(__file__).parent / "assets"
# plotly.js's official "cartesian" partial bundle (scatter, bar, histogram, box, heatmap, ...),
# the same plotly.js version the pinned plotly package ships (assets/README.md says why).
PLOTLY_BUNDLE = ASSETS / "plotly-cartesian.min.js"


@functools.cache
def plotly_js() -> str:
    """The plotly.js bundle every report embeds, ready for an inline script."""
    return _script_text(PLOTLY_BUNDLE.read_text(encoding="utf-8"))


def plotly_js_version() -> str:
    """The version in the bundle's header, e.g. ``4.1.1``."""
    with open(PLOTLY_BUNDLE, encoding="utf-8") as f:  # its first line, not the 1.5 MB
        head = f.read(200)
    return head.split(" v", 1)[1].split()[0]


def _script_text(js: str) -> str:
    # an inline script ends at the first "</script": never let the text contain one
    return js.replace("</script", "<\\/script")


@dataclass(frozen=True)
class Section:
    """One take's part of a page: its report, its figures, and where its files are."""

    report: TakeReport
    figures: Sequence[Figure]


# Coordinates travel as the integer steps between consecutive values in units of their
# rounding (10^-e): {"e": 3, "d": [2393, 1, 1, 2, null, ...]}. A smooth series is then mostly
# small integers, which compress several times better than its decimals; the page's script
# (SCRIPT, `numbers`) turns them back into exactly the decimals the figures were built with.
_PACKED = ("x", "y")


def pack_numbers(vals: list) -> list | dict:
    """A list of numbers (None for a gap) as ``{"e": E, "d": steps}``: ``d[i]`` the value
    times 10^E minus the previous finite one's (None kept); E the fewest decimals that hold
    every value exactly (a :class:`~demoreel.replay.report.figures.Rounded` list says its own).
    Anything else (text, a list of fewer than 16, none finite, more than 6 decimals) is
    returned as it is."""
    if len(vals) < 16 or isinstance(vals[0], (str, bool)):  # a few numbers: not worth it
        return vals
    if isinstance(vals, Rounded) and 0 <= vals.decimals <= 6:  # the figures' own: rounded already
        a, decimals = vals.array, [vals.decimals]
    else:
        try:
            a, decimals = np.array(vals, np.float64), range(7)  # None becomes NaN
        except (TypeError, ValueError):  # text, markers' symbols
            return vals
    finite = np.isfinite(a)
    if not finite.any():
        return vals
    v = np.where(finite, a, 0.0)
    for e in decimals:
        scaled = np.round(v * 10.0**e)
        if (scaled / 10.0**e == v).all():
            break
    else:
        return vals
    if np.abs(scaled).max() >= 2**52:
        return vals
    if finite.all():
        ints = scaled.astype(np.int64)
        ints[1:] -= ints[:-1].copy()  # the steps (np.diff with prepend costs several times this)
        return {"e": e, "d": ints.tolist()}
    # a gap: each step is from the last finite value before it
    last = np.maximum.accumulate(np.where(finite, np.arange(len(a)), -1))
    before = np.concatenate([[-1], last[:-1]])
    steps = (scaled - np.where(before >= 0, scaled[np.maximum(before, 0)], 0.0)).astype(np.int64).tolist()
    for i in np.flatnonzero(~finite).tolist():
        steps[i] = None
    return {"e": e, "d": steps}


def unpack_numbers(packed: list | dict) -> list:
    """The list :func:`pack_numbers` packed (what the page's script does, in Python)."""
    if not isinstance(packed, dict):
        return packed
    out, acc, scale = [], 0, 10.0 ** packed["e"]
    for d in packed["d"]:
        if d is None:
            out.append(None)
        else:
            acc += d
            out.append(acc / scale)
    return out


def payload(figures: Sequence[Figure]) -> str:
    """The figure specs of one section as gzip-compressed JSON in base64 (what the page's
    script inflates), every trace's coordinates packed (:func:`pack_numbers`); the same
    figures give the same text."""
    specs = {}
    for f in figures:
        data = [
            {k: pack_numbers(v) if k in _PACKED and isinstance(v, list) else v for k, v in t.items()}
            for t in f.spec["data"]
        ]
        specs[f.key] = {**f.spec, "data": data}
    doc = json.dumps(specs, separators=(",", ":"), allow_nan=False)
    return base64.b64encode(gzip.compress(doc.encode(), compresslevel=6, mtime=0)).decode("ascii")


def payload_specs(text: str) -> dict[str, dict]:
    """The figure specs of a payload, unpacked (what the page's script draws)."""
    doc = json.loads(gzip.decompress(base64.b64decode(text)))
    for spec in doc.values():
        for t in spec["data"]:
            for k in _PACKED:
                if k in t:
                    t[k] = unpack_numbers(t[k])
    return doc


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


def _cm(v) -> str:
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
        measured = st is not None and math.isfinite(st.joint_mse_rad2)
        rows.append(
            [
                _e(p.name),
                _status_cell(st),
                _query(st),
                _n(st.joint_mse_rad2, ".4g", " rad²") if measured else "—",
                f"{_n(1000 * st.final_position_error_m, '.1f', ' mm')}, {_n(st.final_orientation_error_deg, '.2f', '°')}"
                if measured
                else "—",
                _n(st.max_joint_speed_rad_s, ".2f", " rad/s") if measured else "—",
                _n(st.translation_done_s, ".2f", " s") if measured else "—",
                _n(st.rho, ".2f") if measured else "—",
                _n(st.rho_relative, ".2f") if measured else "—",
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


def _cell(value, unit: str) -> str:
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


CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;max-width:1280px;padding:0 18px 40px;color:#222;background:#fff}
h1{font-size:22px;margin:18px 0 4px}h2{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}
h2 small{font-weight:normal;color:#666;font-size:14px}h3{font-size:15px;margin:18px 0 6px}
table{border-collapse:collapse;margin:6px 0 10px}td,th{border:1px solid #ddd;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f3f4f7}table.summary td:first-child{color:#555;white-space:nowrap}
table.sortable th{cursor:pointer;user-select:none;white-space:nowrap}table.sortable th[aria-sort=ascending]::after{content:" ▲"}
table.sortable th[aria-sort=descending]::after{content:" ▼"}table.sortable td{white-space:nowrap}
tr.flag td:first-child{border-left:4px solid #e6a700}tr.bad td:first-child{border-left:4px solid #d62728}
.scroll{overflow-x:auto}code{font:12px ui-monospace,Menlo,Consolas,monospace;background:#f6f6f6;padding:0 3px}
.error{color:#b00;font-weight:600}.ok{color:#2a7a2a}ul.flags{color:#9a5b00}.muted{color:#888}
figure.fig{margin:14px 0}figcaption{font-weight:600;margin-bottom:2px}
.plot{border:1px solid #eee;color:#999;display:flex;align-items:center;justify-content:center}
.plot[data-rendered]{display:block;color:inherit}p.meta{color:#666;margin:0}
"""

SCRIPT = """
(function () {
  "use strict";
  var payloads = new Map();
  function specs(id) {
    if (!payloads.has(id)) {
      var text = document.getElementById(id).textContent.trim();
      var bytes = Uint8Array.from(atob(text), function (c) { return c.charCodeAt(0); });
      var stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
      payloads.set(id, new Response(stream).text().then(JSON.parse).then(function (all) {
        Object.keys(all).forEach(function (key) { all[key].data.forEach(unpack); });
        return all;
      }));
    }
    return payloads.get(id);
  }
  function numbers(packed) {  // report_html.unpack_numbers
    var scale = Math.pow(10, packed.e), acc = 0;
    return packed.d.map(function (d) { if (d === null) { return null; } acc += d; return acc / scale; });
  }
  function unpack(trace) {
    ["x", "y"].forEach(function (k) {
      var v = trace[k];
      if (v && !Array.isArray(v) && typeof v === "object" && "d" in v) { trace[k] = numbers(v); }
    });
  }
  var config = {displaylogo: false, responsive: true};
  var drawn = new Map();
  function draw(el) {
    if (!drawn.has(el)) {
      drawn.set(el, specs(el.dataset.payload).then(function (all) {
        var spec = all[el.dataset.key];
        el.textContent = "";
        return Plotly.newPlot(el, spec.data, spec.layout, config);
      }).then(function () { el.dataset.rendered = "1"; }, function (err) {
        el.dataset.rendered = "error";
        console.error("figure " + el.id + " could not be drawn: " + err);
      }));
    }
    return drawn.get(el);
  }
  var plots = Array.prototype.slice.call(document.querySelectorAll(".plot[data-payload]"));
  var inView = plots.filter(function (el) { return el.getBoundingClientRect().top < window.innerHeight; });
  var observer = new IntersectionObserver(function (entries) {
    entries.forEach(function (e) { if (e.isIntersecting) { observer.unobserve(e.target); draw(e.target); } });
  }, {rootMargin: "800px 0px"});
  plots.forEach(function (el) { observer.observe(el); });
  window.demoreel = {
    plots: plots,
    drawAll: function () { return Promise.all(plots.map(draw)).then(function () { return performance.now(); }); },
    firstScreen: Promise.all(inView.map(draw)).then(function () { return performance.now(); })
  };
  function sortBy(th) {
    var table = th.closest("table"), body = table.tBodies[0], col = +th.dataset.col;
    var dir = th.getAttribute("aria-sort") === "ascending" ? "descending" : "ascending";
    var sign = dir === "ascending" ? 1 : -1, numeric = th.dataset.type === "num";
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v;
      if (x === "" || y === "") { return (x === "") - (y === ""); }
      var c = numeric ? parseFloat(x) - parseFloat(y) : x.localeCompare(y);
      return sign * c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
    table.querySelectorAll("th").forEach(function (h) { h.setAttribute("aria-sort", "none"); });
    th.setAttribute("aria-sort", dir);
  }
  document.querySelectorAll("table.sortable th[data-col]").forEach(function (th) {
    th.addEventListener("click", function () { sortBy(th); });
  });
})();
"""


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
            f"<title>{_e(title)}</title><style>{CSS}</style>",
            f"<script>{plotly_js()}</script></head><body>",
            f'<h1>{_e(title)}</h1><p class="meta">{meta}</p>',
            body,
            *scripts,
            f"<script>{_script_text(SCRIPT)}</script></body></html>\n",
        ]
    )


def render(sections: Sequence[Section], distributions: Figure | None, made_at: str, inputs: str = "") -> str:
    """The page of one take (its section alone) or of several (the archive part first);
    ``inputs`` is the digest of what it was made from (:func:`inputs_digest`)."""
    meta = (
        f"demoreel {_e(__version__)} · plotly.js {_e(plotly_js_version())} · made {_e(made_at)} · "
        "long series are shown as the min and max of bins (each figure says so)"
    )
    bodies, scripts = [], []
    if len(sections) == 1:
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


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``.NAME.tmp-PID`` beside ``path``, then rename it over ``path``;
    nothing is left behind on failure (:func:`~demoreel.schemas.outputs.written_atomically`)."""
    with written_atomically(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    return path


# ------------------------------------------------------------------------------ assembling


def read_section(
    take: Path,
    derived: Path | None,
    config: ReportConfig,
    max_points: int,
    *,
    experiments: ExperimentsReport | str | None = None,
    run_experiments: bool = False,
    error: str | None = None,
    overview: bool = False,
) -> Section:
    """One take's :class:`Section`, from its files. A take that cannot be read, a derived file
    that is missing, unreadable or made from another take: a report with its error (and,
    when the take itself reads, the raw coordinates).

    ``experiments``: the take's experiments report when the caller has it, or why they are
    not run; else, with ``run_experiments``, they are run on the derived file. ``error``: what
    the caller already knows went wrong with the take (an archive run's failed row): the
    section says so, with whatever its files still show. ``overview``: the figures of an
    archive's page, rounded to what they show (:func:`~demoreel.replay.report.figures.overview`).
    """
    derived = derived_path_for(take) if derived is None else derived
    view, read_error = None, None
    try:
        try:
            view = load_view(take, derived if derived.exists() else None, find_derived=False)
        except InputError as err:
            if same_file(err.path, take):
                raise
            read_error = str(err)  # the derived file is at fault: show what the take alone says
            view = load_view(take, None, find_derived=False)
        if view.derived is None and read_error is None:
            read_error = f"{derived}: no derived file (run `demoreel process {take}`)"
    except TakeError as err:
        return Section(failed_report(take, derived, error or str(InputError(take, err.where, err.what))), ())
    except InputError as err:
        return Section(failed_report(take, derived, error or str(err)), ())
    shown = figures_overview if overview else (lambda f: f)
    if read_error is not None:
        return Section(failed_report(take, derived, error or read_error), [shown(raw_coordinates(view, max_points))])
    tracks = plan_tracks(view)
    if view.derived.dmp_model is None:
        experiments = None
    elif experiments is None:
        experiments = take_experiments(view) if run_experiments else "not asked for"
    rep = take_report(view, config, tracks, experiments)
    if error is not None:
        rep = dataclasses.replace(rep, error=error)
    return Section(rep, [shown(f) for f in take_figures(view, tracks, max_points, config, rep.experiments)])


@functools.cache
def report_code_version() -> str:
    """What a report's content depends on besides its inputs: the code that makes derived
    files and summaries (:func:`~demoreel.pipeline.derived.provenance.code_version`), the replay
    package's sources and the plotly.js version."""
    h = hashlib.sha256(f"{code_version()}\0{plotly_js_version()}".encode())
    replay = Path(__file__).resolve().parents[1]
    for p in sorted(replay.glob("**/*.py")):
        h.update(p.relative_to(replay).as_posix().encode() + b"\0" + p.read_bytes())
    return h.hexdigest()[:16]


def _stat(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return "-"
    return f"{st.st_size}:{st.st_mtime_ns}"


def inputs_digest(
    takes: Sequence[tuple[Path, Path | None]], config: ReportConfig, errors: Mapping[Path, str] | None = None
) -> str:
    """The sha256 of everything a report of ``takes`` is made from: each take's and derived
    file's path, size and modification time (a take never changes; ``process`` and ``plan``
    rewrite a derived file), the known errors, the ``[report]`` config and
    :func:`report_code_version`. A report whose head holds the same digest is current."""
    errors = errors or {}
    h = hashlib.sha256(report_code_version().encode())
    h.update(json.dumps(dataclasses.asdict(config), sort_keys=True).encode())
    for take, derived in takes:
        take = Path(take)
        derived = derived_path_for(take) if derived is None else Path(derived)
        line = f"{take.resolve()}\0{_stat(take)}\0{derived.resolve()}\0{_stat(derived)}\0{errors.get(take, '')}\n"
        h.update(line.encode())
    return h.hexdigest()


def report_is_current(
    out: Path, takes: Sequence[tuple[Path, Path | None]], config: ReportConfig, errors: Mapping[Path, str] | None = None
) -> bool:
    """Whether ``out`` is a report made from exactly these inputs (:func:`inputs_digest`): its
    first kilobyte says so, so nothing else of it is read."""
    try:
        with open(out, "rb") as f:
            head = f.read(1024).decode("utf-8", "replace")
    except OSError:
        return False
    if REPORT_MARK not in head:
        return False
    return f'<meta name="{INPUTS_META}" content="{inputs_digest(takes, config, errors)}">' in head


def write_report(
    out: str | Path,
    takes: Sequence[tuple[Path, Path | None]],
    config: ReportConfig,
    *,
    on_take: Callable[[TakeReport], None] | None = None,
    experiments: Mapping[Path, ExperimentsReport] | None = None,
    errors: Mapping[Path, str] | None = None,
) -> list[TakeReport]:
    """Write the report of ``takes`` (take, derived file or None for the one beside it) to
    ``out``: one take's page, or an archive's (worst takes first) for several. Returns the
    reports in page order. The file is written under a temporary name, then renamed.

    ``experiments``: experiments reports the caller has, by take path (``demoreel demo`` ran
    them already); the other takes' are run when the report has at most ``[report]
    experiments_max_takes`` takes. ``errors``: by take path, why an archive run failed it.
    """
    max_points = config.max_points if len(takes) == 1 else config.archive_max_points
    run = len(takes) <= config.experiments_max_takes
    experiments, errors = experiments or {}, errors or {}
    not_run = (
        f"the report has {len(takes)} take{'s' if len(takes) != 1 else ''}, more than [report] "
        f"experiments_max_takes = {config.experiments_max_takes}"
    )
    sections = []
    for take, derived in takes:
        take = Path(take)
        s = read_section(
            take,
            None if derived is None else Path(derived),
            config,
            max_points,
            experiments=experiments.get(take, None if run else not_run),
            run_experiments=run,
            error=errors.get(take),
            overview=len(takes) > 1,
        )
        sections.append(s)
        if on_take:
            on_take(s.report)
    if len(sections) > 1:
        sections.sort(key=lambda s: s.report.rank())
    distributions = archive_distributions([s.report for s in sections]) if len(sections) > 1 else None
    made_at = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    inputs = inputs_digest(takes, config, errors)
    write_text_atomic(Path(out), render(sections, distributions, made_at, inputs))
    return [s.report for s in sections]
