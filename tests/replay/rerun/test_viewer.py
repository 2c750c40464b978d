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
from pathlib import Path

import numpy as np
import pytest
from helpers.derived import make_take
from helpers.wait import retried, wait_for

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


def _png(img: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(img.astype(np.uint8)).save(out, format="PNG")
    return out.getvalue()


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
        retried(client.get_state, what="the viewer's first answer")
        yield client
    finally:
        client.quit()


@pytest.mark.slow
def test_headless_viewer_shows_the_arm_move(rrd, viewer, artifacts):
    viewer.open(str(rrd))

    def loaded() -> bool:
        state = viewer.get_state()
        return not state.loading and bool(state.recordings) and bool(state.recordings[0].timelines)

    wait_for(loaded, timeout=300, what="the recording to finish loading", poll_s=0.25)
    state = viewer.get_state()
    assert {t.name for t in state.recordings[0].timelines} == {"time", "frame"}
    (view3d,) = [v for v in state.views if v.view_class == "3D"]
    assert {v.view_class for v in state.views} >= {"3D", "TimeSeries", "TextDocument"}  # the embedded blueprint

    shots = {}
    for t_s in (1.0, 7.0):  # the IK arm's shoulder swings from -0.8 rad to +0.5 rad between them
        viewer.set_time("time", duration=t_s, play_state="paused")
        t_ns = round(t_s * 1e9)
        wait_for(
            lambda: viewer.get_state().recordings[0].current_time == t_ns,  # noqa: B023 (called at once)
            timeout=300,
            what=f"the time cursor at {t_s:g} s",
            poll_s=0.1,
        )

        # The viewer paints on the CPU and decodes the meshes in the background: on a loaded
        # machine a frame can outlast the screenshot's own 15 s deadline, and the first frames
        # after loading can lack the arm. Wait for a frame that shows the arm and the skeleton.
        def drawn(t_s=t_s):
            img = _image(viewer.take_screenshot(view3d.view_id))
            assert _baxter_red(img) > 2000, "the robot's meshes did not render"
            assert _skeleton_green(img) > 50, "the skeleton did not render"
            return img

        shots[t_s] = retried(drawn, timeout=300, what=f"a 3D view showing the arm at {t_s:g} s")
        (artifacts / f"viewer_3d_t{t_s:g}s.png").write_bytes(_png(shots[t_s]))
    (artifacts / "viewer_full_t7s.png").write_bytes(retried(viewer.take_screenshot, what="the viewer's screenshot"))

    a, b = shots[1.0], shots[7.0]
    assert a.shape == b.shape and a.shape[0] > 200 and a.shape[1] > 300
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

    def both_arrived() -> bool:
        recs = viewer.get_state().recordings
        return len(recs) == 2 and all(r.timelines for r in recs)

    wait_for(both_arrived, timeout=300, what="both recordings", poll_s=0.25)
    recs = viewer.get_state().recordings
    assert len({r.store_id for r in recs}) == 2
    assert all({t.name for t in r.timelines} == {"time", "frame"} for r in recs)
