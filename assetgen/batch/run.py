"""``bake``: plan the script, skip what is unchanged, bake the rest on the chosen runner, write the outputs;
one bake at a time per output folder (a lock file)."""
from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import orjson

from .. import __version__
from ..blas import single_threaded
from ..errors import AssetgenError, BatchError
from ..formats import USD_LINE_FORMATS
from ..formats.usd import dialogue as usd_dialogue
from ..formats.usd import head as usd_head
from ..head.context import HeadContext, HeadSpec
from ..progress import Progress
from ..workers import first_bake, warm_workers
from .hashing import Digests, head_digest, line_hash
from .job import LineJob, lod_ratios
from .outputs import (
    head_layer_path,
    outputs_intact,
    rig_key,
    write_dialogue_captions,
    write_head_clips,
    write_manifest,
)
from .runners import (
    bake_line,
    failed_entry,
    run_on_dask,
    run_on_pool,
)
from .script import BakeOptions, load_dialogue, plan

MANIFEST_EVERY_S = 1.0  # a killed bake loses at most this much of its lines' records (their files are kept)
MANIFEST_SHARE = 0.02  # of the parent's time: at 10,000 lines a rewrite costs 50 ms, and the workers need the cores


@single_threaded
def bake(script: Path | str, out: Path | str, options: BakeOptions = BakeOptions(),
         progress: Progress | None = None) -> dict:
    """Bake every line of ``script`` into ``out``; returns the manifest (also ``out/manifest.json``)."""
    script, out = Path(script), Path(out)
    if first_bake(options.jobs, options.force, options.scheduler, out):
        warm_workers()  # the workers' parent imports the pipeline while this one reads the script (the CLI did already)
    digests = Digests(out)
    document, rows = load_dialogue(script, digests, options)
    jobs, head_paths = plan(script, document, options, rows)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BatchError(f"{out}: cannot create the output folder ({error.strerror}); choose another --out") from None
    lock = out / ".assetgen-bake.lock"
    killed = _take_lock(lock, out)
    try:
        return _bake(script, out, options, jobs, head_paths, progress or Progress(), digests, killed)
    finally:
        lock.unlink(missing_ok=True)



def _write_dialogue(out: Path, manifest: dict, by_id: dict[str, LineJob], jobs: list[LineJob], digests: Digests,
                    flat_timeline: bool, head_hashes: dict[str, str]) -> None:
    """``dialogue.usda`` over the baked USD lines, rewritten only when a line's timing, audio or file changed; its
    variant sublayer only when the lines themselves did (which ones, their files' units)."""
    # absolute strings: relating 10,000 relative Paths asks the working folder and builds a string 10,000 times
    where = str(out.absolute()) + os.sep
    entries = [e for e in manifest["lines"] if e["status"] == "baked" and "usdc" in e["outputs"]]
    if not entries:
        return
    usd_lines = [usd_dialogue.DialogueLine(e["id"], where + e["outputs"]["usdc"]["path"], by_id[e["id"]].head, e["duration"],
                                         float(by_id[e["id"]].settings["fps"]),
                                         where + e["outputs"]["wav"]["path"] if "wav" in e["outputs"] else None)
                 for e in entries]
    fps = max(float(j.settings["fps"]) for j in jobs if not j.rejected)
    firsts = {}  # each speaker's first line tells the timeline its channels and joints
    for e in entries:
        firsts.setdefault(by_id[e["id"]].head, e["outputs"]["usdc"]["sha256"])
    # the same lines, frames and audio as last time, and the file untouched: nothing to rewrite (a line re-baked
    # to the same length moves nothing on the timeline)
    key = hashlib.sha256(repr((fps, firsts, [(d.id, d.layer, d.head, d.frames, d.fps, d.audio) for d in usd_lines])).encode()).hexdigest()
    # the variants: which lines, their files, and the units of each speaker's head (not a first line's animation)
    units = sorted({(by_id[e["id"]].head, head_hashes.get(by_id[e["id"]].head)) for e in entries})
    lines_key = hashlib.sha256(repr(([(e["id"], e["outputs"]["usdc"]["path"]) for e in entries], units)).encode()).hexdigest()
    dialogue, flat = out / "dialogue.usda", out / "dialogue.flat.usdc"
    sublayer = usd_dialogue.lines_layer_path(dialogue)
    variants = not digests.current(sublayer, lines_key)
    if variants or not digests.current(dialogue, key):
        usd_dialogue.write_dialogue(dialogue, usd_lines, fps, variants=variants)
        digests.made(dialogue, key)
        if variants:
            digests.made(sublayer, lines_key)
    if flat_timeline and not digests.current(flat, key):
        usd_dialogue.write_flat_dialogue(dialogue, flat)
        digests.made(flat, key)


