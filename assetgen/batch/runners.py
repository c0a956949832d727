"""Where the lines bake: in this process, on a pool of worker processes (forkserver, one BLAS thread each) or
on a Dask cluster. A worker receives the heads once and keeps them for every line it bakes."""
from __future__ import annotations

import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Callable

from ..blas import limit_this_process, one_thread_environment
from ..errors import AssetgenError, BatchError
from ..gestures.emotion import emotion_settings
from ..gestures.options import gesture_options
from ..head.context import HeadContext
from ..line.export import export_line
from ..line.options import ExportOptions
from ..workers import pool_context, warm_workers
from .job import LineJob, lod_ratios
from .outputs import head_stem, rig_key

CHUNK_LINES = 8  # lines per pool task, at most

# A pool worker's heads: ProcessPoolExecutor hands a worker its state only through its initializer, so the
# heads sent once per worker live here, read by the pool's task alone (``_bake_lines``)
_POOL_HEADS: dict[str, HeadContext] = {}


def _init_pool_worker(heads: dict[str, HeadContext]) -> None:
    import signal

    limit_this_process()  # a spawned worker may have started with more BLAS threads
    # Ctrl-C is the bake's to handle (a terminal sends it to every process of the job): it drops the lines not
    # handed out yet, and the worker finishes the one task it holds, whose lines are then kept
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _POOL_HEADS.update(heads)


def _head_buffer(out: Path, job: LineJob) -> Path | None:
    """``heads/NAME.bin`` (``outputs.head_stem``), the head's binary part its glTF lines share; None for a line baked
    ``standalone``."""
    if job.settings.get("standalone"):
        return None
    stem = head_stem(out, job)
    return stem.with_name(stem.name + ".bin")


def bake_line(job: LineJob, out: Path, head_layers: dict[str, Path], heads: dict[str, HeadContext]) -> dict:
    """Bake one line in this process with its head from ``heads``; never raises for user errors."""
    started = time.perf_counter()
    s = job.settings
    options = ExportOptions(formats=tuple(s["formats"]), basis=s["basis"], interpolation=s["interpolation"], fps=float(s["fps"]),
                            backend=s["backend"], language=s["language"], style=s["style"], rate=float(s["rate"]),
                            on_infeasible=s["on_infeasible"], mp3=bool(s["mp3"]), lods=lod_ratios(job), solver=s["solver"],
                            intensity=float(s["intensity"]), lag_ms=float(s["lag_ms"]), seal=bool(s["seal"]),
                            edits=None if job.edits is None else str(job.edits), gestures=gesture_options(s.get("gestures")),
                            emotion=emotion_settings(s.get("emotion")), usd_all_shapes=bool(s.get("usd_all_shapes")),
                            captions=tuple(s.get("captions") or ()), gltf_compression=s.get("gltf_compression", "keep"),
                            textures=s.get("textures", "keep"))
    try:
        if job.pins is not None:  # read here, so a bad pin fails its own line only
            from ..targets.pins import load_pins, read_pins

            pins = load_pins(job.pins) if isinstance(job.pins, Path) else read_pins(job.pins, job.pins_where or f"line '{job.id}': /pins")
            options = dataclasses.replace(options, pins=pins)
        from ..speech.recorded import given_utterance

        utterance = given_utterance(job.text, job.audio, job.timing, s["language"])  # None: synthesized from the text
        report = export_line(job.text, heads[job.head], out / "lines" / job.id, job.id, options,
                             head_layer=head_layers.get(rig_key(job)), utterance=utterance, gamma=s["gamma"],
                             head_buffer=_head_buffer(out, job))
        relative = {fmt: {"path": f"lines/{job.id}/{o['path']}", "sha256": o["sha256"]} for fmt, o in report["outputs"].items()
                    if fmt != "curves"}  # the report's own arrays: beside it, like the report
        solve = {"max_abs_accel": max(r["max_abs_accel"] for r in report["solve"]),
                 "policies": sorted({r["policy_applied"] for r in report["solve"]})}
        entry = {"id": job.id, "status": "baked", "hash": job.hash, "outputs": relative, "duration": report["duration"],
                 "solve": solve, "error": None, "seconds": time.perf_counter() - started}
        if report["warnings"]:  # a take that clips, an alignment in doubt: said per line, not only in its report
            entry["warnings"] = [f"line '{job.id}': {w}" for w in report["warnings"]]
        return entry
    except Exception as error:  # a bug must not sink the other lines either; it is named as one
        message = str(error) if isinstance(error, AssetgenError) else f"internal error ({type(error).__name__}: {error}); please report it"
        return failed_entry(job, message, time.perf_counter() - started)


