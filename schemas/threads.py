"""One thread for the numeric libraries' pools (OpenBLAS, OpenMP, MKL).

demoreel's linear algebra is many small products (the IK's 6x6 solves, a DMP's 13-column
fits) that gain nothing from a BLAS thread per core; on a loaded machine the pool's threads
spin and cost more CPU than the work they share (a take's DMP stage took 97 ms with two
OpenBLAS threads, 26 ms with one). The command sets this before numpy is imported, archive
workers start with it, and a variable set by the user wins.
"""

from __future__ import annotations

import os

ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def one_thread_environ() -> None:
    """Set :data:`ONE_THREAD` in this process's environment where the user has not (takes
    effect for libraries loaded afterwards, numpy's OpenBLAS included)."""
    for name, value in ONE_THREAD.items():
        os.environ.setdefault(name, value)
