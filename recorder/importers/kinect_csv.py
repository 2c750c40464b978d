"""Import the CSV files the thesis's modified BodyBasics recorder saved.

Format (docs/formats/kinect-csv.md): one header row; a time column ``timestamp`` (seconds) or
``time_ticks`` (Kinect 100 ns ticks; taken when both are present); per recorded joint
``<Joint>_x``, ``<Joint>_y``, ``<Joint>_z`` (metres, camera frame) and optionally
``<Joint>_state`` (0 NotTracked, 1 Inferred, 2 Tracked; a missing column means Tracked); an
optional ``body_id`` column. Joint names are Kinect v2 ``JointType`` names, matched
case-insensitively; any subset that holds SpineBase, WristRight, HandRight and ThumbRight.
Other columns are ignored.

One body is imported (a take follows one person): the N-th distinct ``body_id`` in order of
appearance, the first by default; the other bodies' rows are dropped and counted. Its device
times increase, from 0, by at most ``max_jump_s`` (60 s) from row to row.

The file is read in one vectorised pass (pandas); only when something is wrong is the first bad
cell located, so the error names its line and column.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from demoreel.schemas.arrays import MAX_GAP_S, MAX_POSITION_M, MAX_STAMP_NS, NS, SkeletonFrames, within_position_bound
from demoreel.schemas.errors import InputError, read_text_input
from demoreel.schemas.layouts import (
    KINECT_V2,
    KINECT_V2_CAMERA_FRAME,
    KINECT_V2_JOINTS,
    NOT_TRACKED,
    REQUIRED_JOINTS,
    TRACKED,
)

TIME_COLUMNS = ("time_ticks", "timestamp")  # preference order
BODY_COLUMNS = ("body_id", "body")
_JOINT_COLUMN = re.compile(r"^(?P<joint>.+)_(?P<axis>x|y|z|state)$")
_BY_LOWER = {name.lower(): i for i, name in enumerate(KINECT_V2_JOINTS)}


@dataclass(frozen=True)
class CsvColumns:
    """Where things are in the header: positions of columns, 0-based.

    Attributes
    ----------
    names : the header's column names as written
    time : the time column, and whether it holds ticks (else seconds)
    body : the body id column or None
    xyz : joint index -> (x, y, z) column positions
    state : joint index -> state column position
    """

    names: tuple[str, ...]
    time: int
    time_is_ticks: bool
    body: int | None
    xyz: dict[int, tuple[int, int, int]]
    state: dict[int, int]


def looks_like_kinect_csv(head: str) -> bool:
    """True when the first line of ``head`` is a header with a time and a joint column."""
    first = head.lstrip("\ufeff").split("\n", 1)[0].lower()
    cells = {c.strip().strip('"') for c in first.split(",")}
    return bool(cells & set(TIME_COLUMNS)) and any(_JOINT_COLUMN.match(c) for c in cells)


def parse_header(path: Path, line: str) -> CsvColumns:
    """Map the header row to columns; ``InputError`` at ``line 1`` for anything unusable."""
    names = tuple(c.strip() for c in next(csv.reader([line])))
    lower = [n.lower() for n in names]
    seen: dict[str, int] = {}
    for pos, name in enumerate(lower):
        if name in seen:
            raise InputError(
                path,
                "line 1",
                f"column {pos + 1} {names[pos]!r} repeats column "
                f"{seen[name] + 1} {names[seen[name]]!r} (names are case-insensitive)",
            )
        seen[name] = pos
    time_col = next((t for t in TIME_COLUMNS if t in seen), None)
    if time_col is None:
        raise InputError(path, "line 1", "no time column: need 'timestamp' (seconds) or 'time_ticks' (100 ns ticks)")
    axes: dict[int, dict[str, int]] = {}
    for pos, name in enumerate(lower):
        m = _JOINT_COLUMN.match(name)
        if m is None:
            continue
        joint = _BY_LOWER.get(m["joint"])
        if joint is None:
            raise InputError(
                path,
                "line 1",
                f"column {pos + 1} {names[pos]!r}: {names[pos].rsplit('_', 1)[0]!r} is not a Kinect v2 joint",
            )
        axes.setdefault(joint, {})[m["axis"]] = pos
    for joint, have in sorted(axes.items()):
        missing = [a for a in "xyz" if a not in have]
        if missing:
            jn = KINECT_V2_JOINTS[joint]
            raise InputError(path, "line 1", f"joint {jn} has no column " + ", ".join(f"{jn}_{a}" for a in missing))
    absent = [j for j in REQUIRED_JOINTS if KINECT_V2_JOINTS.index(j) not in axes]
    if absent:
        raise InputError(
            path,
            "line 1",
            "missing required joints: " + ", ".join(absent) + f" (a take needs {', '.join(REQUIRED_JOINTS)})",
        )
    body = next((seen[b] for b in BODY_COLUMNS if b in seen), None)
    return CsvColumns(
        names=names,
        time=seen[time_col],
        time_is_ticks=time_col == "time_ticks",
        body=body,
        xyz={j: (a["x"], a["y"], a["z"]) for j, a in sorted(axes.items())},
        state={j: a["state"] for j, a in sorted(axes.items()) if "state" in a},
    )


class _Problems:
    """The earliest bad cell found so far, by (line, column): the one the error names.

    ``line_of`` maps a row of the table being checked to its line in the file (the rows of
    one body are a subset of the file's)."""

    def __init__(self, line_of: np.ndarray) -> None:
        self.first: tuple[int, int, str] | None = None
        self.line_of = line_of

    def add(self, bad: np.ndarray, col: int, message: Callable[[int], str]) -> None:
        """``bad`` is a (N,) mask over rows; ``message(row)`` describes the first bad row."""
        rows = np.flatnonzero(bad)
        if len(rows):
            cand = (int(self.line_of[rows[0]]), col)
            if self.first is None or cand < self.first[:2]:
                self.first = (*cand, message(int(rows[0])))

    def raise_first(self, path: Path) -> None:
        """``InputError`` at the first problem's line."""
        if self.first is not None:
            line, _, what = self.first
            raise InputError(path, f"line {line}", what)


def _numeric(frame: pd.DataFrame, col: int, problems: _Problems, names: Sequence[str]) -> np.ndarray:
    """Column ``col`` as float64 (NaN where empty); text cells are reported as problems."""
    raw = frame[col]
    if raw.dtype.kind in "fiub":
        return raw.to_numpy(np.float64)
    values = pd.to_numeric(raw, errors="coerce")
    text = (values.isna() & raw.notna()).to_numpy()
    cells = raw.to_numpy()
    problems.add(text, col, lambda r: f"column {names[col]}: {str(cells[r])!r} is not a number")
    return values.to_numpy(np.float64)


def _read_table(path: Path) -> tuple[CsvColumns, pd.DataFrame, np.ndarray]:
    """The header's columns, the rows as a frame (columns by position) and a (N,) mask of the
    rows that are blank lines. Trailing blank lines are dropped: an editor's habit."""
    text = read_text_input(path)
    cols = parse_header(path, text.split("\n", 1)[0].rstrip("\r"))
    try:
        table = pd.read_csv(
            io.StringIO(text),
            header=0,
            names=range(len(cols.names)),
            skip_blank_lines=False,
            skipinitialspace=True,
            low_memory=False,
            # body ids as written: parsed as float64 they lose the low bits of 64-bit ids,
            # and an error would quote pandas' rendering ('2e+64') instead of the file's text
            dtype=None if cols.body is None else {cols.body: str},
        )
    except pd.errors.ParserError as err:
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(err))
        if m is None:
            raise InputError(path, "", f"cannot parse CSV ({err})") from None
        raise InputError(path, f"line {m[2]}", f"{m[3]} fields, the header has {m[1]}") from None
    filled = table.notna().any(axis=1).to_numpy()
    n = int(np.flatnonzero(filled)[-1]) + 1 if filled.any() else 0
    if n == 0:
        raise InputError(path, "line 2", "no frames after the header")
    return cols, table.iloc[:n], ~filled[:n]


