"""Live recording: body-tracker frames over UDP into a take, written as they arrive.

- :mod:`~demoreel.recorder.live.wire` the wire format: one JSON object per datagram
- :mod:`~demoreel.recorder.live.take` :class:`LiveTake`, the take being written, and its stats
- :mod:`~demoreel.recorder.live.udp` the recorder's socket loop and a real-time sender
"""

from demoreel.recorder.live.take import FLUSH_INTERVAL_S, MAX_JUMP_S, LiveTake, RecordStats
from demoreel.recorder.live.udp import LiveStatus, record_udp, send_frames
from demoreel.recorder.live.wire import Frame, Hello, Malformed, frame_datagrams, parse_datagram

__all__ = [
    "FLUSH_INTERVAL_S",
    "MAX_JUMP_S",
    "Frame",
    "Hello",
    "LiveStatus",
    "LiveTake",
    "Malformed",
    "RecordStats",
    "frame_datagrams",
    "parse_datagram",
    "record_udp",
    "send_frames",
]
