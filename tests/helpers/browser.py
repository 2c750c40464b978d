"""Headless Chromium through selenium: open a report, list what went wrong, measure what it drew."""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from demoreel.replay.report.page import CHROMIUM_FLAGS

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")


@contextmanager
def headless_chromium(user_data_dir: Path, width: int = 1400, height: int = 1000):
    """A selenium driver of Debian's headless Chromium with a new, empty user-data folder,
    logging the console and the network (read them with :func:`page_problems`)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    user_data_dir.mkdir(parents=True, exist_ok=False)
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    flags = (
        *CHROMIUM_FLAGS,
        "--hide-scrollbars",
        f"--user-data-dir={user_data_dir}",
        f"--window-size={width},{height}",
    )
    for flag in flags:
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def open_page(driver, path: Path) -> None:
    """Navigate to a local file after dropping what the browser logged before (its own start page)."""
    driver.get_log("browser"), driver.get_log("performance")
    driver.get(Path(path).resolve().as_uri())


def page_problems(driver, path: Path) -> list[str]:
    """Console errors, and every request the page made but loading itself, or that failed,
    since :func:`open_page` (requests of the browser's own start page are told apart by the
    document that made them)."""
    problems = [f"console {e['level']}: {e['message']}" for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    page = Path(path).resolve().as_uri()
    ours: dict[str, str] = {}
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        params = msg["params"]
        if msg["method"] == "Network.requestWillBeSent":
            url = params["request"]["url"]
            if params.get("documentURL") == page or url == page:
                ours[params["requestId"]] = url
                if url != page and not url.startswith(("data:", "blob:")):
                    problems.append(f"request to {url}")
        elif msg["method"] == "Network.loadingFailed" and params["requestId"] in ours:
            problems.append(f"request for {ours[params['requestId']]} failed: {params.get('errorText')}")
    return problems


def drawn_fraction(png: bytes, threshold: int = 250) -> float:
    """Fraction of a screenshot's pixels darker than ``threshold`` (0-255 luminance): a blank,
    white element has ~0, a drawn plot (axes, grid, lines, grey plot area) much more."""
    import io

    from PIL import Image

    grey = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
    return float((grey < threshold).mean())
