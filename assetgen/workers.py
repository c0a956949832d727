"""The bake's worker processes, started before the pipeline is imported: the fork server imports it (about a
second) while this process imports it too and reads the script, so the workers are ready when the lines are.
Imports nothing of the pipeline itself."""
from __future__ import annotations

import multiprocessing
from pathlib import Path

from .blas import one_thread_environment

# what a worker's first line would import (0.1 s of its first 0.2): imported once, in the server it forks from (the
# package imports usd-core's Usd, UsdSkel and UsdUtils only where it composes a stage or writes a timecode)
PRELOAD = ("assetgen.line.export", "assetgen.speech.recorded", "assetgen.speech.rules", "assetgen.targets.seals",
           "pxr.UsdUtils", "pxr.UsdSkel", "numpy.ma")


def pool_context():
    """Workers fork from a server that imported the pipeline once ("forkserver"), or start afresh ("spawn"
    where there is no forkserver). Never a plain fork of this process: its BLAS thread pool is not safe
    to reuse in a child."""
    return multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")


def first_bake(jobs: int, force: bool, scheduler: str | None, out: Path | str) -> bool:
    """Whether a bake will likely use the pool: several jobs on this machine, and every line to bake (a
    re-bake of a few lines bakes them in this process)."""
    return jobs > 1 and not scheduler and (force or not (Path(out) / "manifest.json").is_file())


def warm_workers() -> None:
    """Start the fork server now, with one BLAS thread and the pipeline imported, so the pool's workers start at
    once when the lines are ready. Two workers that each kept 2 BLAS threads oversubscribed the cores and were
    slower than one. A no-op when it runs already."""
    if pool_context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    with one_thread_environment():
        multiprocessing.set_forkserver_preload(list(PRELOAD))
        forkserver.ensure_running()
