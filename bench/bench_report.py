"""Report size and speed: an archive of 500 takes of 60 s, and one take opened in a browser.

Printed side by side:

- CPU time to write the report of the archive (goal: at most 30 s) and its size (goal: under
  20 MB), with the part spent reading the takes and derived files; against building the same
  figures as ``plotly.graph_objects`` figures (the obvious way; timed on a subset, scaled);
- one take's report opened in a fresh headless Chromium (goal: under 2 s): milliseconds from
  navigation start until the figures in view are drawn and until every figure is, with the
  plotly.js cartesian bundle the reports embed against the full plotly.min.js the plotly
  package ships (when Chromium, chromedriver, selenium and plotly are installed).

The takes are made once (synthetic, kinect noise, half pick-place, half pour) and processed
with ``process_takes`` in batches into ``--dir`` (default ``~/.cache/demoreel/bench_report``)
with their presets, every stage on (the DMP stage plans the presets' thesis queries: 3 plans a
pick-place take, 5 a pour, 6,001 waypoints each); a rerun reuses them. Only the report is
timed; one take's report is timed with and without its experiments
(``[report] experiments_max_takes``).

Run: ``.venv/bin/python bench/bench_report.py [--takes 500] [--seconds 60] [--dir DIR]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

from demoreel.pipeline.config import ReportConfig, load_config
from demoreel.pipeline.derived.file import derived_path_for
from demoreel.pipeline.runner import process_takes
from demoreel.recorder.synthetic import write_synthetic
from demoreel.replay.report import figures
from demoreel.replay.report import take as report
from demoreel.replay.report.assets import plotly_js
from demoreel.replay.report.page import CHROMIUM_FLAGS
from demoreel.replay.report.write import write_report
from demoreel.replay.take_view import load_view

GOAL_CPU_S, GOAL_MB, GOAL_OPEN_MS = 30.0, 20.0, 2000.0


def make_archive(folder: Path, takes: int, seconds: float) -> list[Path]:
    """``takes`` synthetic takes of ``seconds`` each with up-to-date derived files in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(takes):
        demo = ("pick-place", "pour")[i % 2]
        path = folder / f"{demo}-{i:04d}.mcap"
        if not path.exists():
            write_synthetic(path, demo, seed=i, duration_s=seconds)
        paths.append(path)
    todo = [p for p in paths if not derived_path_for(p).exists()]
    for demo in ("pick-place", "pour"):
        mine = [p for p in todo if p.name.startswith(demo + "-")]
        if mine:
            t0 = time.perf_counter()
            process_takes(mine, load_config(preset=demo), batch=100)
            print(f"processed {len(mine)} {demo} takes in {time.perf_counter() - t0:.0f} s")
    return paths


def graph_objects_s(paths: list[Path], max_points: int) -> float:
    """CPU seconds to turn the figure specs of ``paths`` into plotly.graph_objects figures."""
    import plotly.graph_objects as go

    specs = []
    for p in paths:
        view = load_view(p)
        specs += [f.spec for f in figures.take_figures(view, report.plan_tracks(view), max_points)]
    t0 = time.process_time()
    for s in specs:
        go.Figure(s).to_plotly_json()
    return time.process_time() - t0