def _stamps(
    table: pd.DataFrame, cols: CsvColumns, problems: _Problems, line_of: np.ndarray, max_jump_s: float
) -> np.ndarray:
    """(N,) int64 device time in ns; missing, negative, fractional-tick and non-increasing
    stamps, and a step longer than ``max_jump_s``, are problems (``line_of``: each row's line)."""
    c, name = cols.time, cols.names[cols.time]
    t = _numeric(table, c, problems, cols.names)
    problems.add(~np.isfinite(t), c, lambda r: f"column {name}: no time stamp")
    per_unit = 100 if cols.time_is_ticks else NS
    limit = MAX_STAMP_NS / per_unit
    problems.add(
        (t < 0) | (t > limit), c, lambda r: f"column {name}: {t[r]:g} is outside the 0 to {limit:g} a stamp can hold"
    )
    t_ok = np.clip(np.nan_to_num(t), 0, limit)  # the problems above are reported; no overflow here
    if cols.time_is_ticks:
        problems.add(
            np.isfinite(t) & (t != np.round(t)), c, lambda r: f"column {name}: {t[r]!r} ticks is not a whole number"
        )
        stamp_ns = t_ok.astype(np.int64) * 100
    else:
        stamp_ns = np.round(t_ok * 1e9).astype(np.int64)
    step = np.diff(stamp_ns)
    unit = "ticks" if cols.time_is_ticks else "s"
    raw = table[c].to_numpy()  # the cells as written: ticks beyond 2**53 lose digits as floats

    def not_after(r: int) -> str:
        """Row ``r``'s stamp is not after row ``r - 1``'s: it repeats it, or goes back from it."""
        this, before, line = str(raw[r]).strip(), str(raw[r - 1]).strip(), int(line_of[r - 1])
        if this == before or t[r] == t[r - 1]:
            return f"time stamp {this} {unit} repeats the one on line {line} (stamps must increase)"
        if step[r - 1] == 0:
            return f"time stamp {this} {unit} is the same nanosecond as line {line}'s {before} {unit}"
        return f"time stamp {this} {unit} goes back (line {line} has {before})"

    problems.add(np.r_[False, step <= 0], c, not_after)
    problems.add(
        np.r_[False, step > round(max_jump_s * NS)],
        c,
        lambda r: (
            f"time stamp {t[r]:g} {unit} is {step[r - 1] / NS:g} s after line {int(line_of[r - 1])}'s, more than "
            f"--max-jump {max_jump_s:g} s: not one take (a tracker gives no such time)"
        ),
    )
    return stamp_ns


