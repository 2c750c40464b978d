"""Importing a long Kinect CSV and NTU file: demoreel's vectorised readers beside row loops.

The files are written from a synthetic take (all 25 joints with ``_state`` columns for the CSV,
one body for NTU). The row-loop versions are what a straightforward importer does: ``csv``
module, one ``float()`` per cell with a check per cell; for NTU, ``split()`` and ``float()``
per joint line. Both must give the same arrays. Figures are wall seconds, best of
``--repeat``, reading only (no MCAP writing).

    .venv/bin/python bench/bench_import.py [--minutes 10] [--repeat 3]
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np

from demoreel.recorder.importers import kinect_csv, ntu
from demoreel.recorder.synthetic import synthesize
from demoreel.schemas.layouts import KINECT_V2_JOINTS


def write_files(minutes: float, folder: Path) -> tuple[Path, Path, int]:
    frames = synthesize("pick-place", seed=1, duration_s=60 * minutes).frames
    n = len(frames)
    pos, st = frames.positions, frames.tracking_state
    header = ["timestamp"] + [f"{j}_{a}" for j in KINECT_V2_JOINTS for a in ("x", "y", "z", "state")]
    cells = np.empty((n, 1 + 4 * 25), object)
    cells[:, 0] = [repr(t) for t in (frames.stamp_ns / 1e9).tolist()]
    body = np.concatenate([pos.astype(np.float64), st[..., None].astype(np.float64)], axis=2).reshape(n, -1)
    text = np.char.mod("%.9g", body)
    text[:, 3::4] = np.char.mod("%d", body[:, 3::4])
    cells[:, 1:] = text
    csv_path = folder / "long.csv"
    csv_path.write_text(",".join(header) + "\n" + "\n".join(",".join(r) for r in cells) + "\n")
    ntu_lines = [str(n)]
    rest = " 250.1 200.2 900.3 500.4 0.5 0.5 0.5 0.5 "
    for i in range(n):
        ntu_lines += ["1", "72057594037931101 0 1 2 1 2 0 0.01 -0.02 2", "25"]
        ntu_lines += [" ".join(np.char.mod("%.9g", pos[i, j]).tolist()) + rest + str(st[i, j]) for j in range(25)]
    ntu_path = folder / "long.skeleton"
    ntu_path.write_text("\n".join(ntu_lines) + "\n")
    return csv_path, ntu_path, n


def loop_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = [h.lower() for h in next(reader)]
        col = {name: i for i, name in enumerate(header)}
        stamps, positions = [], []
        last = None
        for line, row in enumerate(reader, start=2):
            t = float(row[col["timestamp"]])
            if last is not None and t <= last:
                raise ValueError(f"line {line}: time goes back")
            last = t
            p = np.full((25, 3), np.nan, np.float32)
            for j, name in enumerate(KINECT_V2_JOINTS):
                s = int(row[col[f"{name.lower()}_state"]])
                for a, axis in enumerate("xyz"):
                    v = float(row[col[f"{name.lower()}_{axis}"]])
                    if s != 0 and not np.isfinite(v):
                        raise ValueError(f"line {line}: NaN where tracked")
                    p[j, a] = v
            stamps.append(round(t * 1e9))
            positions.append(p)
    return np.asarray(stamps, np.int64), np.stack(positions)


def loop_ntu(path: Path) -> np.ndarray:
    with open(path) as f:
        lines = f.read().split("\n")
    n, i, out = int(lines[0]), 1, []
    for _ in range(n):
        bodies = int(lines[i])
        i += 1
        for b in range(bodies):
            i += 2
            joints = [list(map(float, lines[i + j].split()))[:3] for j in range(25)]
            if b == 0:
                out.append(joints)
            i += 25
    return np.asarray(out, np.float32)


def best(fn, repeat: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        csv_path, ntu_path, n = write_files(args.minutes, Path(tmp))
        mb = csv_path.stat().st_size / 1e6, ntu_path.stat().st_size / 1e6
        t_vec, frames = best(lambda: kinect_csv.read_kinect_csv(csv_path)[0], args.repeat)
        t_loop, (stamps, pos) = best(lambda: loop_csv(csv_path), args.repeat)
        np.testing.assert_array_equal(frames.stamp_ns, stamps)
        np.testing.assert_array_equal(frames.positions, pos)
        n_vec, nframes = best(lambda: ntu.read_ntu(ntu_path)[0], args.repeat)
        n_loop, npos = best(lambda: loop_ntu(ntu_path), args.repeat)
        np.testing.assert_array_equal(nframes.positions, npos)
    print(f"{n} frames ({args.minutes:g} min at 30 Hz); CSV {mb[0]:.1f} MB, NTU {mb[1]:.1f} MB; best of {args.repeat}")
    print(f"{'':12} {'demoreel':>10} {'row loop':>10} {'ratio':>7}")
    print(f"{'kinect-csv':12} {t_vec:9.2f}s {t_loop:9.2f}s {t_loop / t_vec:6.1f}x")
    print(f"{'ntu':12} {n_vec:9.2f}s {n_loop:9.2f}s {n_loop / n_vec:6.1f}x")


if __name__ == "__main__":
    main()
