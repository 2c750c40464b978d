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
from helpers import (
    CHROMEDRIVER,
    CHROMIUM,
    drawn_fraction,
    headless_chromium,
    make_take,
    open_page,
    page_problems,
    run_cli,
)

from demoreel.pipeline.config import PipelineConfig, ReportConfig, config_from_dict, load_config
from demoreel.pipeline.derived import read_derived
from demoreel.pipeline.runner import process_takes
from demoreel.pipeline.summary import summarize
from demoreel.recorder.synthetic import write_synthetic
from demoreel.replay import figures, report, report_html
from demoreel.replay.inspect import derived_config, load_view
from demoreel.schemas.outputs import file_kind


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    """Two processed synthetic demonstrations, a take with DMP plans and failed IK poses
    (tests/helpers.make_derived), and a truncated take."""
    d = tmp_path_factory.mktemp("archive")
    for demo, seed in (("pick-place", 1), ("pour", 2)):
        write_synthetic(d / f"{demo}.mcap", demo, seed=seed, duration_s=8.0)
        process_takes([d / f"{demo}.mcap"], load_config(preset=demo))
    make_take(d, "planned", seconds=12.0)
    good = (d / "pour.mcap").read_bytes()
    (d / "broken.mcap").write_bytes(good[: len(good) // 3])
    return d


def _payloads(text: str) -> dict[str, dict]:
    """Every figure spec of a report page, by DOM id of its payload."""
    out = {}
    for pid, b64 in re.findall(r'<script type="application/gzip\+base64" id="([^"]+)">([^<]*)</script>', text):
        out[pid] = json.loads(gzip.decompress(base64.b64decode(b64)))
    return out


# ------------------------------------------------------------------------------ the numbers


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
    failed_at = sorted(r.at_s for r in rep.runs if any(p[0] == "IK failed: unreachable" for p in r.problems))
    assert failed_at == pytest.approx([1.75, 5.25, 8.75, 12.25])
    for r in rep.runs:
        assert report.inspect_command(rep.take, r.at_s) == f"demoreel inspect {rep.take} --at {r.at_s:.2f}"
    # loosening the threshold unflags it; checks follow the config
    loose = report.take_report(view, dataclasses.replace(ReportConfig(), max_ik_failed_fraction=0.5))
    assert "max_ik_failed_fraction" not in {c.key for c in loose.flags}


def test_the_plans_are_compared_with_the_demonstration(archive):
    view = load_view(archive / "planned.mcap")
    rep = report.take_report(view, ReportConfig())
    plans = {p.name: p for p in rep.plans}
    assert set(plans) == {"goal_left", "with_path"}
    for p in plans.values():
        assert p.waypoints == 61 and p.duration_s == pytest.approx(6.0)
    assert plans["with_path"].endpoint_from == "path" and plans["goal_left"].endpoint_from == "forward kinematics"
    assert plans["goal_left"].start_s == pytest.approx(2.0) and plans["with_path"].start_s == 0.0
    # the stored path is forward kinematics + 10 cm up: its start is that far from FK's
    fk, stored = report.plan_tracks(view)["goal_left"], report.plan_tracks(view)["with_path"]
    assert np.allclose(stored.endpoint_m - fk.endpoint_m, [0, 0, 0.1], atol=1e-9)
    src = view.derived.ik_joint_states.position
    assert plans["with_path"].start_change_rad == pytest.approx(np.abs(stored.q_rad[0] - src[0]).max())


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
        "ik-joints",
        "ik-residuals",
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
    planned = load_view(archive / "planned.mcap")
    more = {f.key for f in figures.take_figures(planned, report.plan_tracks(planned), 2000)}
    assert {"plans", "endpoints"} <= more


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
    assert report_html.plotly_js_version() == plotly.offline.get_plotlyjs_version()
    head = report_html.PLOTLY_BUNDLE.read_text()[:300]
    assert "(cartesian - minified)" in head
    bundle = report_html.plotly_js()
    pages = [
        report_html.render([report_html.read_section(archive / n, None, ReportConfig(), 2000)], None, "now")
        for n in ("pour.mcap", "planned.mcap")
    ]
    used = {t["type"] for page in pages for spec in _payloads(page).values() for f in spec.values() for t in f["data"]}
    assert used <= {"scatter", "bar", "histogram"}
    for trace in used:  # the bundle registers these modules by name
        assert f'moduleType:"trace",name:"{trace}"' in bundle


# ------------------------------------------------------------------------------- the files


def test_one_take_report_is_one_self_contained_file(archive, tmp_path):
    out = tmp_path / "pour.html"
    proc = run_cli("report", archive / "pour.mcap", "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {out}: 1 take, ") and proc.stderr == ""
    text = out.read_text()
    assert file_kind(out) == "report"
    assert text.count("plotly.js (cartesian - minified) v") == 1  # embedded once
    ours = text.replace(report_html.plotly_js(), "")  # plotly.js holds its own (unused) links
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", ours) and "<link" not in ours
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    specs = _payloads(text)["data-0"]
    assert set(specs) >= {"raw", "pose", "hist-discarded", "hist-range", "hist-std", "ik-joints"}
    # the summary, the flags and the worst windows with their commands are on the page
    assert "Worst windows" in text and f"demoreel inspect {archive / 'pour.mcap'} --at " in text
    # a rerun replaces its own report, never anything else; nothing temporary is left
    again = run_cli("report", archive / "pour.mcap", "-o", out)
    assert again.returncode == 0 and sorted(p.name for p in tmp_path.iterdir()) == ["pour.html"]


def test_an_archive_report_lists_every_take_worst_first_and_exits_1_for_an_unreadable_one(archive, tmp_path):
    out = tmp_path / "archive.html"
    proc = run_cli("report", archive, "-o", out)
    assert proc.returncode == 1
    (err,) = proc.stderr.strip().splitlines()
    assert err.startswith(f"demoreel: {archive / 'broken.mcap'}:") and "truncated or corrupt" in err
    assert "4 takes, " in proc.stdout and "1 could not be read" in proc.stdout
    text = out.read_text()
    order = re.findall(r'<section class="take" id="take-\d+"><h2>([^ <]+)', text)
    assert order[0] == "broken" and order[-1] == "pick-place"  # unreadable first, unflagged last
    assert sorted(order) == ["broken", "pick-place", "planned", "pour"]
    flagged = re.search(r'<ol class="flagged">(.*?)</ol>', text).group(1)
    assert flagged.index("broken") < flagged.index("pour") < flagged.index("planned")  # 5 flags, then 2
    assert "IK poses failed 16.0 % &gt; 0.0 %" in flagged and "pick-place" not in flagged
    rows = re.findall(r'<tr class="[^"]*"><td data-v="([^"]+)">', text)
    assert rows == order
    assert text.count("plotly.js (cartesian - minified) v") == 1
    assert "distributions" in _payloads(text)["data-archive"]
    # the same takes named by a quoted glob and by a derived file give the same takes
    glob_out = tmp_path / "glob.html"
    proc = run_cli("report", str(archive / "p*.mcap"), archive / "pour.derived.mcap", "-o", glob_out)
    assert proc.returncode == 0 and "3 takes" in proc.stdout, proc.stderr


def test_thresholds_come_from_the_config_file(archive, tmp_path):
    cfg = tmp_path / "strict.toml"
    cfg.write_text("[report]\nmax_discarded_fraction = 0.01\nmin_tracked_fraction = 0.99\n")
    out = tmp_path / "strict.html"
    proc = run_cli("report", archive / "pour.mcap", "-o", out, "--config", cfg)
    assert proc.returncode == 0 and ", 1 flagged," in proc.stdout
    text = out.read_text()
    assert "max_discarded_fraction" in text and "min_tracked_fraction" in text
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
    s = report_html.read_section(tmp_path / "pour.mcap", None, ReportConfig(), 500)
    assert s.report.error.endswith("no derived file (run `demoreel process " + str(tmp_path / "pour.mcap") + "`)")
    assert [f.key for f in s.figures] == ["raw"]
    shutil.copy(archive / "pick-place.derived.mcap", tmp_path / "pour.derived.mcap")  # another take's
    s = report_html.read_section(tmp_path / "pour.mcap", None, ReportConfig(), 500)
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


@needs_chromium
def test_one_take_report_renders_every_figure_in_headless_chromium(archive, tmp_path, artifacts):
    out = artifacts / "report-planned.html"
    out.unlink(missing_ok=True)
    assert run_cli("report", archive / "planned.mcap", "-o", out).returncode == 0
    with headless_chromium(tmp_path / "profile") as driver:
        open_page(driver, out)
        opened_ms = driver.execute_async_script("window.demoreel.firstScreen.then(arguments[0])")
        fractions = _check_every_figure_drawn(driver, artifacts, "planned")
        driver.save_screenshot(str(artifacts / "report-planned.png"))
        assert page_problems(driver, out) == []
    assert min(fractions) > 0.02, fractions  # a blank element is ~0, the placeholder text and border ~0.01
    print(f"one take's report: first screen drawn {opened_ms:.0f} ms after navigation started")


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