def _bodies(table: pd.DataFrame, cols: CsvColumns, problems: _Problems, body: int) -> tuple[np.ndarray, np.ndarray]:
    """(N,) uint64 body id of each row and the (N,) bool rows of body ``body`` (the N-th
    distinct id in order of appearance); without a body column, all rows are body 0."""
    n = len(table)
    if cols.body is None:
        ids = np.zeros(n, np.uint64)
    else:
        # exact: float64 drops the low bits of 64-bit ids, and an id past 64 bits does not fit
        text = table[cols.body].astype(str).str.strip().to_numpy()
        distinct, inverse = np.unique(text, return_inverse=True)
        values = [_body_id(x) for x in distinct]  # a handful of distinct ids, not one per row
        bad = np.array([v is None for v in values])[inverse]
        name = cols.names[cols.body]
        problems.add(bad, cols.body, lambda r: f"column {name}: {text[r]!r} is not a body id")
        ids = np.array([0 if v is None else v for v in values], np.uint64)[inverse]
    order = list(dict.fromkeys(ids.tolist()))
    if problems.first is None and not body < len(order):
        raise InputError(
            "command line",
            "--body",
            f"no body {body}: the file has {len(order)} (numbered from 0 in order of appearance)",
        )
    keep = ids == np.uint64(order[body]) if body < len(order) else np.ones(n, bool)
    return ids, keep


def _body_id(text: str) -> int | None:
    """An unsigned 64-bit body id written as ``text`` (``7``, ``7.0``), None when it is not one."""
    try:
        value = int(text)
    except ValueError:
        try:
            f = float(text)
        except ValueError:
            return None
        if not (np.isfinite(f) and f == np.round(f)) or abs(f) >= 2.0**64:
            return None
        value = int(f)
    return value if 0 <= value < 2**64 else None