def open_times(page: Path, runs: int) -> list[tuple[float, float]]:
    """(first screen drawn, every figure drawn) in ms after navigation start, each in a fresh
    headless Chromium with a new, empty profile."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    out = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as profile:
            opts = webdriver.ChromeOptions()
            opts.binary_location = "/usr/bin/chromium"
            for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--window-size=1400,1000"):
                opts.add_argument(flag)
            driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
            try:
                driver.get(page.resolve().as_uri())
                first = driver.execute_async_script("window.demoreel.firstScreen.then(arguments[0])")
                every = driver.execute_async_script("window.demoreel.drawAll().then(arguments[0])")
                out.append((float(first), float(every)))
            finally:
                driver.quit()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=500)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--dir", type=Path, default=Path.home() / ".cache" / "demoreel" / "bench_report")
    ap.add_argument("--browser-runs", type=int, default=3)
    args = ap.parse_args()

    folder = args.dir / f"{args.takes}x{args.seconds:g}s"
    paths = make_archive(folder, args.takes, args.seconds)
    config = ReportConfig()
    out = Path(tempfile.mkdtemp()) / "archive.html"

    t0 = time.process_time()
    for p in paths:
        load_view(p)
    read_s = time.process_time() - t0
    t0 = time.process_time()
    reports = write_report(out, [(p, None) for p in paths], config)
    cpu_s = time.process_time() - t0
    mb = out.stat().st_size / 1e6
    subset = paths[:20]
    go_s = graph_objects_s(subset, config.archive_max_points) * len(paths) / len(subset)
    js_mb = len(plotly_js()) / 1e6
    print(f"archive of {len(paths)} takes of {args.seconds:g} s ({sum(r.summary is not None for r in reports)} read):")
    print(f"  report: {cpu_s:.1f} s CPU (goal <= {GOAL_CPU_S:g} s: {GOAL_CPU_S / cpu_s:.2f}x inside it)")
    print(f"    of which reading the takes and derived files (load_view alone): {read_s:.1f} s")
    print(
        f"    the same figures as plotly.graph_objects would add {go_s:.1f} s ({(cpu_s + go_s) / cpu_s:.1f}x the report)"
    )
    print(f"  size: {mb:.1f} MB (goal < {GOAL_MB:g} MB: {GOAL_MB / mb:.2f}x inside it), plotly.js {js_mb:.1f} MB of it")

    try:
        import selenium  # noqa: F401
    except ImportError:
        print("one take in a browser: selenium is not installed (pip install -e '.[test]')")
        return
    if not (Path("/usr/bin/chromium").exists() and Path("/usr/bin/chromedriver").exists()):
        print("one take in a browser: no /usr/bin/chromium or /usr/bin/chromedriver (bash .ci/install --test)")
        return
    one = out.with_name("one.html")
    t0 = time.process_time()
    write_report(one, [(paths[0], None)], dataclasses.replace(config, experiments_max_takes=0))
    plain_s = time.process_time() - t0
    t0 = time.process_time()
    write_report(one, [(paths[0], None)], config)  # its experiments run: one take
    one_s = time.process_time() - t0
    print(
        f"one take's report ({paths[0].name}): {one_s:.2f} s CPU with its experiments, {plain_s:.2f} s without "
        f"(the experiments cost {one_s - plain_s:.2f} s: why an archive's report does not run them)"
    )
    pages = {"cartesian bundle (embedded)": one}
    try:
        from importlib.resources import files

        full_js = (files("plotly") / "package_data" / "plotly.min.js").read_text(encoding="utf-8")
        full = one.with_name("one-full-plotly.html")
        full.write_text(one.read_text(encoding="utf-8").replace(plotly_js(), full_js), encoding="utf-8")
        pages["full plotly.min.js"] = full
    except (ImportError, FileNotFoundError):
        pass
    load = os.getloadavg()[0]
    print(f"one take's report ({paths[0].name}, {one.stat().st_size / 1e6:.1f} MB), load average {load:.1f}:")
    medians = {}
    for name, page in pages.items():
        times = open_times(page, args.browser_runs)
        first = sorted(t[0] for t in times)[len(times) // 2]
        every = sorted(t[1] for t in times)[len(times) // 2]
        medians[name] = first
        print(
            f"  {name}: first screen drawn {first:.0f} ms, every figure {every:.0f} ms (median of {len(times)}; "
            f"goal < {GOAL_OPEN_MS:.0f} ms: {GOAL_OPEN_MS / first:.2f}x inside it); all runs {json.dumps(times)}"
        )
    if len(medians) == 2:
        a, b = medians.values()
        print(f"  the cartesian bundle opens {b / a:.1f}x sooner than the full one")


if __name__ == "__main__":
    main()
