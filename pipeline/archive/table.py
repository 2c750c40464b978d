"""An archive's summary: one row per take, written as ``summary.parquet`` and ``summary.csv``.

Columns, in order (:data:`ROW_COLUMNS`):

- ``take``, ``derived``: absolute paths; ``status`` (:data:`STATUSES`); ``error``: the failure,
  one line (``FILE:PLACE: what``, as ``demoreel`` prints it), empty otherwise;
- the take's statistics, :meth:`~demoreel.pipeline.summary.TakeSummary.row` in
  :data:`~demoreel.pipeline.summary.COLUMNS` order (empty for a take that has none): a stage
  that adds columns there adds them here;
- the derived file's provenance: ``input_sha256``, ``config_sha256``, ``code_version``,
  ``made_at`` (the take's digest alone for a take that has no derived file);
- this run's work on the take, empty when it was up to date or carried over from the last
  summary: ``worker`` (``HOST:PID``), ``batch`` (its task's number), ``batch_takes``,
  ``batch_wall_s`` and ``batch_cpu_s`` (the whole task's wall-clock and CPU seconds: the IK of a
  batch is one solve, so a take's own share is not measured).

Both files are written under temporary names, then renamed; the Parquet footer's metadata
carries :data:`~demoreel.schemas.outputs.SUMMARY_PARQUET_KEY`, so the output policy tells a
summary from any other file by its content.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from demoreel.pipeline.summary import COLUMNS
from demoreel.schemas.atomic import temp_path_for
from demoreel.schemas.errors import InputError
from demoreel.schemas.outputs import SUMMARY_CSV_HEADER, SUMMARY_PARQUET_KEY

if TYPE_CHECKING:
    import pyarrow as pa

Value = str | int | float | bool | None

PROCESSED = "processed"  # its derived file was written by this run
UP_TO_DATE = "up-to-date"  # its derived file was already made from these take bytes, config and code
FAILED = "failed"  # the take is at fault (unreadable, not a take, rejected by a stage): same bytes, same failure
ERROR = "error"  # the run failed it (a worker died, the output is blocked, a bug): retried by the next run
STATUSES = (PROCESSED, UP_TO_DATE, FAILED, ERROR)

HEAD_COLUMNS = ("take", "derived", "status", "error")
PROVENANCE_COLUMNS = ("input_sha256", "config_sha256", "code_version", "made_at")
TIMING_COLUMNS = ("worker", "batch", "batch_takes", "batch_wall_s", "batch_cpu_s")
ROW_COLUMNS: tuple[str, ...] = HEAD_COLUMNS + COLUMNS + PROVENANCE_COLUMNS + TIMING_COLUMNS
assert ",".join(HEAD_COLUMNS) + "," == SUMMARY_CSV_HEADER
assert len(set(ROW_COLUMNS)) == len(ROW_COLUMNS), "a statistics column shadows an archive column"


@dataclass(frozen=True)
class Timing:
    """This run's work on a take: the task (batch) it was part of."""

    worker: str
    batch: int
    batch_takes: int
    batch_wall_s: float
    batch_cpu_s: float


@dataclass(frozen=True)
class TakeRow:
    """One take of an archive run.

    Attributes
    ----------
    take, derived : absolute paths of the take and its derived file
    status : one of :data:`STATUSES`
    error : the failure as one line, None unless ``failed`` or ``error``
    stats : :meth:`TakeSummary.row() <demoreel.pipeline.summary.TakeSummary.row>`, None when
        the take has no summary (it could not be read or processed)
    provenance : ``input_sha256``, ``config_sha256``, ``code_version``, ``made_at`` (values
        may be None)
    timing : this run's task, None when the run did no work on the take
    """

    take: str
    derived: str
    status: str
    error: str | None = None
    stats: Mapping[str, Value] | None = None
    provenance: Mapping[str, str | None] = dataclasses.field(default_factory=dict)
    timing: Timing | None = None

    def flat(self) -> dict[str, Value]:
        """The row in :data:`ROW_COLUMNS` order."""
        stats = self.stats or {}
        timing = dataclasses.asdict(self.timing) if self.timing else {}
        out: dict[str, Value] = {"take": self.take, "derived": self.derived, "status": self.status, "error": self.error}
        out.update({c: stats.get(c) for c in COLUMNS})
        out.update({c: self.provenance.get(c) for c in PROVENANCE_COLUMNS})
        out.update({c: timing.get(c) for c in TIMING_COLUMNS})
        return out

    @classmethod
    def from_flat(cls, row: Mapping[str, Value]) -> TakeRow:
        """A row as :meth:`flat` made it (read back from a summary file)."""
        has_stats = any(row.get(c) is not None for c in COLUMNS)
        timing = None
        if row.get("worker") is not None:
            # the columns' types are the Parquet schema's (_arrow_table): Timing's fields, text
            timing = Timing(**cast(dict[str, Any], {c: row[c] for c in TIMING_COLUMNS}))
        return cls(
            take=str(row["take"]),
            derived=str(row["derived"]),
            status=str(row["status"]),
            error=None if row.get("error") is None else str(row["error"]),
            stats={c: row.get(c) for c in COLUMNS} if has_stats else None,
            provenance={c: cast(str | None, row.get(c)) for c in PROVENANCE_COLUMNS},
            timing=timing,
        )


def _arrow_table(rows: Sequence[TakeRow], metadata: Mapping[str, str]) -> pa.Table:
    import pyarrow as pa

    flat = [r.flat() for r in rows]
    known = {c: pa.string() for c in HEAD_COLUMNS + PROVENANCE_COLUMNS + ("worker",)}
    known.update(batch=pa.int64(), batch_takes=pa.int64(), batch_wall_s=pa.float64(), batch_cpu_s=pa.float64())
    # statistics columns take the type of their values (int, float, bool, text); all-empty is null
    arrays = [pa.array([r[c] for r in flat], type=known.get(c)) for c in ROW_COLUMNS]
    meta = {SUMMARY_PARQUET_KEY: b"1", **{k.encode(): v.encode() for k, v in metadata.items()}}
    return pa.Table.from_arrays(arrays, names=list(ROW_COLUMNS)).replace_schema_metadata(meta)


def _csv_cell(v: Value) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def write_summary(rows: Sequence[TakeRow], parquet: Path, csv_path: Path, metadata: Mapping[str, str]) -> None:
    """Write ``rows`` to both files: each under a temporary name first, then both renamed, so a
    failure (or an interrupt) leaves the previous summary whole and no temporary file behind.

    ``metadata``: key-value text stored in the Parquet footer (the run's config and code)."""
    import pyarrow.parquet as pq

    temps = [temp_path_for(parquet), temp_path_for(csv_path)]
    try:
        pq.write_table(_arrow_table(rows, metadata), temps[0])
        with open(temps[1], "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(ROW_COLUMNS)
            for r in rows:
                w.writerow([_csv_cell(v) for v in r.flat().values()])
        for tmp, final in zip(temps, (parquet, csv_path), strict=True):
            os.replace(tmp, final)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


def read_summary(parquet: Path) -> list[TakeRow]:
    """The rows of a summary written by :func:`write_summary`; ``InputError`` if the file is not
    one or was written with other columns."""
    import pyarrow.parquet as pq

    try:
        table = pq.ParquetFile(parquet).read()  # read_table would import pyarrow.dataset, 0.2 s
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise InputError(parquet, "", f"not a readable summary ({err.__class__.__name__})") from None
    if set(table.column_names) != set(ROW_COLUMNS):
        raise InputError(parquet, "", "written with other columns (another version of demoreel)")
    return [TakeRow.from_flat(r) for r in table.to_pylist()]