DECODED_KEPT = 256  # glTF documents an output folder remembers pygltflib decodes (a few heads in practice)


def _remember_decoded(digests: Digests):
    """The glTF heads' JSON this folder's bakes found pygltflib decodes (``formats.gltf.read.DECODED``), known again
    before the heads are read; returns what records them after."""
    from ..formats.gltf import read as gltf_read

    known = digests.known.get("gltf-decoded", ())
    gltf_read.DECODED.update(k for k in (known if isinstance(known, list) else ()) if isinstance(k, str))

    def record() -> None:
        digests.known["gltf-decoded"] = sorted(gltf_read.DECODED)[:DECODED_KEPT]

    return record


def _take_lock(lock: Path, out: Path) -> bool:
    """One bake per output folder; a lock left by a killed bake (its process is gone) is taken over. Returns
    whether it was: that bake may have left temporaries."""
    stale = False
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                owner = int(lock.read_text().strip() or 0)
                os.kill(owner, 0)
            except (ValueError, ProcessLookupError, FileNotFoundError):
                lock.unlink(missing_ok=True)  # stale: its bake was killed
                stale = True
                continue
            except PermissionError:
                pass
            raise BatchError(f"{out}: another bake (process {owner}) is writing here; wait for it to finish") from None
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return stale
    raise BatchError(f"{out}: cannot take the bake lock {lock}")



