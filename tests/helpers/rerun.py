"""Reading back what a recording holds: Rerun's own tools over an ``.rrd``."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from pathlib import Path

RERUN = Path(sys.executable).parent / "rerun"


def verify(rrd: Path) -> None:
    proc = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


def read_rrd(rrd: Path):
    """(recordings, blueprints, {entity: {timeline: rows}}, {entity: [temporal chunks]})."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    recs, bps = reader.recordings(), reader.blueprints()
    rows: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    chunks: dict[str, list] = defaultdict(list)
    for c in reader.stream(store=recs[0]):
        if c.is_static:
            rows[c.entity_path]["static"] += c.num_rows
        else:
            for tl in c.timeline_names:
                rows[c.entity_path][tl] += c.num_rows
            chunks[c.entity_path].append(c.to_record_batch())
    return recs, bps, rows, chunks
