"""One BLAS thread for all of assetgen's arithmetic, in every process of a bake.

A threaded BLAS splits a product's sums across threads, and how it splits them depends on the thread
count: the same line solved in a parent with two threads and in a worker with one differed in its last
digits. Lines are small problems that gain nothing from threads, so every entry point runs with one.
"""
from __future__ import annotations

import functools
import os
import sys
import threading
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")  # read by child processes at start


@contextmanager
def one_thread_environment():
    """BLAS_THREADS at one in the environment inside it, as they were after: a BLAS loaded, or a process started,
    meanwhile reads them."""
    saved = {name: os.environ.get(name) for name in BLAS_THREADS}
    os.environ.update({name: "1" for name in BLAS_THREADS})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def one_blas_thread():
    """A context manager: BLAS (OpenBLAS, MKL, BLIS) at one thread inside it, as it was after it."""
    return threadpool_limits(limits=1, user_api="blas")


_limited = threading.local()  # inside a single_threaded call, or a worker limited for good: no need to limit again


def single_threaded(function):
    """Decorate a public entry point so it computes with one BLAS thread, whatever the caller's setting.

    Limiting reads the process's loaded libraries (0.3 ms): done once at the outermost call, not again by the entry
    points it calls per line. A BLAS loaded inside the call reads the environment, set to one thread meanwhile."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        if getattr(_limited, "on", False):
            return function(*args, **kwargs)
        _limited.on = True
        try:
            with one_thread_environment(), one_blas_thread():
                return function(*args, **kwargs)
        finally:
            _limited.on = False
    return wrapper


def limit_this_process() -> None:
    """A worker process: one BLAS thread from now on, for it and for any process it starts; usd-core's work
    threads, which spin after each file it writes (0.4-0.8 ms of CPU a line on the other core), at one too."""
    os.environ.update({name: "1" for name in BLAS_THREADS})
    os.environ["PXR_WORK_THREAD_LIMIT"] = "1"  # read when usd-core loads
    threadpool_limits(limits=1, user_api="blas")
    if "pxr" in sys.modules:  # loaded already (the workers' parent imports the pipeline)
        from pxr import Work

        Work.SetConcurrencyLimit(1)
    _limited.on = True