def _joints(table: pd.DataFrame, cols: CsvColumns, problems: _Problems) -> tuple[np.ndarray, np.ndarray]:
    """(N, 25, 3) float32 positions and (N, 25) uint8 states of the full Kinect v2 layout."""
    n, names = len(table), cols.names
    positions = np.full((n, len(KINECT_V2_JOINTS), 3), np.nan, np.float32)
    states = np.full((n, len(KINECT_V2_JOINTS)), NOT_TRACKED, np.uint8)

    def bad_state(r: int, s: np.ndarray, c: int) -> str:
        what = "no tracking state" if np.isnan(s[r]) else f"{s[r]:g} is not a tracking state"
        return f"column {names[c]}: {what} (0 NotTracked, 1 Inferred, 2 Tracked)"

    def bad_position(r: int, v: np.ndarray, c: int, j: int) -> str:
        if not np.isnan(v[r]) and not within_position_bound(v[r]):
            return f"column {names[c]}: {v[r]:g} is not a position (more than {MAX_POSITION_M:g} m from the camera)"
        what = "no number (empty or NaN)" if np.isnan(v[r]) else f"{v[r]:g}"
        how = "tracked" if states[r, j] == TRACKED else "inferred"
        return f"column {names[c]}: {what} but {KINECT_V2_JOINTS[j]} is {how} (state {states[r, j]})"

    for j, c in cols.state.items():
        s = _numeric(table, c, problems, names)
        ok = np.isin(s, (0, 1, 2))
        problems.add(~ok, c, partial(bad_state, s=s, c=c))
        states[:, j] = np.where(ok, s, NOT_TRACKED).astype(np.uint8)
    for j, xyz in cols.xyz.items():
        if j not in cols.state:
            states[:, j] = TRACKED
        tracked = states[:, j] != NOT_TRACKED
        for axis, c in enumerate(xyz):
            v = _numeric(table, c, problems, names)
            # Kinect writes NaN for joints it does not track; anywhere else NaN is an error, and
            # a number beyond MAX_POSITION_M (inf, or more than float32 holds) never a position
            problems.add(
                (~np.isfinite(v) & tracked) | (~np.isnan(v) & ~within_position_bound(v)),
                c,
                partial(bad_position, v=v, c=c, j=j),
            )
            # checked above; NaN in place of a number float32 cannot hold, so the cast never overflows
            positions[:, j, axis] = np.where(within_position_bound(v), v, np.nan)
    return positions, states


def read_kinect_csv(path: str | Path, *, body: int = 0, max_jump_s: float = MAX_GAP_S) -> tuple[SkeletonFrames, int]:
    """Read a Kinect CSV into frames of the full Kinect v2 layout, of one body.

    Parameters
    ----------
    body : which body: the N-th distinct ``body_id`` in order of appearance (0, the first)
    max_jump_s : the longest step between the body's consecutive rows

    Returns
    -------
    SkeletonFrames with N frames of the 25 Kinect v2 joints: ``positions`` (N, 25, 3) float32
    in metres, camera frame; joints absent from the file are NaN with state 0 NotTracked.
    ``stamp_ns`` from the time column; ``body_id`` from ``body_id`` (else 0). And the number of
    rows of other bodies, dropped.

    Raises
    ------
    InputError naming the line (and column) of the first problem: empty file, bad header,
    text or NaN where a number is needed, a state other than 0/1/2, a time stamp that does not
    increase or jumps more than ``max_jump_s``.
    """
    path = Path(path)
    cols, table, blank = _read_table(path)
    problems = _Problems(np.arange(len(table)) + 2)
    problems.add(blank, -1, lambda r: "empty line")
    ids, keep = _bodies(table, cols, problems, body)
    if not keep.all():
        table = table.iloc[keep]
        problems.line_of = problems.line_of[keep]
    line_of = problems.line_of
    stamp_ns = _stamps(table, cols, problems, line_of, max_jump_s)
    positions, states = _joints(table, cols, problems)
    problems.raise_first(path)
    frames = SkeletonFrames(
        stamp_ns=stamp_ns,
        body_id=ids[keep],
        positions=positions,
        tracking_state=states,
        layout=KINECT_V2,
        frame_id=KINECT_V2_CAMERA_FRAME,
    )
    return frames, int((~keep).sum())
