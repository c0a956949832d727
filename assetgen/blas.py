"""One BLAS thread for all of assetgen's arithmetic, in every process of a bake.

A threaded BLAS splits a product's sums across threads, and how it splits them depends on the thread
count: the same line solved in a parent with two threads and in a worker with one differed in its last
digits. Lines are small problems that gain nothing from threads, so every entry point runs with one.
"""
from __future__ import annotations

import functools
import os

from threadpoolctl import threadpool_limits

BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")  # read by child processes at start


def one_blas_thread():
    """A context manager: BLAS (OpenBLAS, MKL, BLIS) at one thread inside it, as it was after it."""
    return threadpool_limits(limits=1, user_api="blas")


def single_threaded(function):
    """Decorate a public entry point so it computes with one BLAS thread, whatever the caller's setting."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return function(*args, **kwargs)
    return wrapper


def limit_this_process() -> None:
    """A worker process: one BLAS thread from now on, for it and for any process it starts."""
    os.environ.update({name: "1" for name in BLAS_THREADS})
    threadpool_limits(limits=1, user_api="blas")