def failed_entry(job: LineJob, message: str, seconds: float) -> dict:
    return {"id": job.id, "status": "failed", "hash": job.hash, "outputs": {}, "duration": None, "solve": None,
            "error": message, "seconds": seconds}


def run_on_pool(workers: int, pending: list[LineJob], out: Path, head_layers: dict[str, Path],
                 heads: dict[str, HeadContext], record: Callable[[dict, int], None]) -> None:
    warm_workers()  # a no-op when ``bake`` started it already
    with one_thread_environment():  # for spawned workers
        with ProcessPoolExecutor(max_workers=workers, mp_context=pool_context(), initializer=_init_pool_worker,
                                 initargs=(heads,)) as pool:
            # a few lines per task: one round trip per line cost the parent as much CPU as a worker
            size = max(1, min(CHUNK_LINES, len(pending) // (4 * workers)))
            futures = [pool.submit(_bake_lines, pending[k:k + size], out, head_layers) for k in range(0, len(pending), size)]
            done, recorded = 0, set()

            def take(future) -> None:
                nonlocal done
                for entry in future.result():
                    done += 1
                    record(entry, done)
                recorded.add(future)

            try:
                for future in as_completed(futures):
                    take(future)
            except BaseException as error:  # Ctrl-C or a dead worker: the lines not started are dropped, not waited for
                for future in futures:  # each, not shutdown(cancel_futures=True): the with's own shutdown undoes that
                    future.cancel()
                if isinstance(error, KeyboardInterrupt):  # the few already handed out finish: kept, not baked again
                    for future in futures:
                        if future not in recorded and not future.cancelled() and future.exception() is None:
                            take(future)
                raise


def _bake_lines(jobs: list[LineJob], out: Path, head_layers: dict[str, Path]) -> list[dict]:
    return [bake_line(job, out, head_layers, _POOL_HEADS) for job in jobs]


def _bake_with_heads(job: LineJob, out: Path, head_layers: dict[str, Path], heads: dict[str, HeadContext]) -> dict:
    """A Dask task: the heads arrive once per worker (scattered), not once per line."""
    limit_this_process()  # a Dask worker may have started with more BLAS threads
    return bake_line(job, out, head_layers, heads)


def run_on_dask(address: str, timeout: float, pending: list[LineJob], out: Path, head_layers: dict[str, Path],
                 heads: dict[str, HeadContext], record: Callable[[dict, int], None]) -> None:
    """Bake on a Dask cluster. Workers write into ``out`` themselves, so they must see it at the same path
    (one machine, or shared storage); every write is still atomic."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise BatchError("--scheduler needs Dask's distributed package; pip install 'assetgen[dask]'") from None
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as error:
        raise BatchError(f"cannot reach the Dask scheduler at {address} ({error}); start one with "
                         "`dask scheduler` (and `dask worker ADDRESS`), or bake without --scheduler") from None
    with client:
        shipped = client.scatter(heads, broadcast=True)  # each head's basis once per worker
        futures = [client.submit(_bake_with_heads, job, out, head_layers, shipped, key=f"assetgen-line-{job.id}-{job.hash}",
                                 pure=False) for job in pending]
        for done, future in enumerate(dask_completed(futures), 1):
            record(future.result(), done)


