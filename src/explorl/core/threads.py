"""Thread pinning for every command that runs episodes.

On a 2-core machine a BLAS or numba thread pool per process oversubscribes the cores as soon as two
episodes run side by side (or beside another job): the same deterministic ExplORB episode took 78 s
and 1,058 ms per decision unpinned on a loaded machine, 6 s and 28 ms pinned.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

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


def map_pinned(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    jobs: int | None = None,
    on_done: Callable[[Any], None] | None = None,
    fresh_workers: bool = False,
    warmup: tuple[Callable[..., Any], tuple[Any, ...]] | None = None,
) -> list[Any]:
    """``fn`` (a top-level function) on every item in a process pool of ``jobs`` (default: one per
    core), one BLAS / numba thread per worker; results in the order of ``items``, ``on_done`` called
    on each as it finishes. ``jobs`` <= 1 runs in this process, unless ``fresh_workers``: a new
    process per item (what a peak-memory figure needs). ``warmup`` = (top-level function, its
    arguments) runs once in every worker (in this process when ``jobs`` <= 1) before its first item,
    so one-off costs (loading compiled kernels) stay out of what the items time."""
    jobs = jobs or os.cpu_count() or 1
    out: list[Any] = [None] * len(items)
    if jobs <= 1 and not fresh_workers:
        if warmup is not None and len(items):
            warmup[0](*warmup[1])
        for i, c in enumerate(items):
            out[i] = fn(c)
            if on_done:
                on_done(out[i])
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with single_threaded_workers():
        per_child = 1 if fresh_workers else None
        ctx = mp.get_context("spawn")
        init, init_args = warmup if warmup is not None else (None, ())
        with ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=ctx,
            max_tasks_per_child=per_child,
            initializer=init,
            initargs=init_args,
        ) as pool:
            try:
                futs = {pool.submit(fn, c): i for i, c in enumerate(items)}
                for f in as_completed(futs):
                    out[futs[f]] = f.result()
                    if on_done:
                        on_done(out[futs[f]])
            except BaseException:
                stop_workers(pool)
                raise
    return out


def stop_workers(pool: Any) -> None:
    """Cancel what a ProcessPoolExecutor has not started and terminate its workers now (on Ctrl-C,
    SIGTERM or an error: the pool's own shutdown would wait for every running episode)."""
    pool.shutdown(wait=False, cancel_futures=True)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(5)


def terminate_on_sigterm() -> None:
    """Make SIGTERM end this process the way Ctrl-C does (KeyboardInterrupt: pools stop their
    workers, what finished stays stored, the command prints one line). Main thread only; a handler
    someone else installed is kept."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return

    def _raise(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _raise)
