"""Thread pinning for every command that runs episodes.

On a 2-core machine a BLAS or numba thread pool per process oversubscribes the cores as soon as two
episodes run side by side (or beside another job): the same deterministic ExplORB episode took 78 s
and 1,058 ms per decision unpinned on a loaded machine, 6 s and 28 ms pinned.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def pin_threads(n: int = 1) -> None:
    """Pin this process (and the processes it starts) to ``n`` BLAS / OpenMP / numba threads.

    The variables reach the libraries loaded later and every worker process; a BLAS pool already
    loaded is limited at once (threadpoolctl). numba's kernels here are serial (no ``parallel=True``),
    and its pool is never launched, so the variable alone is enough for it.
    """
    for k in _THREAD_VARS:
        os.environ[k] = str(n)
    import sys

    if "numpy" in sys.modules:  # BLAS already loaded: limit its pool now
        from threadpoolctl import threadpool_limits

        threadpool_limits(n)


@contextmanager
def single_threaded_workers() -> Iterator[None]:
    """One BLAS / numba thread per worker process started inside (the variables are inherited): with
    a thread per core in every worker the workers fight over the cores, and the ExplORB decisions
    (Cholesky of the pose graph) ran 5-10x slower."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
