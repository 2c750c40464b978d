"""Regression tests of what the fuzz suite (``test_fuzz_*.py``) found: each case raised another
exception than ``InputError`` (a traceback at the CLI) or broke a take before its fix, and is
kept here as the smallest file that shows it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from helpers.fuzz import rewrite_mcap

from demoreel.cli import main
from demoreel.pipeline.config import ReportConfig, load_config
from demoreel.pipeline.derived.codec import encode_path
from demoreel.pipeline.derived.file import read_derived, read_plan_status
from demoreel.pipeline.dmp.export import export_baxter_csv
from demoreel.pipeline.dmp.stage import derived_config
from demoreel.pipeline.ik.summary import ik_summary
from demoreel.pipeline.summary import summarize
from demoreel.recorder import live
from demoreel.recorder.info import take_info
from demoreel.replay.report.write import write_report
from demoreel.replay.take_view import load_view
from demoreel.schemas import codec, registry
from demoreel.schemas.arrays import PoseSeries
from demoreel.schemas.errors import InputError
from demoreel.schemas.reader import ChannelData, read_mcap
from demoreel.schemas.take import read_take, sha256_file

DEEP = "[" * 5000 + "]" * 5000  # JSON nested past the parser's recursion limit


def _with_metadata(src: Path, out: Path, name: str, **values: str) -> Path:
    contents = read_mcap(src)
    meta = {k: dict(v) for k, v in contents.metadata.items()}
    meta.setdefault(name, {}).update(values)
    return rewrite_mcap(contents, out, metadata=meta)


def _one_line(capsys, args, *fragments) -> str:
    assert main([str(a) for a in args]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("demoreel: ")
    for f in fragments:
        assert f in line, (f, line)
    return line


# --- JSON in metadata records -------------------------------------------------------------


@pytest.mark.parametrize(
    "record, key, value, where",
    [
        ("layout.kinect_v2", "joints", DEEP, "metadata layout.kinect_v2"),
        ("generator", "params", DEEP, "metadata generator"),
        ("generator", "params", "[1, 2]", "metadata generator"),
    ],
)
def test_metadata_json_a_take_cannot_hold_is_refused(processed, tmp_path, record, key, value, where):
    bad = _with_metadata(processed[0], tmp_path / "t.mcap", record, **{key: value})
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where == where


def test_info_shows_a_metadata_value_nested_too_deeply_as_text(processed, tmp_path):
    bad = _with_metadata(processed[0], tmp_path / "t.mcap", "notes", text=DEEP)
    assert take_info(bad)["metadata"]["notes"]["text"] == DEEP


@pytest.mark.parametrize("config", [DEEP, "not json", "[1, 2]", '{"clean": 3}'])
def test_a_provenance_config_that_is_no_config_is_one_line(processed, tmp_path, capsys, config):
    take, derived = processed
    bad = _with_metadata(derived, tmp_path / "pick.derived.mcap", "provenance", config=config)
    d = read_derived(bad)
    if config.startswith("{"):  # an object with sections of the wrong shape: the config's own errors
        with pytest.raises(InputError, match="clean"):
            derived_config(d)
        load_view(take, bad)  # the viewer falls back to the defaults, as for an older config
        return
    with pytest.raises(InputError) as err:
        derived_config(d)
    assert err.value.where == "provenance" and err.value.path == str(bad)
    with pytest.raises(InputError, match="provenance"):
        load_view(take, bad)
    _one_line(capsys, ["inspect", take, "--at", "1", "--derived", bad], "provenance", "config is not")
    _one_line(capsys, ["plan", bad, "--name", "x"], "provenance", "config is not")


# --- messages that do not decode, outside read_derived ---------------------------------------


def _with_payload(src: Path, out: Path, topic: str, payload: bytes, typename: str | None = None) -> Path:
    contents = read_mcap(src)
    if topic not in contents.channels:  # a channel of its own
        first = next(iter(contents.channels.values()))
        contents.channels[topic] = ChannelData(
            topic, typename, registry.definition(typename), first.log_time_ns[:1], [payload]
        )
    return rewrite_mcap(contents, out, payloads={topic: [payload]})


def test_a_plan_status_that_does_not_decode_is_one_line_and_process_replaces_its_file(processed, tmp_path, capsys):
    take = tmp_path / "pick.mcap"
    take.write_bytes(processed[0].read_bytes())
    bad = _with_payload(processed[1], tmp_path / "pick.derived.mcap", "/dmp/plan/reproduce/status", b"\0\1\0\0garbage")
    with pytest.raises(InputError, match="does not decode"):
        read_plan_status(bad)
    # process reads the queries `plan` recorded in the file it replaces: a broken one has none
    (tmp_path / "no-ik.toml").write_text("[ik]\nenabled = false\n")
    assert main(["process", str(take), "--config", str(tmp_path / "no-ik.toml")]) == 0
    assert read_derived(bad).ik_status is None  # replaced


def test_a_plan_path_that_does_not_decode_is_one_line(processed, tmp_path):
    take = tmp_path / "pick.mcap"
    take.write_bytes(processed[0].read_bytes())
    bad = _with_payload(processed[1], tmp_path / "pick.derived.mcap", "/dmp/plan/a/path", b"\0\1", registry.PATH)
    with pytest.raises(InputError, match="does not decode"):
        load_view(take, bad)


def test_a_plan_path_of_no_pose_is_refused_where_it_is_read(processed, tmp_path):
    # the viewer and the report draw a plan's path: a decodable one of non-finite positions
    # or zero quaternions is refused by the derived file's one validator
    n = 3
    poses = PoseSeries(np.arange(n, dtype=np.int64) * 10**7, np.full((n, 3), np.nan), np.zeros((n, 4)), "base")
    bad = _with_payload(
        processed[1], tmp_path / "pick.derived.mcap", "/dmp/plan/a/path", encode_path(poses, 0), registry.PATH
    )
    with pytest.raises(InputError, match="/dmp/plan/a/path: a pose that is not finite"):
        read_derived(bad)


# --- length fields that point far past a payload ---------------------------------------------


def test_a_pose_claiming_a_frame_id_of_gigabytes_is_refused(processed, tmp_path):
    payload = bytearray(read_mcap(processed[0]).channels["/ground_truth/pose"].payloads[0])
    payload[12:16] = (3_687_906_400).to_bytes(4, "little")
    bad = _with_payload(processed[0], tmp_path / "t.mcap", "/ground_truth/pose", bytes(payload))
    with pytest.raises(InputError, match="frame id runs past its end"):
        read_take(bad)
    with pytest.raises(InputError, match="shorter than its header"):
        read_take(_with_payload(processed[0], tmp_path / "u.mcap", "/ground_truth/pose", b"\0\1\0\0"))


# --- device times that do not increase -------------------------------------------------------


@pytest.mark.parametrize("topic", ["/skeleton", "/ground_truth/pose"])
def test_a_take_whose_times_go_back_is_refused(processed, tmp_path, topic):
    contents = read_mcap(processed[0])
    payloads = list(contents.channels[topic].payloads)
    payloads[5], payloads[6] = payloads[6], payloads[5]  # log times stay, stamps swap
    bad = rewrite_mcap(contents, tmp_path / "t.mcap", payloads={topic: payloads})
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where.endswith(" 6") and topic in err.value.where and "does not follow" in err.value.what


# --- one short line, whatever a file holds ---------------------------------------------------


def test_an_error_quoting_a_huge_value_from_a_file_is_one_short_line(processed, tmp_path, capsys):
    take, derived = processed
    bad = _with_metadata(derived, tmp_path / "pick.derived.mcap", "provenance", input="x\n" * 3000, input_sha256="0")
    line = _one_line(capsys, ["inspect", take, "--at", "1", "--derived", bad], "made from x x x")
    assert len(line) < 700
    huge = _with_metadata(take, tmp_path / "t.mcap", "take", take="9" * 4000)
    with pytest.raises(InputError) as err:
        read_take(huge)
    assert len(str(err.value)) < len(str(huge)) + 600 and err.value.what.endswith("...")


# --- a ground truth of one pose ---------------------------------------------------------------


def test_a_take_with_one_ground_truth_pose_compares_no_pose_and_its_report_is_written(processed, tmp_path):
    take_src, derived_src = processed
    contents = read_mcap(take_src)
    take = rewrite_mcap(
        contents,
        tmp_path / "pick.mcap",
        payloads={"/ground_truth/pose": contents.channels["/ground_truth/pose"].payloads[:1]},
    )
    derived = _with_metadata(derived_src, tmp_path / "pick.derived.mcap", "provenance", input_sha256=sha256_file(take))
    summary = summarize(read_take(take), read_derived(derived), load_config(preset="pick-place"))
    assert summary.accuracy.poses == 0 and summary.accuracy.position_rmse_cm is None
    (report,) = write_report(tmp_path / "r.html", [(take, derived)], ReportConfig())
    assert report.error is None


# --- a derived file whose channels do not fit together ---------------------------------------


def _derived_with(derived: Path, out: Path, topic: str, change) -> Path:
    """``derived`` written again with the payloads of ``topic`` replaced by ``change(payloads)``."""
    contents = read_mcap(derived)
    return rewrite_mcap(contents, out, payloads={topic: change(list(contents.channels[topic].payloads))})


def _set_nan(point) -> None:
    point.positions = point.positions.copy()
    point.positions[2] = np.nan


def _decoded_changed(typename: str, change):
    def edit(payloads: list[bytes]) -> list[bytes]:
        msg = codec.decode(typename, payloads[0])
        change(msg)
        return [codec.encode(typename, msg), *payloads[1:]]

    return edit


@pytest.mark.parametrize(
    "topic, change, where, what",
    [
        ("/ik/status", lambda p: p[:-1], "/ik/status", "not one pair per window"),
        (
            "/ik/status",
            _decoded_changed(registry.IK_STATUS, lambda m: setattr(m.header, "frame_id", "")),
            "/ik/status",
            "tip ''",
        ),
        ("/clean/pose", lambda p: p[1:], "/clean/pose", "do not match the"),
        ("/clean/windows", lambda p: p[::-1], "/clean/windows", "in time order"),
        (
            "/dmp/plan/reproduce",
            _decoded_changed(registry.JOINT_TRAJECTORY, lambda m: _set_nan(m.points[3])),
            "/dmp/plan/reproduce",
            "not finite",
        ),
        (
            "/dmp/model",
            _decoded_changed(registry.DMP_MODEL, lambda m: setattr(m, "k_gain", float("inf"))),
            "/dmp/model",
            "not a finite number",
        ),
    ],
)
def test_a_derived_file_whose_channels_do_not_fit_together_is_refused(processed, tmp_path, topic, change, where, what):
    take, derived = processed
    bad = _derived_with(derived, tmp_path / "pick.derived.mcap", topic, change)
    with pytest.raises(InputError) as err:
        read_derived(bad)
    assert err.value.where == where and what in err.value.what, err.value
    # what crashed before: the summary, the export and the report of such a file
    with pytest.raises(InputError):
        summarize(read_take(take), read_derived(bad), load_config(preset="pick-place"))
    with pytest.raises(InputError):
        export_baxter_csv(bad, "reproduce", tmp_path / "r.csv")
    assert not (tmp_path / "r.csv").exists()


def test_the_ik_summary_of_no_pose_has_no_steps_to_check():
    empty = np.zeros(0)
    s = ik_summary(empty.astype(bool), empty, empty, [], np.zeros((0, 7)), "", empty.astype(np.int64))
    assert s.poses == 0 and s.steps_over_velocity_limit is None


# --- the live recorder ------------------------------------------------------------------------


def _frame(t: float) -> bytes:
    return json.dumps({"t": t, "joints": [[0.1, 0.2, 2.0]] * 25}).encode()


@pytest.mark.parametrize(
    "hello", [{"frame_rate": 0}, {"frame_rate": 1e9}, {"subject": "\ud800"}, {"label": "a\udcffb", "take": 3}]
)
def test_a_hello_the_take_record_cannot_hold_is_dropped_and_the_take_reads_back(tmp_path, hello):
    lt = live.LiveTake(tmp_path / "t.mcap", {})
    lt.receive(json.dumps({"type": "hello", **hello}).encode("utf-8", "surrogatepass"), 1)
    for i in range(3):
        lt.receive(_frame(1.0 + i / 30), 2 + i)
    assert lt.close().frames == 3
    take = read_take(tmp_path / "t.mcap")
    assert len(take.skeleton) == 3 and take.meta.frame_rate == 30.0 and take.meta.subject == "unknown"
    assert take.meta.take == hello.get("take", 1)


def test_a_command_line_value_the_take_record_cannot_hold_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(InputError) as err:
        live.LiveTake(tmp_path / "t.mcap", {"subject": "caf\udce9"})  # a Latin-1 byte in a UTF-8 argv
    assert err.value.where == "--subject" and "UTF-8" in err.value.what
    assert list(tmp_path.iterdir()) == []


def test_frames_keep_their_arrival_order_when_the_wall_clock_steps_back(tmp_path):
    lt = live.LiveTake(tmp_path / "t.mcap", {})
    for i, recv_ns in enumerate([5_000, 6_000, 2_000, 7_000]):  # NTP stepped the clock back once
        lt.receive(_frame(1.0 + i / 30), recv_ns)
    assert lt.close().frames == 4
    take = read_take(tmp_path / "t.mcap")
    assert list(take.log_time_ns) == [5_000, 6_000, 6_000, 7_000]
    assert list(take.time_s.round(4)) == [0.0, 0.0333, 0.0667, 0.1]


# --- numeric options of the commands added since issue 9 (the audit) ---------------------------


@pytest.mark.parametrize(
    "args, what",
    [
        (["export", "baxter-csv", "x.derived.mcap", "--plan", "p", "-o", "x.csv", "--grippers", "nan"], "not a finite"),
        (["export", "baxter-csv", "x.derived.mcap", "--plan", "p", "-o", "x.csv", "--grippers", "101"], "is not in"),
        (["process", "x.mcap", "--batch", "1000000000"], "is not in [1, 1000]"),
        (["reprocess", "x", "--workers", "100000"], "is not in [1, 256]"),
        (["reprocess", "x", "--batch", "0"], "is not in [1, 1000]"),
        (["plan", "x.derived.mcap", "--name", "p", "--goal-offset", "1e9,0,0"], "must be in [-5, 5]"),
        (["plan", "x.derived.mcap", "--name", "p", "--start-offset", "0,nan,0"], "three numbers"),
        (["plan", "x.derived.mcap", "--name", "p", "--goal-rotate", "a:inf"], "AXIS:DEG"),
        (["plan", "x.derived.mcap", "--name", "p", "--goal-rotate", "a:1e9"], "must be in [-360, 360]"),
    ],
)
def test_every_numeric_option_is_finite_and_in_range(tmp_path, capsys, monkeypatch, args, what):
    monkeypatch.chdir(tmp_path)
    _one_line(capsys, args, what)
    assert list(tmp_path.iterdir()) == []


# --- files without chunk indexes --------------------------------------------------------------


def _unindexed(chunked: bool, payloads: list[bytes]) -> bytes:
    import io

    from mcap.writer import CompressionType, IndexType, Writer

    buf = io.BytesIO()
    w = Writer(
        buf,
        chunk_size=256,
        compression=CompressionType.NONE,
        use_chunking=chunked,
        index_types=IndexType.NONE,
        enable_data_crcs=False,  # the chunk CRC alone must catch a flip
    )
    w.start(profile="ros2", library="test")
    sid = w.register_schema(registry.POSE_STAMPED, "ros2msg", registry.definition(registry.POSE_STAMPED).encode())
    cid = w.register_channel("/p", "cdr", sid)
    for i, p in enumerate(payloads):
        w.add_message(cid, log_time=i, data=p, publish_time=i)
    w.finish()
    return buf.getvalue()


@pytest.mark.parametrize("chunked", [False, True])
def test_a_file_without_chunk_indexes_is_read_and_its_chunks_checked(processed, tmp_path, chunked):
    # such a file was handed to the mcap package's linear reader, which checks no chunk CRC
    payloads = read_mcap(processed[0]).channels["/ground_truth/pose"].payloads[:40]
    blob = _unindexed(chunked, payloads)
    path = tmp_path / "u.mcap"
    path.write_bytes(blob)
    got = read_mcap(path)
    assert got.channels["/p"].payloads == payloads and got.channels["/p"].log_time_ns.tolist() == list(range(40))
    if chunked:  # a flipped byte inside a chunk's records: refused by that chunk's CRC
        bad = bytearray(blob)
        at = blob.index(payloads[5])
        bad[at + 20] ^= 0x01
        path.write_bytes(bytes(bad))
        with pytest.raises(InputError, match="CRC"):
            read_mcap(path)


# --- issue 18: tracebacks -----------------------------------------------------------------


@pytest.mark.parametrize("command", ["process", "report", "reprocess"])
def test_a_config_nested_five_thousand_deep_is_one_line(processed, tmp_path, capsys, monkeypatch, command):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    monkeypatch.chdir(tmp_path)
    args = {
        "process": ["process", processed[0], "-o", tmp_path / "out", "--config", deep],
        "report": ["report", processed[0], "-o", tmp_path / "r.html", "--config", deep],
        "reprocess": ["reprocess", processed[0].parent, "--out", tmp_path / "out", "--config", deep],
    }[command]
    _one_line(capsys, args, "deep.toml", "nested too deeply")


def test_a_command_line_value_that_is_not_utf8_is_one_line(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_text("timestamp,SpineBase_x,SpineBase_y,SpineBase_z\n0.0,1,2,3\n")
    # a Latin-1 byte string in a UTF-8 argv: Python hands it over as lone surrogates
    _one_line(capsys, ["import", src, "-o", tmp_path / "t.mcap", "--subject", "\udcff\udcfe"], "--subject", "UTF-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.csv"]


@pytest.mark.parametrize(
    "args, what",
    [
        (["stream-synth", "127.0.0.1:5005", "--speed", "1e-300"], "is not in [0.001, 1000]"),
        (["record", "--listen", "[]:0", "-o", "x.mcap"], "is not HOST:PORT"),
        (["record", "--listen", "[::1:0", "-o", "x.mcap"], "is not HOST:PORT"),
        (["record", "--listen", "127.0.0.1:\uff11\uff12", "-o", "x.mcap"], "an ASCII port"),
        (["stream-synth", ":5005"], "is not HOST:PORT"),
        (["record", "--listen", "127.0.0.1:0", "-o", "x.mcap", "--max-jump", "61"], "is not in (0, 60]"),
        (["import", "x.csv", "-o", "x.mcap", "--max-jump", "86400"], "is not in (0, 60]"),
    ],
)
def test_options_that_would_overflow_or_name_another_address_are_refused(tmp_path, capsys, monkeypatch, args, what):
    monkeypatch.chdir(tmp_path)
    _one_line(capsys, args, what)
    assert list(tmp_path.iterdir()) == []


# --- issue 18: work and memory bounded by the file ------------------------------------------


def _take_at(stamps_ns, tmp_path: Path, name: str = "t.mcap") -> Path:
    from helpers.takes import make_frames

    from demoreel.schemas.layouts import KINECT_V2_JOINTS
    from demoreel.schemas.take import TakeMeta, write_take

    frames = make_frames(len(stamps_ns))
    frames = dataclasses.replace(frames, stamp_ns=np.asarray(stamps_ns, np.int64))
    return write_take(tmp_path / name, frames, KINECT_V2_JOINTS, TakeMeta())


def test_a_gap_of_three_hours_is_one_located_line_not_a_dense_grid(tmp_path, capsys):
    stamps = np.r_[np.arange(40) * 33_333_333, 3 * 3600 * 10**9 + np.arange(40) * 33_333_333]
    take = _take_at(stamps + 10**9, tmp_path)
    line = _one_line(capsys, ["process", take], "t.mcap:frame 40", "a gap of 2 h 59 min at 1.300 s", "split it")
    assert "more than 60 s between frames" in line


def test_windows_cost_what_the_records_cost(tmp_path):
    # 300 records packed into one window, then 300 more each 59 s apart: the padded block of
    # every window times the fullest one asked for 9 x 18,000 x 300 float64 (390 MB)
    import tracemalloc

    from demoreel.pipeline.clean.frames import arm_in_robot_frame
    from demoreel.pipeline.clean.windows import clean_windows
    from demoreel.schemas.layouts import KINECT_V2_JOINTS

    stamps = np.r_[np.arange(300) * 1000, 10**9 + np.arange(300) * 59 * 10**9]
    take = read_take(_take_at(stamps, tmp_path))
    arm, _ = arm_in_robot_frame(take.skeleton, KINECT_V2_JOINTS)
    tracemalloc.start()
    win, stats = clean_windows(arm, load_config().clean)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert stats.windows == win.windows.count > 35_000 and peak < 100 << 20


@pytest.mark.parametrize("stamp", [-1.5, -(2**31)])
def test_a_negative_device_time_is_refused_where_the_take_is_read(processed, tmp_path, stamp):
    # `process` wrote it as a derived file's log time: struct.error
    contents = read_mcap(processed[0])
    first = codec.decode(registry.SKELETON, contents.channels["/skeleton"].payloads[0])
    first.header.stamp = codec.stamp_msg(round(stamp * 1e9))
    payloads = [codec.encode(registry.SKELETON, first), *contents.channels["/skeleton"].payloads[1:]]
    bad = rewrite_mcap(contents, tmp_path / "t.mcap", payloads={"/skeleton": payloads})
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where == "/skeleton frame 0" and "is outside 0 to" in err.value.what


def _model_changed(**values):
    return _decoded_changed(registry.DMP_MODEL, lambda m: [setattr(m, k, v) for k, v in values.items()])


@pytest.mark.parametrize(
    "values, what",
    [
        ({"tau": 1e9}, "lie outside the windows"),
        ({"dt": 1e-9}, "dt_s 1e-09 is not in [0.001, 0.5]"),
        ({"k_gain": 1e300}, "k_gain 1e+300 is not in [1, 10000]"),
        ({"d_gain": -3.0}, "d_gain -3 is not in [0, 1000]"),
        ({"alpha": 1e6}, "alpha 1e+06 is not -ln(phase_at_tau)"),
    ],
)
def test_a_dmp_model_is_bounded_like_the_config_before_planning_allocates(processed, tmp_path, capsys, values, what):
    # `plan` and `experiments` allocated 18 GB, failed an SVD or raised ValueError
    derived = processed[1]
    bad = _derived_with(derived, tmp_path / "pick.derived.mcap", "/dmp/model", _model_changed(**values))
    with pytest.raises(InputError) as err:
        read_derived(bad)
    assert err.value.where == "/dmp/model" and what in err.value.what, err.value
    _one_line(capsys, ["plan", bad, "--name", "x", "--goal-offset", "0,0.1,0"], "/dmp/model", what)
    _one_line(capsys, ["experiments", bad], "/dmp/model", what)


def test_a_demonstration_too_long_for_its_plans_gets_no_dmp(processed):
    from demoreel.pipeline.dmp.learn import DemonstrationError, joint_demonstration, learn

    d = read_derived(processed[1])
    demo = joint_demonstration(d.ik_joint_states, d.ik_status, d.windows)
    config = dataclasses.replace(load_config().dmp, dt_s=demo.time_s[-1] / 100_001)
    with pytest.raises(DemonstrationError, match="more than 100000"):
        learn(demo, config)


# --- issue 18: inconsistent derived files ----------------------------------------------------


def _histograms_changed(change):
    from demoreel.pipeline.derived.codec import decode_histograms, encode_histograms

    def edit(payloads: list[bytes]) -> list[bytes]:
        hists = decode_histograms(payloads[0])
        change(hists)
        msg = codec.decode(registry.HISTOGRAM_SET, payloads[0])
        return [encode_histograms(hists, codec.stamp_ns_of(msg.header.stamp), msg.windows)]

    return edit


def _set_edge(hists, name, at, value):
    hists[name].bin_edges[at] = value


def _add_count(hists, name):
    hists[name].counts[0] += 1


@pytest.mark.parametrize(
    "change, what",
    [
        (lambda h: _set_edge(h, "discarded_fraction", 3, np.nan), "bin edges that are not finite and increasing"),
        (lambda h: _set_edge(h, "std/wrist/x", 1, 5.0), "bin edges that are not finite and increasing"),
        (lambda h: _add_count(h, "range/hand/z"), "counts"),
        (lambda h: _add_count(h, "discarded_fraction"), "counts"),
    ],
)
def test_histograms_that_do_not_fit_the_windows_are_refused(processed, tmp_path, change, what):
    bad = _derived_with(processed[1], tmp_path / "pick.derived.mcap", "/clean/histograms", _histograms_changed(change))
    with pytest.raises(InputError) as err:
        read_derived(bad)
    assert err.value.where.startswith("/clean/histograms ") and what in err.value.what


def test_a_provenance_whose_window_length_differs_from_the_windows_is_refused(processed, tmp_path):
    contents = read_mcap(processed[1])
    config = json.loads(contents.metadata["provenance"]["config"])
    config["clean"]["window_s"] = 0.25
    bad = _with_metadata(processed[1], tmp_path / "pick.derived.mcap", "provenance", config=json.dumps(config))
    with pytest.raises(InputError, match=r"windows of 0.5 s, but the provenance config's window_s is 0.25 s"):
        read_derived(bad)


def test_a_derived_file_without_its_takes_sha256_is_refused(processed, tmp_path, capsys):
    take, derived = processed
    contents = read_mcap(derived)
    prov = {k: v for k, v in contents.metadata["provenance"].items() if k != "input_sha256"}
    bad = rewrite_mcap(contents, tmp_path / "pick.derived.mcap", metadata={**contents.metadata, "provenance": prov})
    _one_line(capsys, ["inspect", take, "--at", "1", "--derived", bad], "provenance", "names no input_sha256")
    _one_line(capsys, ["inspect", take, "--at", "1", "--derived", bad, "--json"], "names no input_sha256")


def test_a_derived_file_on_a_shifted_time_base_is_refused(processed, tmp_path, capsys):
    # every derived number would sit beside the wrong frames in inspect, report and view
    take, derived = processed
    contents = read_mcap(take)
    shifted = []
    for p in contents.channels["/skeleton"].payloads:
        m = codec.decode(registry.SKELETON, p)
        m.header.stamp = codec.stamp_msg(codec.stamp_ns_of(m.header.stamp) + 5 * 10**9)
        shifted.append(codec.encode(registry.SKELETON, m))
    gt = []
    for p in contents.channels["/ground_truth/pose"].payloads:
        m = codec.decode(registry.POSE_STAMPED, p)
        m.header.stamp = codec.stamp_msg(codec.stamp_ns_of(m.header.stamp) + 5 * 10**9)
        gt.append(codec.encode(registry.POSE_STAMPED, m))
    moved = rewrite_mcap(contents, tmp_path / "pick.mcap", payloads={"/skeleton": shifted, "/ground_truth/pose": gt})
    _with_metadata(derived, tmp_path / "pick.derived.mcap", "provenance", input_sha256=sha256_file(moved))
    _one_line(capsys, ["inspect", moved, "--at", "1"], "/clean/windows", "not its time base")
    assert main(["report", str(moved), "-o", str(tmp_path / "r.html")]) == 1  # its row says why


# --- issue 18: what a take holds ---------------------------------------------------------------


def test_a_skeleton_channel_of_another_definition_is_refused(processed, tmp_path):
    contents = read_mcap(processed[0])
    sk = contents.channels["/skeleton"]
    contents.channels["/skeleton"] = dataclasses.replace(sk, definition=sk.definition + "\nuint8 extra\n")
    bad = rewrite_mcap(contents, tmp_path / "t.mcap")
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where == "/skeleton" and "another definition" in err.value.what


def test_a_ground_truth_of_another_take_is_refused(processed, tmp_path):
    from demoreel.recorder.synthetic import synthesize

    # a pour's truth inside a pick-place take gave a 16 cm / 89 deg "accuracy"
    pour = synthesize("pour", seed=4, duration_s=6).ground_truth
    contents = read_mcap(processed[0])
    bad = rewrite_mcap(contents, tmp_path / "t.mcap", payloads={"/ground_truth/pose": codec.encode_pose_series(pour)})
    with pytest.raises(InputError) as err:
        read_take(bad)
    assert err.value.where == "/ground_truth/pose" and "the ground truth of another take" in err.value.what


# --- issue 18: one bad file is one error row -----------------------------------------------------


def _plan_lacking_a_joint(payloads: list[bytes]) -> list[bytes]:
    from demoreel.pipeline.derived.codec import decode_plan, encode_plan

    plan = decode_plan(payloads[0])
    short = dataclasses.replace(
        plan, joint_names=plan.joint_names[:-1], positions=plan.positions[:, :-1], velocities=None
    )
    return [encode_plan(short)]


def _joint_states_lacking_a_joint(payloads: list[bytes]) -> list[bytes]:
    from demoreel.pipeline.derived.codec import decode_joint_states, encode_joint_states

    js = decode_joint_states(payloads)
    return encode_joint_states(dataclasses.replace(js, name=js.name[:-1], position=js.position[:, :-1]))


@pytest.mark.parametrize(
    "topic, change",
    [("/dmp/plan/reproduce", _plan_lacking_a_joint), ("/ik/joint_states", _joint_states_lacking_a_joint)],
)
def test_a_derived_file_lacking_a_joint_is_its_rows_error(processed, tmp_path, capsys, topic, change):
    take = tmp_path / "pick.mcap"
    take.write_bytes(processed[0].read_bytes())
    _derived_with(processed[1], tmp_path / "pick.derived.mcap", topic, change)
    other = tmp_path / "other.mcap"
    other.write_bytes(processed[0].read_bytes())
    # one take: exit 1 with its error row (it was 2); two: the archive page is written
    assert main(["report", str(take), "-o", str(tmp_path / "one.html")]) == 1
    assert "not Baxter's right-arm joints" in capsys.readouterr().err
    assert main(["report", str(take), str(other), "-o", str(tmp_path / "two.html")]) == 1
    assert (tmp_path / "one.html").is_file() and (tmp_path / "two.html").is_file()


def test_reprocess_of_an_archive_with_a_derived_file_lacking_a_joint_writes_its_report(processed, tmp_path, capsys):
    archive = tmp_path / "archive"
    archive.mkdir()
    take = archive / "pick.mcap"
    take.write_bytes(processed[0].read_bytes())
    _derived_with(processed[1], archive / "pick.derived.mcap", "/ik/joint_states", _joint_states_lacking_a_joint)
    (archive / "other.mcap").write_bytes(processed[0].read_bytes())
    out = archive  # the derived files beside their takes: the bad one is up to date, and read
    # the bad file is its take's error row: the other take is processed, the summary and the
    # report are written, and the exit status says a take failed (1), not that the run did (2)
    assert main(["reprocess", str(archive), "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "pick" in err and "Traceback" not in err
    assert (out / "report.html").is_file() and (out / "summary.csv").is_file()
    rows = (out / "summary.csv").read_text().splitlines()
    assert len(rows) == 3  # the header and both takes


def test_process_json_is_json(processed, tmp_path, capsys):
    take = tmp_path / "pick.mcap"
    take.write_bytes(processed[0].read_bytes())
    (tmp_path / "no-ik.toml").write_text("[ik]\nenabled = false\n")
    assert main(["process", str(take), "--config", str(tmp_path / "no-ik.toml"), "--json"]) == 0

    def refuse(name: str):
        raise AssertionError(f"{name} is not JSON")

    doc = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert doc[0]["windows"] > 0
