"""Live recording: body-tracker frames over UDP into a take, written as they arrive.

- :mod:`~demoreel.recorder.live.wire` the wire format: one JSON object per datagram
- :mod:`~demoreel.recorder.live.take` :class:`LiveTake`, the take being written, and its stats
- :mod:`~demoreel.recorder.live.udp` the recorder's socket loop and a real-time sender
- :mod:`~demoreel.recorder.live.episodes` a session of episodes, one take each, and its commands
- :mod:`~demoreel.recorder.live.keys` keys of a terminal as the session's commands
"""

from demoreel.recorder.live.episodes import END, RERECORD, STOP, EpisodeEvent, SessionStats, record_episodes
from demoreel.recorder.live.keys import TerminalKeys, key_command
from demoreel.recorder.live.take import FLUSH_INTERVAL_S, MAX_JUMP_S, LiveTake, Received, RecordStats
from demoreel.recorder.live.udp import record_udp, send_frames
from demoreel.recorder.live.wire import Frame, Hello, Malformed, frame_datagrams, parse_datagram

__all__ = [
    "END",
    "FLUSH_INTERVAL_S",
    "MAX_JUMP_S",
    "RERECORD",
    "STOP",
    "EpisodeEvent",
    "Frame",
    "Hello",
    "LiveTake",
    "Malformed",
    "Received",
    "RecordStats",
    "SessionStats",
    "TerminalKeys",
    "frame_datagrams",
    "key_command",
    "parse_datagram",
    "record_episodes",
    "record_udp",
    "send_frames",
]
