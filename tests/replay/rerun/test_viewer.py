"""The real Rerun viewer, headless, rendering on the CPU (Mesa lavapipe): the arm moves.

The viewer opens a saved recording, seeks to two times, and screenshots its 3D view; the
screenshots are kept in ``artifacts/`` for a person to look at.
"""

from __future__ import annotations

import glob
import io
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.derived import make_take

VENV_BIN = str(Path(sys.executable).parent)
ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")


def _vulkan_driver() -> bool:
    return any(glob.glob(f"{d}/*.json") for d in ICD_DIRS)


pytestmark = pytest.mark.skipif(
    not _vulkan_driver(), reason="no Vulkan driver (install mesa-vulkan-drivers libvulkan1: bash .ci/install --test)"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _image(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16)


def _baxter_red(img: np.ndarray) -> int:
    """Pixels of the arm's red shell (the GLB material), lit or shaded."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 90) & (r > 1.8 * g) & (r > 1.8 * b)).sum())


def _skeleton_green(img: np.ndarray) -> int:
    """Pixels of tracked joints (green points)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((g > 120) & (g > 1.3 * r) & (g > 1.3 * b)).sum())


@pytest.fixture(scope="module")
def rrd(tmp_path_factory) -> Path:
    from helpers.derived import PLAN
    from helpers.rerun import verify

    from demoreel.replay.rerun.recording import ViewOptions
    from demoreel.replay.rerun.save import save_rrd
    from demoreel.replay.take_view import load_view

    folder = tmp_path_factory.mktemp("viewer")
    out = save_rrd(load_view(make_take(folder)), folder / "pick.rrd", ViewOptions(plan=PLAN))  # with the ghost arm
    verify(out)
    return out


@pytest.fixture
def viewer(monkeypatch):
    from rerun.experimental import ViewerClient

    monkeypatch.setenv("PATH", VENV_BIN + os.pathsep + os.environ.get("PATH", ""))
    client = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True, memory_limit="1GiB")
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                client.get_state()
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.25)
        yield client
    finally:
        client.quit()


@pytest.mark.slow
def test_headless_viewer_shows_the_arm_move(rrd, viewer, artifacts):
    viewer.open(str(rrd))
    deadline = time.monotonic() + 60
    while True:
        state = viewer.get_state()
        if not state.loading and state.recordings and state.recordings[0].timelines:
            break
        assert time.monotonic() < deadline, "the recording did not finish loading"
        time.sleep(0.25)
    assert {t.name for t in state.recordings[0].timelines} == {"time", "frame"}
    (view3d,) = [v for v in state.views if v.view_class == "3D"]
    assert {v.view_class for v in state.views} >= {"3D", "TimeSeries", "TextDocument"}  # the embedded blueprint

    shots = {}
    for t_s in (1.0, 7.0):  # the IK arm's shoulder swings from -0.8 rad to +0.5 rad between them
        viewer.set_time("time", duration=t_s, play_state="paused")
        time.sleep(0.5)
        png = viewer.take_screenshot(view3d.view_id)
        (artifacts / f"viewer_3d_t{t_s:g}s.png").write_bytes(png)
        shots[t_s] = _image(png)
    (artifacts / "viewer_full_t7s.png").write_bytes(viewer.take_screenshot())

    a, b = shots[1.0], shots[7.0]
    assert a.shape == b.shape and a.shape[0] > 200 and a.shape[1] > 300
    for img in (a, b):
        assert _baxter_red(img) > 2000, "the robot's meshes did not render"
        assert _skeleton_green(img) > 50, "the skeleton did not render"
    moved = (np.abs(a - b).max(axis=2) > 40).mean()
    assert moved > 0.005, f"only {moved:.4%} of the 3D view changed: the arm did not move"

    state = viewer.get_state()
    reports = [(v.name, r.severity, r.summary) for v in state.views for r in v.reports]
    assert not [r for r in reports if r[1] == "error"], reports
    errors = [e for e in viewer.get_logs() if e.level == "ERROR"]
    assert not errors, errors


@pytest.mark.slow
def test_view_sends_each_take_as_its_own_recording(tmp_path, viewer, cli):
    """``demoreel view A B --no-spawn`` against the running (headless) viewer."""
    takes = [make_take(tmp_path, name, demo, seconds=4.0) for name, demo in (("a", "pick-place"), ("b", "pour"))]
    proc = cli(
        "view",
        *takes,
        "--no-spawn",
        "--connect",
        viewer.url,
        env={**os.environ, "PATH": VENV_BIN + os.pathsep + os.environ.get("PATH", "")},
    )
    assert proc.returncode == 0, proc.stderr
    deadline = time.monotonic() + 60
    while True:
        recs = viewer.get_state().recordings
        if len(recs) == 2 and all(r.timelines for r in recs):
            break
        assert time.monotonic() < deadline, recs
        time.sleep(0.25)
    assert len({r.store_id for r in recs}) == 2
    assert all({t.name for t in r.timelines} == {"time", "frame"} for r in recs)
