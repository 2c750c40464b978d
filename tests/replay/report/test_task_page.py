"""A task's report page: its numbers from the task file, valid plotly figures, the outliers
and plans tables, and the page drawn in headless Chromium with nothing fetched."""

import plotly.graph_objects as go
import pytest
from helpers.browser import CHROMEDRIVER, CHROMIUM, drawn_fraction, headless_chromium, open_page, page_problems
from helpers.cli import run_cli
from helpers.tasks import small_task

from demoreel.pipeline.config import ReportConfig
from demoreel.pipeline.taskfile.file import read_task, write_task
from demoreel.replay.report.figures.task import task_figures
from demoreel.replay.report.write import report_is_current, write_report
from demoreel.schemas.outputs import REPORT, file_kind


@pytest.fixture
def task_file(tmp_path):
    return write_task(tmp_path / "swing.task.mcap", small_task())


def test_the_figures_are_valid_plotly_figures_of_the_task(task_file):
    task = read_task(task_file)
    figs = {f.key: f for f in task_figures(task, 2000)}
    assert list(figs) == ["task-takes", "task-scores", "task-plans"]
    for f in figs.values():
        go.Figure(f.spec)  # plotly's own schema check
    takes = [t for t in figs["task-takes"].spec["data"] if t.get("legendgroup") in ("takes", "t2.mcap")]
    assert len(takes) == 3 * 7  # every take, every joint
    outlier = [t for t in figs["task-takes"].spec["data"] if t.get("legendgroup") == "t2.mcap"]
    assert outlier and outlier[0]["line"]["color"] == "#d62728"
    scores = figs["task-scores"].spec
    assert scores["data"][0]["x"][0] == "t2.mcap" and scores["layout"]["shapes"][0]["y0"] == -3.5


def test_the_page_lists_the_outliers_the_takes_and_the_plans(task_file, tmp_path):
    out = tmp_path / "task.html"
    assert write_report(out, [], ReportConfig(), tasks=[task_file]) == []
    html = out.read_text()
    assert file_kind(out) == REPORT and "demoreel report: task swing" in html
    assert "t2.mcap: score -9.0: right_s0 off by up to 9.0 sd over 20-60% of the movement" in html
    assert "Plans conditioned on new starts and goals" in html and "2.00 s: +0.0 +0.0 +2.0 cm" in html
    assert report_is_current(out, [], ReportConfig(), tasks=[task_file])
    write_task(task_file, read_task(task_file, check_version=False))  # `plan` rewrites it
    assert not report_is_current(out, [], ReportConfig(), tasks=[task_file])


needs_chromium = pytest.mark.skipif(
    not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
    reason="Debian chromium and chromium-driver (bash .ci/install --test)",
)


@pytest.mark.slow
@needs_chromium
def test_the_task_page_renders_in_headless_chromium(task_file, tmp_path, artifacts):
    out = artifacts / "report-task.html"
    out.unlink(missing_ok=True)
    proc = run_cli("report", task_file, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert "1 task" in proc.stdout
    with headless_chromium(tmp_path / "profile") as driver:
        open_page(driver, out)
        n = driver.execute_async_script(
            "window.demoreel.drawAll().then(() => arguments[0](window.demoreel.plots.length))"
        )
        plots = driver.find_elements("css selector", ".plot[data-payload]")
        assert n == len(plots) == 3
        fractions = []
        for el in plots:
            assert el.find_elements("css selector", ".main-svg"), el.get_attribute("id")
            driver.execute_script("arguments[0].scrollIntoView()", el)
            png = el.screenshot_as_png
            (artifacts / f"task-{el.get_attribute('id')}.png").write_bytes(png)
            fractions.append(drawn_fraction(png))
        driver.save_screenshot(str(artifacts / "report-task.png"))
        assert page_problems(driver, out) == []
    assert min(fractions) > 0.02, fractions
