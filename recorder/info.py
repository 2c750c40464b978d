"""What is in a take or derived file: channels, duration, layout, metadata, tracking, gaps.

Light on purpose (``demoreel info`` must answer quickly): numpy and the MCAP reader only, no
torch, no rerun.
"""

from __future__ import annotations

import json
from pathlib import Path

from demoreel.schemas.errors import untrusted_json
from demoreel.schemas.layouts import RIGHT_ARM_JOINTS
from demoreel.schemas.reader import read_mcap
from demoreel.schemas.take import GAP_S, SKELETON_TOPIC, frame_gaps, take_from_contents, tracking_fractions


def take_info(path: str | Path, *, gap_s: float = GAP_S) -> dict:
    """Summarise an MCAP file demoreel wrote; a JSON-able dict.

    Keys: ``file``, ``size_bytes``, ``kind`` (``take``, ``derived`` or ``mcap``), ``channels``
    (topic, type, messages, rate_hz over log time, first/last log time ns), ``metadata`` (every
    record; JSON values decoded). A take adds ``duration_s`` (device time, first to last frame),
    ``frames``, ``layout``, ``joints``, ``frame_id``, ``tracking`` (per right-arm joint: the
    fraction of frames Tracked, Inferred, NotTracked), ``gap_threshold_s`` and ``gaps`` (consecutive frames more than
    ``gap_s`` apart: after which frame, from/to in seconds since the first frame, length) and
    ``warnings``. Bad or broken files raise ``InputError``.
    """
    path = Path(path)
    contents = read_mcap(path)
    channels = []
    for topic, ch in sorted(contents.channels.items()):
        t = ch.log_time_ns
        span = (t[-1] - t[0]) / 1e9 if len(t) > 1 else 0.0
        channels.append(
            {
                "topic": topic,
                "type": ch.typename,
                "messages": len(t),
                "rate_hz": round((len(t) - 1) / span, 3) if span > 0 else None,
                "first_log_time_ns": int(t[0]) if len(t) else None,
                "last_log_time_ns": int(t[-1]) if len(t) else None,
            }
        )
    info: dict = {
        "file": str(path),
        "size_bytes": path.stat().st_size,
        "kind": "mcap",
        "channels": channels,
        "metadata": {name: _decoded(rec) for name, rec in sorted(contents.metadata.items())},
        "warnings": [],
    }
    is_take = SKELETON_TOPIC in contents.channels and not path.name.endswith(".derived.mcap")
    if not is_take:
        if path.name.endswith(".derived.mcap") or "provenance" in contents.metadata:
            info["kind"] = "derived"
        return info

    take = take_from_contents(contents)
    sk = take.skeleton
    stamp_s = (sk.stamp_ns - sk.stamp_ns[0]) / 1e9
    info.update(
        {
            "kind": "take",
            "frames": len(sk),
            "duration_s": round(float(stamp_s[-1]), 6),
            "layout": sk.layout,
            "joints": len(take.joint_names),
            "frame_id": sk.frame_id,
            "ground_truth": take.ground_truth is not None,
            "tracking": tracking_fractions(sk.tracking_state, take.joint_names),
            "gap_threshold_s": gap_s,
            "gaps": frame_gaps(stamp_s, gap_s),
        }
    )
    if info["gaps"]:
        longest = max(g["length_s"] for g in info["gaps"])
        info["warnings"].append(
            f"{len(info['gaps'])} gap(s) longer than {gap_s:g} s between frames (longest {longest:.3f} s)"
        )
    missing = [j for j in RIGHT_ARM_JOINTS if j not in take.joint_names]
    if missing:
        info["warnings"].append(f"layout {sk.layout} lacks right-arm joints {', '.join(missing)}")
    return info


def _decoded(record: dict[str, str]) -> dict:
    """Metadata values as written; those that hold a JSON object or list, decoded."""
    out = {}
    for key, value in record.items():
        if value[:1] in ("{", "["):
            try:
                out[key] = untrusted_json(value)
                continue
            except ValueError:
                pass
        out[key] = value
    return out


def format_info(info: dict) -> str:
    """The human-readable report ``demoreel info`` prints."""
    lines = [f"{info['file']}  ({info['kind']}, {_size(info['size_bytes'])})"]
    if info["kind"] == "take":
        lines.append(
            f"duration {info['duration_s']:.3f} s, {info['frames']} frames, layout {info['layout']} "
            f"({info['joints']} joints), camera frame {info['frame_id']}"
        )
    lines.append("channels:")
    width = max((len(c["topic"]) for c in info["channels"]), default=0)
    twidth = max((len(c["type"]) for c in info["channels"]), default=0)
    for c in info["channels"]:
        rate = f"{c['rate_hz']:8.3f} Hz" if c["rate_hz"] is not None else "       - Hz"
        lines.append(f"  {c['topic']:<{width}}  {c['type']:<{twidth}}  {c['messages']:>8} msgs {rate}")
    lines.append("metadata:")
    for name, rec in info["metadata"].items():
        lines.append(f"  {name}:")
        for key, value in rec.items():
            text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
            lines.append(f"    {key} = {text if len(text) <= 100 else text[:97] + '...'}")
    if info["kind"] == "take":
        lines.append("right arm tracking:   tracked  inferred  not-tracked")
        for name, f in info["tracking"].items():
            lines.append(
                f"  {name:<14} {100 * f['tracked']:8.1f}%  {100 * f['inferred']:7.1f}%  {100 * f['not_tracked']:10.1f}%"
            )
        if not info["gaps"]:
            lines.append(f"gaps > {info['gap_threshold_s']:g} s: none")
    for w in info["warnings"]:
        lines.append(f"warning: {w}")
    for g in info.get("gaps", []):
        lines.append(
            f"  gap {g['from_s']:.3f} s -> {g['to_s']:.3f} s ({g['length_s']:.3f} s) after frame {g['after_frame']}"
        )
    return "\n".join(lines)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"
