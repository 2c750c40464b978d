"""Reprocess an archive of takes on a Dask cluster, then write its quality report.

With ``--scheduler tcp://HOST:8786`` the takes go to a running cluster whose workers see the
archive at the same path (``dask scheduler`` on one machine, ``dask worker tcp://HOST:8786
--nthreads 1`` on each worker with the same demoreel install); without it this starts a local
cluster of two single-threaded worker processes, as a stand-in.

    .venv/bin/python examples/reprocess_on_dask.py /data/sessions --preset pick-place
    .venv/bin/python examples/reprocess_on_dask.py /data/sessions --scheduler tcp://HOST:8786

It prints each take's status as its batch comes back, the counts, and where the summary
(``summary.parquet``, ``summary.csv``) and the report (``report.html``) are.
"""

from __future__ import annotations

import argparse
import contextlib

from demoreel.pipeline.archive import reprocess
from demoreel.pipeline.config import load_config
from demoreel.replay.report import archive_report


@contextlib.contextmanager
def cluster(address: str | None):
    """The scheduler's address: the one given, or a local cluster's for the block."""
    if address:
        yield address
        return
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as local:
        yield local.scheduler_address


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive", nargs="+", help="folders, globs or take files")
    ap.add_argument("--preset", help="the stage config's preset (pick-place, pour)")
    ap.add_argument("--scheduler", help="a running cluster's scheduler, e.g. tcp://HOST:8786")
    ap.add_argument("--out", help="derived files and the summary here (default: beside the takes)")
    args = ap.parse_args()

    config = load_config(preset=args.preset)
    with cluster(args.scheduler) as address:
        run = reprocess(
            args.archive,
            config,
            out_dir=args.out,
            scheduler=address,
            on_rows=lambda rows, total: [print(f"{r.status:10s} {r.take}") for r in rows],
        )
    report = archive_report(run, config.report)
    print(", ".join(f"{n} {s}" for s, n in run.counts().items()) + f" in {run.wall_s:.1f} s on {address}")
    print(f"summary: {run.summary_parquet}, {run.summary_csv}")
    print(f"report: {report.path}" + (" (already up to date)" if report.up_to_date else ""))


if __name__ == "__main__":
    main()
