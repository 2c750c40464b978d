"""``demoreel record`` with a live view, as a user runs it: a viewer that cannot be reached
costs the take nothing; the web viewer is served; bad combinations are one line."""

from __future__ import annotations

import signal
import socket
import urllib.request

import numpy as np
import pytest
from helpers.cli import start_recorder
from helpers.takes import make_frames

from demoreel.recorder import live
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.take import read_take


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_an_unreachable_viewer_costs_the_take_nothing(tmp_path):
    out = tmp_path / "t.mcap"
    # nothing listens on this port: every send of the view fails
    proc, port = start_recorder(out, "--connect", f"rerun+http://127.0.0.1:{_free_port()}/proxy", "--preset", "pour")
    assert any("view: streaming to" in line for line in proc.startup_lines)
    frames = synthesize("pour", seed=3).frames
    assert live.send_frames(frames, "127.0.0.1", port, speed=4.0) == len(frames)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    take = read_take(out)
    np.testing.assert_array_equal(take.skeleton.positions, frames.positions)
    np.testing.assert_array_equal(take.skeleton.stamp_ns, frames.stamp_ns)
    assert f"{len(frames)} frames" in err and "view: " in err


@pytest.mark.slow
def test_web_serves_the_viewer_and_the_data(tmp_path):
    out = tmp_path / "w.mcap"
    grpc, web = _free_port(), _free_port()
    proc, port = start_recorder(out, "--web", "--viewer-port", str(grpc), "--web-port", str(web))
    line = next(line for line in proc.startup_lines if "view: open" in line)
    assert f":{web}/?url=" in line and f"{grpc}%2Fproxy" in line
    page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=30).read()
    assert b"<html" in page.lower() or b"wasm" in page.lower()
    frames = make_frames(60, seed=1)
    live.send_frames(frames, "127.0.0.1", port, speed=8.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    np.testing.assert_array_equal(read_take(out).skeleton.positions, frames.positions)


@pytest.mark.parametrize(
    "args, what",
    [
        (["--view", "--web"], "choose one way to watch"),
        (["--connect", "http://host:9876"], "expected rerun+http://HOST:PORT/proxy"),
        (["--preset", "pour"], "add --view, --connect or --web"),
    ],
)
def test_bad_view_options_are_one_line(tmp_path, cli, args, what):
    proc = cli("record", "--listen", "127.0.0.1:0", "-o", tmp_path / "x.mcap", *args)
    assert proc.returncode == 2 and what in proc.stderr and not list(tmp_path.iterdir())