def _bake(script: Path, out: Path, options: BakeOptions, jobs: list[LineJob], head_paths: dict[str, HeadSpec],
          progress: Progress, digests: "Digests", killed: bool = False) -> dict:
    manifest_path = out / "manifest.json"
    if killed:  # temporaries of the killed bake (atomic writes go to hidden files first); we hold the lock, so none is live
        for leftover in [*out.glob(".*.*"), *out.glob("heads/.*"), *out.glob("heads/*/.*"), *out.glob("lines/*/.*")]:
            if leftover.is_file() and leftover.name not in (".assetgen-bake.lock", ".assetgen-digests.json"):
                leftover.unlink(missing_ok=True)
    previous = {}
    if manifest_path.is_file():
        try:
            previous = {e["id"]: e for e in orjson.loads(manifest_path.read_bytes())["lines"]}
        except (ValueError, KeyError, TypeError):
            previous = {}
    rejected = {j.id: failed_entry(j, j.rejected, 0.0) for j in jobs if j.rejected}  # a table's rows that cannot bake
    used = sorted({j.head for j in jobs if not j.rejected})
    head_hashes = {name: head_digest(head_paths[name], digests) for name in used}
    memo: dict = {}
    for job in jobs:
        if not job.rejected:
            job.hash = line_hash(job, head_hashes[job.head], memo, digests)
    pending = [j for j in jobs if not j.rejected and (options.force or previous.get(j.id, {}).get("hash") != j.hash
               or previous[j.id].get("status") != "baked" or not outputs_intact(previous[j.id], out, digests))]
    waiting = {j.id for j in pending} | set(rejected)  # ids, not jobs: a list's `in` compares every field of every job (O(N²))
    results = {j.id: previous[j.id] for j in jobs if j.id not in waiting}  # still "baked": its outputs are current
    results.update(rejected)
    skipped = len(results) - len(rejected)
    heads: dict[str, HeadContext] = {}
    head_layers: dict[str, Path] = {}
    decoded = _remember_decoded(digests)
    for name in sorted({j.head for j in pending}):
        try:
            heads[name] = head_paths[name].prepare()
        except AssetgenError as error:  # that head's lines fail with the reason; the other heads' lines bake
            for job in [j for j in pending if j.head == name]:
                results[job.id] = failed_entry(job, f"{script}: /heads/{name}: {error}", 0.0)
                pending.remove(job)
    decoded()
    # one head layer (and one LOD chain, built here so the workers receive it) per head, basis and LODs
    for key, job in sorted({rig_key(j): j for j in pending}.items()):
        levels = heads[job.head].lods(job.settings["basis"], lod_ratios(job))
        uses_usd = any(f in USD_LINE_FORMATS for j in pending if rig_key(j) == key for f in j.settings["formats"])
        if uses_usd and heads[job.head].usd_avatar(job.settings["basis"], lod_ratios(job))[0] is None:  # else: the user's file
            layer, made_of = head_layer_path(out, job), f"{__version__}:{head_hashes[job.head]}:{key}"
            if not digests.current(layer, made_of):
                rigs = tuple(level.head for level in levels) or (heads[job.head].rig(job.settings["basis"]),)
                usd_head.write(rigs[0], layer, lods=rigs[1:])
                digests.made(layer, made_of)
            head_layers[key] = layer
    progress.start(len(pending), len(jobs) - len(rejected))

    next_write = [time.perf_counter() + MANIFEST_EVERY_S]

    def record(entry: dict, done: int) -> None:
        results[entry["id"]] = entry
        progress.line(done, entry)
        now = time.perf_counter()
        if now > next_write[0]:  # every second, not per line (that is O(N²)), and at most 2% of this process's time
            write_manifest(manifest_path, jobs, results)
            spent = time.perf_counter() - now
            next_write[0] = now + max(MANIFEST_EVERY_S, spent / MANIFEST_SHARE)

    try:
        if options.scheduler:
            run_on_dask(options.scheduler, options.connect_timeout, pending, out, head_layers, heads, record)
        elif options.jobs <= 1 or len(pending) <= 1:
            for done, job in enumerate(pending, 1):
                record(bake_line(job, out, head_layers, heads), done)
        else:
            run_on_pool(options.jobs, pending, out, head_layers, heads, record)
    except AssetgenError:
        raise
    except KeyboardInterrupt:  # Ctrl-C: what finished is kept, so the same command goes on from there
        write_manifest(manifest_path, jobs, results)
        raise
    except Exception as error:  # a worker process died (out of memory, killed): keep what finished
        write_manifest(manifest_path, jobs, results)
        raise BatchError(f"{out}: a bake worker stopped ({type(error).__name__}: {error}); the {len(results) - skipped} lines it "
                         "finished are kept in the manifest; run the bake again to do the rest") from None
    finally:
        progress.finish()
    manifest = write_manifest(manifest_path, jobs, results)
    for job in pending:  # the writers' digests are current: the next bake need not read these files again
        for output in results[job.id]["outputs"].values():
            digests.sha256(output["path"], known=output["sha256"])
    by_id = {j.id: j for j in jobs}
    _write_dialogue(out, manifest, by_id, jobs, digests, options.flat_timeline, head_hashes)
    write_dialogue_captions(out, manifest, by_id, digests)
    write_head_clips(out, manifest, by_id, digests, options.clips_per_file, previous)
    digests.save()
    failed = manifest["summary"]["failed"]
    failed_now = sum(e["status"] == "failed" for e in results.values())  # every failed line was tried this run
    return {**manifest, "run": {"baked": len(jobs) - skipped - failed_now,
                                "skipped": skipped, "failed": failed, "total": len(jobs)}}
