"""``demoreel report``: the numbers come from the files, the figures are valid plotly specs, the
file is self-contained, bad input is refused; the pages are opened in a real headless Chromium."""

from __future__ import annotations

import base64
import dataclasses
import gzip
import json
import re
import shutil
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import plotly.offline
import pytest
from helpers.browser import CHROMEDRIVER, CHROMIUM, drawn_fraction, headless_chromium, open_page, page_problems
from helpers.cli import run_cli
from helpers.derived import make_take

from demoreel.pipeline.config import PipelineConfig, ReportConfig, config_from_dict, load_config
from demoreel.pipeline.derived.file import read_derived
from demoreel.pipeline.runner import process_takes
from demoreel.pipeline.summary import summarize
from demoreel.recorder.synthetic import write_synthetic
from demoreel.replay import report
from demoreel.replay.report import figures
from demoreel.replay.report.assets import PLOTLY_BUNDLE, plotly_js, plotly_js_version
from demoreel.replay.report.packing import pack_numbers, payload_specs, unpack_numbers
from demoreel.replay.report.page import PLANS_NOTE, RUNS_NOTE, render, take_section
from demoreel.replay.report.write import read_section
from demoreel.replay.take_view import derived_config, load_view
from demoreel.schemas.outputs import file_kind


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    """Two processed synthetic demonstrations, a take processed without a preset (its hand
    far outside Baxter's reach: most IK poses fail, steps over the velocity limits, outlier
    windows, a plan leaving a limit), a take with DMP plans, their statuses and failed IK poses
    (tests/helpers.make_derived), and a truncated take."""
    d = tmp_path_factory.mktemp("archive")
    for demo, seed in (("pick-place", 1), ("pour", 2)):
        write_synthetic(d / f"{demo}.mcap", demo, seed=seed, duration_s=8.0)
        process_takes([d / f"{demo}.mcap"], load_config(preset=demo))
    write_synthetic(d / "unplaced.mcap", "pick-place", seed=0, duration_s=8.0)
    process_takes([d / "unplaced.mcap"], load_config())
    make_take(d, "planned", seconds=12.0, statuses=True)
    good = (d / "pour.mcap").read_bytes()
    (d / "broken.mcap").write_bytes(good[: len(good) // 3])
    return d


def _payloads(text: str, unpack: bool = True) -> dict[str, dict]:
    """Every figure spec of a report page, by DOM id of its payload (its numbers unpacked as
    the page's script does, or as they travel)."""
    out = {}
    for pid, b64 in re.findall(r'<script type="application/gzip\+base64" id="([^"]+)">([^<]*)</script>', text):
        out[pid] = payload_specs(b64) if unpack else json.loads(gzip.decompress(base64.b64decode(b64)))
    return out


# ------------------------------------------------------------------------------ the numbers


@pytest.mark.slow
def test_a_take_report_is_the_files_numbers_and_flags_what_crosses_a_threshold(archive):
    view = load_view(archive / "planned.mcap")
    rep = report.take_report(view, ReportConfig())
    assert rep.summary == summarize(view.take, view.derived, derived_config(view.derived))
    # make_derived fails every 7th pose (index 3, 10, 17, 24) as unreachable
    st = view.derived.ik_status
    assert (~st.success).sum() == 4
    flagged = {c.key: c for c in rep.flags}
    assert flagged["max_ik_failed_fraction"].value == pytest.approx(4 / len(st))
    assert "max_discarded_fraction" not in flagged
    failed_runs = [r for r in rep.runs if any(p[0] == "IK failed: unreachable" for p in r.problems)]
    for window in np.flatnonzero(~st.success):  # each failed pose is in a run that says so
        assert any(r.first_window <= window <= r.last_window for r in failed_runs), window
    assert [r.at_s for r in failed_runs if r.first_window == r.last_window] == pytest.approx([5.25, 12.25])
    for r in rep.runs:
        assert report.inspect_command(rep.take, r.at_s) == f"demoreel inspect {rep.take} --at {r.at_s:.2f}"
    # loosening the threshold unflags it; checks follow the config
    loose = report.take_report(view, dataclasses.replace(ReportConfig(), max_ik_failed_fraction=0.5))
    assert "max_ik_failed_fraction" not in {c.key for c in loose.flags}


def test_the_plans_are_compared_with_the_demonstration(archive):
    view = load_view(archive / "planned.mcap")
    rep = report.take_report(view, ReportConfig())
    plans = {p.name: p for p in rep.plans}
    assert set(plans) == {"goal_left", "with_path", "far_right"}  # far_right: a status, no trajectory
    plans.pop("far_right")
    for p in plans.values():
        assert p.waypoints == 61 and p.duration_s == pytest.approx(6.0)
    assert plans["with_path"].endpoint_from == "path" and plans["goal_left"].endpoint_from == "forward kinematics"
    assert plans["goal_left"].start_s == pytest.approx(2.0) and plans["with_path"].start_s == 0.0
    # the stored path is forward kinematics + 10 cm up: its start is that far from FK's
    fk, stored = report.plan_tracks(view)["goal_left"], report.plan_tracks(view)["with_path"]
    assert np.allclose(stored.endpoint_m - fk.endpoint_m, [0, 0, 0.1], atol=1e-9)
    src = view.derived.ik_joint_states.position
    assert plans["with_path"].start_change_rad == pytest.approx(np.abs(stored.q_rad[0] - src[0]).max())


def test_orientation_and_velocity_checks_flag_takes_and_windows(archive):
    view = load_view(archive / "planned.mcap")  # outliers at windows 4, 13, 22; too fast into 5 and 16
    d = view.derived
    problems = {p.label: p for p in report.window_problems(d, ReportConfig())}
    outlier = problems["orientation outlier (filled from its neighbours)"]
    assert np.flatnonzero(outlier.mask).tolist() == [4, 13, 22]
    fast = problems["IK step over a velocity limit"]
    assert np.flatnonzero(fast.mask).tolist() == [5, 16] and fast.value[fast.mask].tolist() == [1.3, 1.3]
    assert fast.unit == "×" and not problems["orientation spread"].mask.any()  # spread 23-45 deg, limit 90
    spread = report.window_problems(d, dataclasses.replace(ReportConfig(), window_max_orientation_spread_deg=40.0))
    (sp,) = [p for p in spread if p.label == "orientation spread"]
    assert np.array_equal(sp.mask, d.windows.orientation_spread_deg > 40.0) and sp.mask.any()
    rep = report.take_report(view, ReportConfig())
    flags = {c.key: c for c in rep.flags}
    assert flags["max_orientation_outlier_fraction"].value == pytest.approx(3 / 25)
    run = next(r for r in rep.runs if r.first_window <= 16 <= r.last_window)
    assert "IK step over a velocity limit ×1 (worst 1.30×)" in run.what()
    # a real take processed without a preset: its hand out of reach, joints too fast, outliers
    unplaced = report.take_report(load_view(archive / "unplaced.mcap"), ReportConfig())
    s, flags = unplaced.summary, {c.key: c for c in unplaced.flags}
    assert flags["max_velocity_violations"].value == s.ik.steps_over_velocity_limit > 0
    assert flags["max_orientation_spread_deg"].value == s.orientation_spread_deg.p95 > 75.0
    assert flags["max_orientation_outlier_fraction"].value == pytest.approx(
        s.orientation_outlier_windows / (s.windows - s.windows_without_pose)
    )
    assert "IK steps over a velocity limit" in flags["max_velocity_violations"].text()
    rows = dict(report.summary_rows(unplaced))
    assert rows["IK joint speeds"].startswith(f"{s.ik.steps_over_velocity_limit} of {s.ik.poses - 1} steps over")
    assert f"fastest {s.ik.worst_joint} {s.ik.worst_joint_speed_rad_s:.2f} rad/s" in rows["IK joint speeds"]
    assert rows["hand orientation"].startswith(f"{s.orientation_outlier_windows} outlier windows of ")
    acc = s.accuracy
    assert (
        f"largest orientation step between poses {acc.max_orientation_step_deg:.1f} deg"
        in rows["accuracy against ground truth"]
    )
    excess = {c.key: c for c in unplaced.checks}["max_orientation_step_excess_deg"]
    assert excess.value == acc.max_orientation_step_excess_deg and not excess.flagged
    # the preset's takes cross none of these
    for name in ("pick-place", "pour"):
        keys = {c.key for c in report.take_report(load_view(archive / f"{name}.mcap"), ReportConfig()).flags}
        assert not keys & {"max_velocity_violations", "max_orientation_spread_deg", "max_orientation_outlier_fraction"}


def test_dmp_plans_are_reported_with_their_statuses(archive):
    view = load_view(archive / "pour.mcap")
    d = view.derived
    rep = report.take_report(view, ReportConfig())
    dmp = rep.summary.dmp
    assert {p.name for p in rep.plans} == set(d.dmp_plan_status) == set(dmp.plans)
    for p in rep.plans:
        assert p.status == d.dmp_plan_status[p.name] and p.waypoints == len(d.dmp_plans[p.name].positions)
    rows = dict(report.summary_rows(rep))
    assert rows["DMP"].startswith(f"{dmp.basis_functions} basis functions per joint ({dmp.basis_reason})")
    assert f"reproduction MSE {dmp.reproduction_mse_rad2:.4g} rad²" in rows["DMP"]
    for name, st in d.dmp_plan_status.items():
        assert f"{name} {report.plan_text(st)}" in rows["DMP plans"]
    checks = {c.key: c for c in rep.checks}
    assert checks["max_reproduction_mse_rad2"].value == dmp.reproduction_mse_rad2
    assert checks["max_plans_not_ok"].value == len(dmp.plans) - dmp.plans_ok
    strict = report.take_report(view, dataclasses.replace(ReportConfig(), max_reproduction_mse_rad2=0.0))
    assert "max_reproduction_mse_rad2" in {c.key for c in strict.flags}
    # the take without a preset: its reproduction leaves a velocity limit
    unplaced = report.take_report(load_view(archive / "unplaced.mcap"), ReportConfig())
    (bad,) = [p for p in unplaced.plans if not p.ok]
    assert bad.status.status == "limits-violated" and {c.key: c for c in unplaced.flags}["max_plans_not_ok"].value == 1
    # a plan whose IK failed has a status and no trajectory; without a DMP model nothing is flagged
    planned = report.take_report(load_view(archive / "planned.mcap"), ReportConfig())
    far = next(p for p in planned.plans if p.name == "far_right")
    assert far.status.status == "ik-failed" and far.waypoints == 0 and far.start_shift_m is None
    assert "max_plans_not_ok" not in {c.key for c in planned.flags}


@pytest.mark.slow
def test_the_experiments_run_for_one_take_and_not_for_an_archive(archive):
    from demoreel.pipeline.dmp.experiments import run_experiments
    from demoreel.pipeline.dmp.stage import derived_config as made_with

    view = load_view(archive / "pour.mcap")
    section = read_section(archive / "pour.mcap", None, ReportConfig(), 2000, run_experiments=True)
    ex = section.report.experiments
    assert ex.to_json() == run_experiments(view.derived, made_with(view.derived)).to_json()
    (fig,) = [f for f in section.figures if f.key == "early-turn"]
    measure = "rho" if ex.measure_valid else "rho_relative"
    study = [e for e in ex.experiments if e.group == "end turn" and e.start_offset_m == (0.0, 0.0, 0.0)]
    joint = next(t for t in fig.spec["data"] if t["name"] == "joint")
    assert joint["x"] == [e.end_turn_deg for e in study]
    assert joint["y"] == pytest.approx([getattr(e.joint, measure) for e in study], abs=1e-3)
    html = take_section(0, section)[0]
    assert "Experiments: the thesis's generalisation queries" in html
    assert html.count("<tr>") >= len(ex.experiments) + len(ex.boundary)
    # more takes than [report] experiments_max_takes: not run, and the section says so
    cfg = ReportConfig()
    other = read_section(archive / "pour.mcap", None, cfg, 300)
    assert other.report.experiments is None and other.report.experiments_note == "not asked for"
    assert "early-turn" not in {f.key for f in other.figures}
    assert "demoreel experiments" in take_section(0, other)[0]
    # a take without a DMP model has no experiments and no note
    planned = read_section(archive / "planned.mcap", None, cfg, 300, run_experiments=True)
    assert planned.report.experiments is None and planned.report.experiments_note == ""


def test_windows_past_a_threshold_make_runs_ranked_by_their_problems(archive):
    view = load_view(archive / "pour.mcap")
    d = view.derived
    cfg = dataclasses.replace(ReportConfig(), window_max_range_m=0.04)
    problems = report.window_problems(d, cfg)
    by = {p.label: p for p in problems}
    assert np.array_equal(by["wrist range x"].mask, d.windows.range_m[:, 0, 0] > 0.04)
    assert np.array_equal(by["no pose"].mask, ~d.windows.has_pose & (d.windows.records_in > 0))
    runs = report.bad_runs(view, problems, 1000)
    per_window = np.stack([p.mask for p in problems]).sum(axis=0)
    assert sum(r.score for r in runs) == per_window.sum()
    assert [r.score for r in runs] == sorted((r.score for r in runs), reverse=True)
    for r in runs:  # a run is consecutive bad windows bounded by good ones
        k = np.arange(r.first_window, r.last_window + 1)
        assert (per_window[k] > 0).all()
        assert r.first_window == 0 or per_window[r.first_window - 1] == 0
    assert len(report.bad_runs(view, problems, 2)) == min(2, len(runs))


# ---------------------------------------------------------------------------- the figures


def test_every_figure_is_a_valid_plotly_figure_drawn_from_the_derived_file(archive):
    view = load_view(archive / "pour.mcap")
    figs = {f.key: f for f in figures.take_figures(view, report.plan_tracks(view), 2000)}
    assert list(figs) == [
        "raw",
        "pose",
        "hist-discarded",
        "hist-range",
        "hist-std",
        "orientation",
        "hist-spread",
        "ik-joints",
        "ik-residuals",
        "ik-speed",
        "plans",  # the [dmp] stage planned the pour preset's queries (Figures 5.6-5.8, 5.14-5.17)
        "endpoints",
    ]
    for f in figs.values():
        go.Figure(f.spec)  # plotly's own schema check: raises on any unknown property
    h = view.derived.histograms
    assert figs["hist-discarded"].spec["data"][0]["y"] == h["discarded_fraction"].counts.tolist()
    bars = {(t["name"], t["xaxis"]): t["y"] for t in figs["hist-range"].spec["data"]}
    assert bars[("thumb", "x3")] == h["range/thumb/z"].counts.tolist()
    # the cleaned pose figure shows /clean/pose on the window grid, gaps where there is none
    px = figs["pose"].spec["data"][0]["y"]
    assert sum(v is not None for v in px) == len(view.derived.pose)
    assert np.allclose([v for v in px if v is not None], view.derived.pose.position[:, 0], atol=5e-4)
    assert figs["hist-spread"].spec["data"][0]["y"] == h["orientation_spread"].counts.tolist()
    # the orientation figure's last row is /clean/windows' spread, the threshold dashed on it
    spread = figs["orientation"].spec["data"][-1]
    assert spread["name"] == "kept records' spread" and spread["yaxis"] == "y4"
    assert np.allclose(
        np.array(spread["y"], dtype=float), view.derived.windows.orientation_spread_deg, atol=0.05, equal_nan=True
    )
    assert figs["orientation"].spec["layout"]["shapes"][0]["y0"] == ReportConfig().window_max_orientation_spread_deg
    # the IK speed figure is /ik/status's ratio per step, the limit 1 dashed
    st = view.derived.ik_status
    speed = figs["ik-speed"].spec
    assert speed["data"][0]["y"] == pytest.approx(st.max_speed_ratio[1:].tolist(), abs=1e-3)
    assert speed["data"][0]["text"] == list(st.fastest_joint[1:]) and len(speed["data"]) == 1  # none over
    assert speed["layout"]["shapes"][0]["y0"] == 1.0
    # every plan is labelled with its status
    labels = {t["name"] for t in figs["plans"].spec["data"] if t.get("showlegend")}
    assert {f"plan {n} ({p.mode}, {p.status})" for n, p in view.derived.dmp_plan_status.items()} <= labels

    planned = load_view(archive / "planned.mcap")
    more = {f.key: f for f in figures.take_figures(planned, report.plan_tracks(planned), 2000)}
    assert {"plans", "endpoints", "ik-speed"} <= set(more)
    outliers = more["orientation"].spec["data"][-1]  # outlier windows marked where the cleaning flagged them
    assert outliers["name"].startswith("outlier window") and outliers["x"] == [2.25, 6.75, 11.25]
    over = more["ik-speed"].spec["data"][1]
    assert over["x"] == [2.75, 8.25] and over["y"] == [1.3, 1.3] and over["text"] == ["right_w1", "right_w1"]
    # with_path leaves right_s0's limit 3 s into the plan (which starts with the take): a cross there
    cross = next(t for t in more["plans"].spec["data"] if t["name"] == "with_path: position limit left")
    assert cross["x"] == [3.0] and cross["yaxis"] == "y"
    notes = " ".join(a["text"] for a in more["plans"].spec["layout"]["annotations"])
    assert "no trajectory: far_right ik-failed" in notes


def test_long_series_are_cut_to_min_and_max_per_bin_and_the_figure_says_so(archive):
    t = np.linspace(0.0, 100.0, 10_001)
    y = np.sin(t)[:, None] * np.array([1.0, 2.0])
    y[5_000, 0] = 9.0  # a one-sample spike survives
    y[7_000:7_010, 1] = np.nan
    ts, ys, note = figures.downsample(t, y, 400)
    assert len(ts) == len(ys) == 400 and "200 bins of 10,001 points" in note
    assert np.nanmax(ys[:, 0]) == 9.0 and np.nanmin(ys[:, 1]) == pytest.approx(-2.0, abs=1e-3)
    assert figures.downsample(t[:300], y[:300], 400)[2] == ""
    view = load_view(archive / "pour.mcap")
    raw = figures.raw_coordinates(view, 100)
    assert all(len(tr["x"]) <= 100 for tr in raw.spec["data"])
    assert any("shown: min and max of 50 bins" in a["text"] for a in raw.spec["layout"]["annotations"])


def test_the_embedded_plotly_js_is_the_pinned_plotly_version_and_draws_every_trace_type_used(archive):
    assert plotly_js_version() == plotly.offline.get_plotlyjs_version()
    head = PLOTLY_BUNDLE.read_text()[:300]
    assert "(cartesian - minified)" in head
    bundle = plotly_js()
    pages = [
        render([read_section(archive / n, None, ReportConfig(), 2000)], None, "now")
        for n in ("pour.mcap", "planned.mcap")
    ]
    used = {t["type"] for page in pages for spec in _payloads(page).values() for f in spec.values() for t in f["data"]}
    assert used <= {"scatter", "bar", "histogram"}
    for trace in used:  # the bundle registers these modules by name
        assert f'moduleType:"trace",name:"{trace}"' in bundle


def test_numbers_travel_as_integer_steps_and_come_back_exactly():
    rng = np.random.default_rng(3)
    series = np.cumsum(rng.normal(size=400)) * 0.01
    series[[0, 7, 8, 399]] = np.nan  # gaps, at the ends too
    for vals in (figures.values(series, 3), list(figures.values(series, 2)), figures.values(series * 1e4, 0)):
        packed = pack_numbers(vals)
        assert set(packed) == {"e", "d"} and unpack_numbers(packed) == list(vals)
        assert len(json.dumps(packed)) < 0.7 * len(json.dumps(vals))  # small integers: shorter, and they compress
    assert pack_numbers(figures.values(series, 3))["e"] == 3
    for left in (["a"] * 20, [1.0, 2.0], [None] * 20, [0.1234567] * 20):  # text, short, empty, 7 decimals
        assert pack_numbers(left) == left


def test_an_archive_page_rounds_its_figures_to_what_they_show(archive):
    view = load_view(archive / "pour.mcap")
    tracks = report.plan_tracks(view)
    figs = {f.key: f for f in figures.take_figures(view, tracks, 300)}
    plans = figures.overview(figs["plans"])
    # joints drawn over their limits in 110 px rows: to 0.01 rad, and within 0.005 rad of the full figure's
    for full, shown in zip(figs["plans"].spec["data"], plans.spec["data"], strict=True):
        if full["type"] == "scatter" and len(full["y"]) > 20:
            assert all(v is None or round(v, 2) == v for v in shown["y"])
            assert np.nanmax(np.abs(np.array(full["y"], float) - np.array(shown["y"], float))) <= 0.005 + 1e-12
            assert shown["x"] == full["x"]  # time to 0.01 s already: never more finely
    residuals = figures.overview(figs["ik-residuals"])  # log axes are left alone
    assert [t["y"] for t in residuals.spec["data"]] == [t["y"] for t in figs["ik-residuals"].spec["data"]]
    bars = figures.overview(figs["hist-range"])
    assert bars.spec["data"] == figs["hist-range"].spec["data"]
    for f in figs.values():
        go.Figure(figures.overview(f).spec)
    # an archive's sections are overviews, a take's own page is not
    one = read_section(archive / "pour.mcap", None, ReportConfig(), 300)
    many = read_section(archive / "pour.mcap", None, ReportConfig(), 300, overview=True)
    key = lambda s: next(f for f in s.figures if f.key == "plans").spec["data"][8]["y"]
    assert key(one) == figs["plans"].spec["data"][8]["y"] and key(many) == plans.spec["data"][8]["y"]


def test_plans_and_paths_are_decimated_not_binned():
    t = np.linspace(0.0, 60.0, 6001)
    y = np.column_stack([np.sin(t), np.cos(t)])
    ts, ys, note = figures.decimate(t, y, 150)
    assert note == "shown: one in 41 of 6,001 samples" and len(ts) <= 150
    assert ts[-1] == 60.0 and np.array_equal(ys, y[np.searchsorted(t, ts)])  # real samples, the last kept
    assert figures.decimate(t[:100], y[:100], 150)[2] == ""


# ------------------------------------------------------------------------------- the files


@pytest.mark.slow
def test_one_take_report_is_one_self_contained_file(archive, tmp_path):
    out = tmp_path / "pour.html"
    proc = run_cli("report", archive / "pour.mcap", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}: 1 take, ") and proc.stderr == ""
    text = out.read_text()
    assert file_kind(out) == "report"
    assert text.count("plotly.js (cartesian - minified) v") == 1  # embedded once
    ours = text.replace(plotly_js(), "")  # plotly.js holds its own (unused) links
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", ours) and "<link" not in ours
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    specs = _payloads(text)["data-0"]
    assert set(specs) >= {"raw", "pose", "hist-discarded", "hist-range", "hist-std", "ik-joints", "ik-speed"}
    # one take: its experiments were run ([report] experiments_max_takes = 1)
    assert "early-turn" in specs and "Experiments: the thesis's generalisation queries" in text
    # the summary, the flags and the worst windows with their commands are on the page
    assert "Worst windows" in text and f"demoreel inspect {archive / 'pour.mcap'} --at " in text
    # a rerun replaces its own report, never anything else; nothing temporary is left
    again = run_cli("report", archive / "pour.mcap", "-o", out)
    assert again.returncode == 0 and sorted(p.name for p in tmp_path.iterdir()) == ["pour.html"]


@pytest.mark.slow
def test_an_archive_report_lists_every_take_worst_first_and_exits_1_for_an_unreadable_one(archive, tmp_path):
    out = tmp_path / "archive.html"
    proc = run_cli("report", archive, "-o", out)
    assert proc.returncode == 1
    (err,) = proc.stderr.strip().splitlines()
    assert err.startswith(f"demoreel: {archive / 'broken.mcap'}:") and "truncated or corrupt" in err
    assert "5 takes, " in proc.stdout and "1 could not be read" in proc.stdout
    text = out.read_text()
    order = re.findall(r'<section class="take" id="take-\d+"><h2>([^ <]+)', text)
    # unreadable first, then 7 flags, 3 (one past a threshold of 0), 3 (at most 1.35x past), unflagged last
    assert order == ["broken", "unplaced", "planned", "pour", "pick-place"]
    flagged = re.search(r'<ol class="flagged">(.*?)</ol>', text).group(1)
    assert flagged.index("broken") < flagged.index("unplaced") < flagged.index("planned") < flagged.index("pour")
    assert "IK poses failed 16.0 % &gt; 0.0 %" in flagged and "pick-place" not in flagged
    assert "IK steps over a velocity limit 3 &gt; 0" in flagged and "DMP plans not ok 1 &gt; 0" in flagged
    rows = re.findall(r'<tr class="[^"]*"><td data-v="([^"]+)">', text)
    assert rows == order
    assert text.count("plotly.js (cartesian - minified) v") == 1
    assert "distributions" in _payloads(text)["data-archive"]
    # what the tables mean is said once, not per take
    assert text.count(RUNS_NOTE) == 1 and text.count(PLANS_NOTE) == 1
    # an archive: its takes' experiments were not run, and their sections say why
    assert "the report has 5 takes, more than [report] experiments_max_takes = 1" in text
    assert not any("early-turn" in specs for specs in _payloads(text).values())
    # the same takes named by a quoted glob and by a derived file give the same takes
    glob_out = tmp_path / "glob.html"
    proc = run_cli("report", str(archive / "p*.mcap"), archive / "pour.derived.mcap", "-o", glob_out)
    assert proc.returncode == 0 and "3 takes" in proc.stdout, proc.stderr


@pytest.mark.slow
def test_thresholds_come_from_the_config_file(archive, tmp_path):
    cfg = tmp_path / "strict.toml"
    cfg.write_text("[report]\nmax_discarded_fraction = 0.01\nmin_tracked_fraction = 0.99\nexperiments_max_takes = 0\n")
    out = tmp_path / "strict.html"
    proc = run_cli("report", archive / "pour.mcap", "-o", out, "--config", cfg)
    assert proc.returncode == 0 and ", 1 flagged," in proc.stdout
    text = out.read_text()
    assert "max_discarded_fraction" in text and "min_tracked_fraction" in text
    assert "the report has 1 take, more than [report] experiments_max_takes = 0" in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[report]\nmax_gap_s = -1\n")
    proc = run_cli("report", archive / "pour.mcap", "-o", tmp_path / "x.html", "--config", bad)
    assert proc.returncode == 2 and ":report.max_gap_s: must be in [0, 3600]" in proc.stderr


def test_report_keys_are_not_part_of_the_provenance():
    strict = config_from_dict({"report": {"max_gap_s": 0.1, "worst_windows": 3}})
    assert strict.report.max_gap_s == 0.1
    assert strict.to_json() == PipelineConfig().to_json() and strict.sha256() == PipelineConfig().sha256()
    assert '"report"' not in PipelineConfig().to_json()


@pytest.mark.parametrize(
    "args, where, what",
    [
        (["missing.mcap"], "missing.mcap", "no such file"),
        (["nothing-*.mcap"], "nothing-*.mcap", "matches no file"),
        (["pour.mcap", "-o", "pour.mcap"], "pour.mcap", "overwrite the input"),
        (["pour.mcap", "-o", "pick-place.mcap"], "pick-place.mcap", "a take is never overwritten"),
        (["pour.mcap", "-o", "pour.derived.mcap"], "pour.derived.mcap", "overwrite the input"),
        (["pour.mcap", "-o", "notes.html"], "notes.html", "is not a report file"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2_and_change_nothing(archive, tmp_path, args, where, what):
    work = tmp_path / "w"
    shutil.copytree(archive, work)
    (work / "notes.html").write_text("<!DOCTYPE html><p>my notes</p>")
    before = {p.name: p.read_bytes() for p in work.iterdir()}
    if "-o" not in args:
        args = [*args, "-o", "r.html"]
    proc = run_cli("report", *args, cwd=work)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"demoreel: {where}") and what in line
    assert {p.name: p.read_bytes() for p in work.iterdir()} == before


def test_a_missing_or_foreign_derived_file_is_the_takes_error_with_its_raw_coordinates(archive, tmp_path):
    shutil.copy(archive / "pour.mcap", tmp_path / "pour.mcap")
    s = read_section(tmp_path / "pour.mcap", None, ReportConfig(), 500)
    assert s.report.error.endswith("no derived file (run `demoreel process " + str(tmp_path / "pour.mcap") + "`)")
    assert [f.key for f in s.figures] == ["raw"]
    shutil.copy(archive / "pick-place.derived.mcap", tmp_path / "pour.derived.mcap")  # another take's
    s = read_section(tmp_path / "pour.mcap", None, ReportConfig(), 500)
    assert "provenance: made from pick-place.mcap" in s.report.error and s.report.summary is None
    assert read_derived(tmp_path / "pour.derived.mcap").provenance["input"] == "pick-place.mcap"


# ----------------------------------------------------------------------- in a real browser

needs_chromium = pytest.mark.skipif(
    not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
    reason="Debian chromium and chromium-driver (bash .ci/install --test)",
)


def _check_every_figure_drawn(driver, artifacts: Path, name: str) -> list[float]:
    """Draw every figure, screenshot each one into artifacts/, and return their drawn fractions."""
    n = driver.execute_async_script("window.demoreel.drawAll().then(() => arguments[0](window.demoreel.plots.length))")
    plots = driver.find_elements("css selector", ".plot[data-payload]")
    assert n == len(plots) > 0
    fractions = []
    for el in plots:
        assert el.get_attribute("data-rendered") == "1", el.get_attribute("id")
        assert el.find_elements("css selector", ".main-svg"), el.get_attribute("id")  # plotly drew, not a placeholder
        driver.execute_script("arguments[0].scrollIntoView()", el)
        png = el.screenshot_as_png
        (artifacts / f"{name}-{el.get_attribute('id')}.png").write_bytes(png)
        fractions.append(drawn_fraction(png))
    return fractions


@pytest.mark.slow
@needs_chromium
def test_each_plan_has_its_own_style_and_the_limits_one_no_plan_uses(archive):
    from demoreel.replay.report.figures.parts import LIMIT_COLOUR, LIMIT_DASH, plan_style

    view = load_view(archive / "planned.mcap")
    tracks = report.plan_tracks(view)
    assert len(tracks) >= 2
    for fig in (figures.plans_vs_source(view, tracks, 2000), figures.endpoint_paths(view, tracks, 2000)):
        styles = {}
        for t in fig.spec["data"]:
            if t.get("mode") == "lines" and t["name"] not in ("source (IK)", "demonstration"):
                styles.setdefault(t["legendgroup"], set()).add((t["line"]["color"], t["line"].get("dash", "solid")))
        assert len(styles) == len(tracks) and all(len(v) == 1 for v in styles.values()), styles
        pairs = [next(iter(v)) for v in styles.values()]
        assert len(set(pairs)) == len(pairs) and (LIMIT_COLOUR, LIMIT_DASH) not in pairs, pairs
    limits = figures.plans_vs_source(view, tracks, 2000).spec["layout"]["shapes"]
    assert limits and all((sh["line"]["color"], sh["line"]["dash"]) == (LIMIT_COLOUR, LIMIT_DASH) for sh in limits)
    assert len({plan_style(n) for n in range(40)}) == 40  # 40 plans before a style repeats


def test_one_take_report_renders_every_figure_in_headless_chromium(archive, tmp_path, artifacts):
    out = artifacts / "report-planned.html"
    out.unlink(missing_ok=True)
    assert run_cli("report", archive / "planned.mcap", "-o", out).returncode == 0
    with headless_chromium(tmp_path / "profile") as driver:
        open_page(driver, out)
        opened_ms = driver.execute_async_script("window.demoreel.firstScreen.then(arguments[0])")
        fractions = _check_every_figure_drawn(driver, artifacts, "planned")
        driver.save_screenshot(str(artifacts / "report-planned.png"))
        # the page's script unpacked every coordinate to the figures' own numbers
        specs = _payloads(out.read_text())["data-0"]
        for key in ("raw", "plans", "orientation"):
            drawn = driver.execute_script(
                "return document.getElementById(arguments[0]).data.map(t => [t.x, t.y])", f"fig-0-{key}"
            )
            assert drawn == [[t.get("x"), t.get("y")] for t in specs[key]["data"]], key
        # the discarded records as plotly.js drew them: every mark on its rule's row (a trace
        # given y0 and dy 0 had its marks climb off the axis, dy 0 being read as unset)
        marks = driver.execute_script(
            "return document.getElementById('fig-0-raw')._fullData"
            ".filter(t => t.mode === 'markers').map(t => [t.name, t.y.length, t.x.length, Array.from(new Set(t.y))])"
        )
        rules = ("cosine rule", "undefined", "tracking state")  # top to bottom: rows 0, 1, 2
        assert marks and sum(n for _, n, _, _ in marks) > 0, marks
        for name, n, nx, ys in marks:
            row = next(i for i, rule in enumerate(rules) if f"discarded: {rule}" in name)
            assert n == nx and ys == [row], (name, n, nx, ys)
        assert page_problems(driver, out) == []
    assert min(fractions) > 0.02, fractions  # a blank element is ~0, the placeholder text and border ~0.01
    print(f"one take's report: first screen drawn {opened_ms:.0f} ms after navigation started")


@pytest.mark.slow
@needs_chromium
def test_an_archive_report_sorts_its_table_and_renders_in_headless_chromium(archive, tmp_path, artifacts):
    out = artifacts / "report-archive.html"
    out.unlink(missing_ok=True)
    assert run_cli("report", archive, "-o", out).returncode == 1  # broken.mcap
    with headless_chromium(tmp_path / "profile") as driver:
        open_page(driver, out)
        driver.execute_async_script("window.demoreel.firstScreen.then(arguments[0])")
        headers = driver.find_elements("css selector", "#takes th")
        names = [h.text.strip() for h in headers]

        def column(i: int) -> list[str]:
            return [
                r.get_attribute("data-v")
                for r in driver.find_elements("css selector", f"#takes tbody td:nth-child({i + 1})")
            ]

        def take_order() -> list[str]:
            return column(0)

        frames = names.index("frames")
        headers[frames].click()
        got = column(frames)
        numbers = [int(v) for v in got if v]
        assert numbers == sorted(numbers) and got[-1] == ""  # the unreadable take's empty cell last
        assert headers[frames].get_attribute("aria-sort") == "ascending"
        headers[frames].click()
        again = [int(v) for v in column(frames) if v]
        assert again == sorted(numbers, reverse=True) and column(frames)[-1] == ""
        headers[0].click()
        assert take_order() == sorted(take_order())
        driver.save_screenshot(str(artifacts / "report-archive-sorted.png"))
        fractions = _check_every_figure_drawn(driver, artifacts, "archive")
        # a take's link goes to its section
        driver.find_element("css selector", "#takes a[href]").click()
        assert driver.execute_script("return location.hash").startswith("#take-")
        assert page_problems(driver, out) == []
    assert min(fractions) > 0.02, fractions


@needs_chromium
def test_the_browser_checks_catch_a_request_a_console_error_and_a_blank_figure(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text(
        '<!DOCTYPE html><html><body><div id="blank" style="width:300px;height:200px"></div>'
        '<img src="http://127.0.0.1:9/x.png"><script>console.error("boom")</script></body></html>'
    )
    with headless_chromium(tmp_path / "profile") as driver:
        open_page(driver, bad)
        png = driver.find_element("id", "blank").screenshot_as_png
        problems = page_problems(driver, bad)
    assert drawn_fraction(png) < 0.001
    assert any("boom" in p for p in problems) and any("request to http://127.0.0.1:9/x.png" in p for p in problems)
