"""Bake a whole dialogue script: every line to its folder, heads once, re-baking only what changed.

Layout under ``OUT``: ``heads/NAME.usdc`` (one USD head layer per head and basis), ``heads/NAME.glb`` (the head
with every line as a named clip, for engines), ``heads/NAME.bin`` (the head's binary part, shared by every line's
``.gltf``), ``dialogue.usda`` and, asked for, ``dialogue.flat.usdc`` (its timeline with
the value clips baked into time samples), ``lines/ID/ID.glb``
(and the other formats), ``lines/ID/ID.wav``, ``lines/ID/ID.report.json``, and ``manifest.json``. Each
line is keyed by a content hash of everything that shapes it (its fields after defaults, the head file,
the style preset, the phoneme map, any audio and timing files, the assetgen version): an unchanged line
is skipped. Every file is written atomically and the manifest at least once a second, so an interrupted bake
loses nothing finished (a line finished after the last manifest write is simply baked again, to the same
bytes); a failing line is recorded and the others still bake.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import __version__
from .atomic import write_text
from .blas import BLAS_THREADS, limit_this_process, single_threaded
from .errors import AssetgenError, SchemaError
from .export import ExportOptions, HeadContext, HeadSpec, export_line
from .formats import gltf_line
from .formats import usd as usd_format
from .lod.options import ratios_problem
from .progress import Progress
from .resources import first_error, pointer, schema_text, template_path

SETTINGS = ("head", "language", "backend", "formats", "fps", "basis", "interpolation", "style", "rate", "on_infeasible", "gamma",
            "mp3", "lods", "solver")
DEFAULTS = {"language": "es-MX", "backend": "rules", "formats": ["glb", "usdc"], "fps": 60.0, "basis": "visemes",
            "interpolation": "cubic", "style": "normal", "rate": 1.0, "on_infeasible": None, "gamma": None,
            "mp3": False, "lods": None, "solver": "auto"}


CHUNK_LINES = 8  # lines per pool task, at most


class BatchError(AssetgenError):
    """A bake cannot start: the output folder is locked or a path leaves the script's folder."""


@dataclass(frozen=True)
class BakeOptions:
    """jobs: worker processes (1 = in this process). force: re-bake unchanged lines too."""

    jobs: int = 1
    force: bool = False
    formats: tuple[str, ...] | None = None  # overrides every line's formats
    solver: str | None = None  # overrides every line's trajectory solver
    allow_outside: bool = False
    lods: tuple[float, ...] | None = None  # overrides every line's levels of detail
    scheduler: str | None = None  # a Dask scheduler address (tcp://host:8786): bake on that cluster
    connect_timeout: float = 20.0  # seconds to wait for that scheduler
    flat_timeline: bool = False  # also write dialogue.flat.usdc (composing 1,000 lines' clips takes ~5 s)
    mesh: str | None = None  # overrides every head's mesh (a name or USD prim path)


@dataclass
class LineJob:
    id: str
    text: str
    head: str
    settings: dict
    audio: Path | None
    timing: Path | None
    hash: str = ""
    result: dict = field(default_factory=dict)


# What a script may hold: far beyond any studio's (a 10-minute monologue line is about 10,000 characters), and
# little enough that a damaged or hostile script fails at once instead of filling memory.
MAX_SCRIPT_BYTES = 64 * 2**20  # the file, and the document with its YAML aliases expanded
MAX_SCRIPT_LINES = 100_000
MAX_LINE_CHARS = 20_000  # a line's text
MAX_SCRIPT_DEPTH = 32  # nesting of mappings and lists (a script needs 4)
MAX_FPS = 1000.0


def load_script(path: Path, digests: "_Digests | None" = None) -> dict:
    """A dialogue script (.yaml/.yml or .json), validated against ``schemas/dialogue.schema.json``.

    ``digests``: an output folder's remembered digests. Lines that already validated there (same
    assetgen version, same schema) are not validated again: validating 1,000 lines was a third of a
    one-line re-bake.

    Raises
    ------
    SchemaError
        ``SCRIPT: ...`` when it cannot be read or parsed, fails the schema, or exceeds a limit (``MAX_SCRIPT_BYTES``,
        ``MAX_SCRIPT_LINES``, ``MAX_LINE_CHARS``, ``MAX_SCRIPT_DEPTH``; YAML aliases count where they are used).
    """
    try:
        size = path.stat().st_size
        if size > MAX_SCRIPT_BYTES:
            raise SchemaError(f"{path}: the script is {_amount(size)}; a script holds at most {_amount(MAX_SCRIPT_BYTES)} "
                              "(split it into several)")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise SchemaError(f"{path}: cannot read the script ({error})") from None
    yaml_file = path.suffix.lower() in (".yaml", ".yml")
    try:
        if yaml_file:
            import yaml

            document = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))  # libyaml: 10× faster
        else:
            document = json.loads(text)
    except RecursionError:
        raise SchemaError(f"{path}: nested deeper than {MAX_SCRIPT_DEPTH} levels; a script needs 4") from None
    except Exception as error:
        raise SchemaError(f"{path}: {_parse_problem(error, 'YAML' if yaml_file else 'JSON')}") from None
    if yaml_file and "*" in text:  # an alias: one node may now stand in many places (nine of nine of nine...)
        _expanded_size(document, path)
    _validate_script(document, path, digests)
    return document


def _amount(size: int) -> str:
    return f"{size / 2**20:.0f} MiB" if size >= 2**20 else f"{size:,} bytes"


def _parse_problem(error: Exception, kind: str) -> str:
    """One line: where the parser stopped and why (yaml's own message spans four)."""
    mark = getattr(error, "problem_mark", None)
    if mark is not None:
        context = f" {error.context}" if getattr(error, "context", None) else ""
        return f"line {mark.line + 1} column {mark.column + 1}: not valid {kind} ({error.problem}{context})"
    if isinstance(error, json.JSONDecodeError):
        return f"line {error.lineno} column {error.colno}: not valid {kind} ({error.msg})"
    return f"not valid {kind}: {' '.join(str(error).split())}"


def _expanded_size(document: object, path: Path) -> int:
    """The document's size in characters of JSON with every alias written out where it is used, refused past
    ``MAX_SCRIPT_BYTES`` (the "billion laughs": a kilobyte of aliases that stands for gigabytes). Each
    distinct node is measured once, so this costs what the file holds, not what it stands for."""
    sizes: dict[int, int] = {}

    def size(node: object, depth: int) -> int:
        if isinstance(node, str):
            return len(node) + 2
        if not isinstance(node, (dict, list)):
            return 8
        if id(node) in sizes:
            return sizes[id(node)]
        if depth >= MAX_SCRIPT_DEPTH:  # an alias to itself, too
            raise SchemaError(f"{path}: nested deeper than {MAX_SCRIPT_DEPTH} levels (or an alias refers to itself); a script needs 4")
        parts = [size(k, depth + 1) + size(v, depth + 1) for k, v in node.items()] if isinstance(node, dict) \
            else [size(item, depth + 1) for item in node]
        total = sizes[id(node)] = 2 + sum(parts) + 2 * len(parts)
        if total > MAX_SCRIPT_BYTES:
            raise SchemaError(f"{path}: its aliases (*name) expand it beyond {_amount(MAX_SCRIPT_BYTES)}, the most a script may "
                              "hold; write the repeated parts out, or nest fewer aliases")
        return total

    return size(document, 0)


def _validate_script(document: object, path: Path, digests: "_Digests | None") -> None:
    lines = document.get("lines") if isinstance(document, dict) else None
    if not isinstance(lines, list):
        if error := first_error(document, "dialogue"):
            raise SchemaError(f"{path}: {pointer(error[0])}: {_shortened(error[1])}")
        return
    if len(lines) > MAX_SCRIPT_LINES:
        raise SchemaError(f"{path}: /lines: {len(lines):,} lines; a script holds at most {MAX_SCRIPT_LINES:,} (split it into several)")
    for k, line in enumerate(lines):
        text = line.get("text") if isinstance(line, dict) else None
        if isinstance(text, str) and len(text) > MAX_LINE_CHARS:
            raise SchemaError(f"{path}: /lines/{k}/text: {len(text):,} characters; a line holds at most {MAX_LINE_CHARS:,} "
                              "(about 20 minutes of speech): split it into several lines")
    salt = f"{__version__}\0{schema_text('dialogue')}\0".encode()
    keys = [_line_key(salt, line) for line in lines]
    known = set(digests.known.get("valid-lines", ())) if digests is not None else set()
    todo = [k for k, key in enumerate(keys) if key not in known]
    # the lines are independent items of one array: the rest of the script with the new lines only
    if error := first_error({**document, "lines": [lines[k] for k in todo]}, "dialogue"):
        where = error[0]
        if len(where) > 1 and where[0] == "lines":
            where = ["lines", todo[where[1]], *where[2:]]
        raise SchemaError(f"{path}: {pointer(where)}: {_shortened(error[1])}")
    if digests is not None:
        digests.known["valid-lines"] = sorted(set(keys) - {""})  # saved with the bake's other digests


def _shortened(message: str, limit: int = 300) -> str:
    """A schema message on one line, at most ``limit`` characters (it quotes the bad value, which may be long)."""
    message = " ".join(message.split())
    return message if len(message) <= limit else message[: limit - 1] + "…"


def _line_key(salt: bytes, line: object) -> str:
    try:
        return hashlib.sha256(salt + json.dumps(line, sort_keys=True, default=str).encode()).hexdigest()[:24]
    except TypeError:  # keys of mixed types (YAML allows them): never taken as validated
        return ""


def _file_hash(path: Path) -> str:
    """sha256 of a file; of a folder (an OBJ head), of its files' names and digests; of a path that is neither,
    a mark that differs from any digest: the reader then names what is missing, for that head's lines alone."""
    try:
        if path.is_dir():
            digest = hashlib.sha256()
            for item in sorted(p for p in path.iterdir() if p.is_file()):
                digest.update(f"{item.name}\0{_file_hash(item)}\0".encode())
            return digest.hexdigest()
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError as error:
        return f"unreadable: {error.strerror}"


def _input_hash(path: Path, memo: dict) -> str:
    """An input's digest, read once per bake: a thousand lines share a few presets and maps."""
    if path not in memo:
        memo[path] = _file_hash(path)
    return memo[path]


def _inside(path: Path, root: Path, what: str, pointer: str, script: Path, allow: bool) -> Path:
    resolved = (root / path).resolve()
    if not allow and root.resolve() not in resolved.parents and resolved != root.resolve():
        raise BatchError(f"{script}: {pointer}: {what} {path} is outside the script's folder; move it there or pass --allow-outside")
    return resolved


def _head_digest(spec: HeadSpec) -> str:
    """What a head's lines depend on: the file, the mesh asked for, the binding file."""
    parts = [_file_hash(spec.path), spec.mesh or "", _file_hash(spec.binding) if spec.binding else ""]
    return hashlib.sha256(":".join(parts).encode()).hexdigest()[:32]


def _head_spec(name: str, entry: str | dict, root: Path, script: Path, options: BakeOptions) -> HeadSpec:
    pointer = f"/heads/{name}"
    if isinstance(entry, str):  # the short form: just the file
        entry, path_pointer = {"path": entry}, pointer
    else:
        path_pointer = f"{pointer}/path"
    path = _inside(Path(entry["path"]), root, "head", path_pointer, script, options.allow_outside)
    binding = _inside(Path(entry["binding"]), root, "binding", f"{pointer}/binding", script, options.allow_outside) if "binding" in entry else None
    return HeadSpec(path, options.mesh or entry.get("mesh"), binding)


def plan(script: Path, document: dict, options: BakeOptions) -> tuple[list[LineJob], dict[str, HeadSpec]]:
    """Lines with their settings resolved, and the heads they use (paths checked)."""
    root = script.parent
    heads = {name: _head_spec(name, entry, root, script, options) for name, entry in document["heads"].items()}
    defaults = {**DEFAULTS, **document.get("defaults", {})}
    seen: dict[str, int] = {}
    jobs = []
    for index, line in enumerate(document["lines"]):
        pointer = f"/lines/{index}"
        if line["id"] in seen:
            raise SchemaError(f"{script}: {pointer}/id: '{line['id']}' is already used by /lines/{seen[line['id']]}; ids must be unique")
        seen[line["id"]] = index
        settings = {k: line.get(k, defaults.get(k)) for k in SETTINGS}
        head = line.get("speaker") or settings["head"] or (next(iter(heads)) if len(heads) == 1 else None)
        if head not in heads:
            raise SchemaError(f"{script}: {pointer}: head/speaker '{head}' is not one of the script's heads ({', '.join(heads)})")
        if options.formats:
            settings["formats"] = list(options.formats)
        if options.solver:
            settings["solver"] = options.solver
        if options.lods:
            settings["lods"] = list(options.lods)
        if not settings["fps"] <= MAX_FPS:  # frames are arrays: a billion a second would fill the memory
            where = f"{pointer}/fps" if "fps" in line else "/defaults/fps"
            raise SchemaError(f"{script}: {where}: {settings['fps']} frames a second; at most {MAX_FPS:g}")
        if settings["lods"] and (problem := ratios_problem(settings["lods"])):
            where = "--lods" if options.lods else f"{pointer}/lods" if "lods" in line else "/defaults/lods"
            raise SchemaError(f"{script}: {where} {list(settings['lods'])}{problem}")
        audio = _inside(Path(line["audio"]), root, "audio", f"{pointer}/audio", script, options.allow_outside) if "audio" in line else None
        timing = _inside(Path(line["timing"]), root, "timing", f"{pointer}/timing", script, options.allow_outside) if "timing" in line else None
        jobs.append(LineJob(line["id"], line["text"], head, settings, audio, timing))
    return jobs, heads


def _line_hash(job: LineJob, head_hash: str, memo: dict) -> str:
    s = job.settings
    inputs = (s["style"], s["language"])
    if inputs not in memo:  # a thousand lines share a few presets and maps
        style = Path(s["style"])
        style_file = style if style.suffix else template_path("constraints", f"{s['style']}.json")
        phonemes = template_path("phonemes", f"{s['language']}.json")
        memo[inputs] = (_input_hash(style_file, memo) if style_file.is_file() else str(style),
                        _input_hash(phonemes, memo) if phonemes.is_file() else "")
    parts = {"version": __version__, "id": job.id, "text": job.text, "head": head_hash, "settings": s,
             "style": memo[inputs][0], "phonemes": memo[inputs][1],
             "audio": _input_hash(job.audio, memo) if job.audio and job.audio.is_file() else str(job.audio),
             "timing": _input_hash(job.timing, memo) if job.timing and job.timing.is_file() else str(job.timing)}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:32]


_WORKER_HEADS: dict[str, HeadContext] = {}


def _init_worker(heads: dict[str, HeadContext]) -> None:
    limit_this_process()  # a Dask worker or a spawned one may have started with more
    _WORKER_HEADS.update(heads)


def bake_line(job: LineJob, out: Path, head_layers: dict[str, Path]) -> dict:
    """Bake one line in this process (a worker has the heads already); never raises for user errors."""
    started = time.perf_counter()
    s = job.settings
    options = ExportOptions(formats=tuple(s["formats"]), basis=s["basis"], interpolation=s["interpolation"], fps=float(s["fps"]),
                            backend=s["backend"], language=s["language"], style=s["style"], rate=float(s["rate"]),
                            on_infeasible=s["on_infeasible"], mp3=bool(s["mp3"]), lods=_ratios(job), solver=s["solver"])
    try:
        utterance = None
        if job.audio is not None:  # its timing file, else the recording aligned to the text
            from .speech.recorded import recorded_utterance

            utterance = recorded_utterance(job.text, job.audio, job.timing, s["language"])
        elif job.timing is not None:
            from .speech.timing_files import read_timing

            utterance = read_timing(job.timing)
        report = export_line(job.text, _WORKER_HEADS[job.head], out / "lines" / job.id, job.id, options,
                             head_layer=head_layers.get(_rig_key(job)), utterance=utterance, gamma=s["gamma"],
                             head_buffer=_head_layer_path(out, job).with_suffix(".bin"))
        relative = {fmt: {"path": f"lines/{job.id}/{o['path']}", "sha256": o["sha256"]} for fmt, o in report["outputs"].items()}
        solve = {"max_abs_accel": max(r["max_abs_accel"] for r in report["solve"]),
                 "policies": sorted({r["policy_applied"] for r in report["solve"]})}
        entry = {"id": job.id, "status": "baked", "hash": job.hash, "outputs": relative, "duration": report["duration"],
                 "solve": solve, "error": None, "seconds": time.perf_counter() - started}
        if report["warnings"]:  # a take that clips, an alignment in doubt: said per line, not only in its report
            entry["warnings"] = [f"line '{job.id}': {w}" for w in report["warnings"]]
        return entry
    except Exception as error:  # a bug must not sink the other lines either; it is named as one
        message = str(error) if isinstance(error, AssetgenError) else f"internal error ({type(error).__name__}: {error}); please report it"
        return _failed(job, message, time.perf_counter() - started)


def _failed(job: LineJob, message: str, seconds: float) -> dict:
    return {"id": job.id, "status": "failed", "hash": job.hash, "outputs": {}, "duration": None, "solve": None,
            "error": message, "seconds": seconds}


class _Digests:
    """sha256 of output files, remembered by (size, mtime) in ``OUT/.assetgen-digests.json`` so that an
    unchanged bake does not re-read every asset; a file whose size or mtime changed is hashed again."""

    def __init__(self, out: Path):
        self.path = out / ".assetgen-digests.json"
        try:
            self.known = json.loads(self.path.read_text())
        except (OSError, ValueError):
            self.known = {}

    def sha256(self, path: Path | str, known: str | None = None) -> str | None:
        """The digest of a file (a path, or one relative to the output folder, as the manifest gives it);
        ``known``: just computed by its writer, so only its stamp is taken."""
        key = path if isinstance(path, str) else str(path.relative_to(self.path.parent))
        full = os.path.join(self.path.parent, key)
        try:
            stat = os.stat(full)  # a thousand lines' outputs: no Path objects
        except OSError:
            return None
        stamp = [stat.st_size, stat.st_mtime_ns]
        if known is not None or self.known.get(key, [None])[:2] != stamp:
            self.known[key] = [*stamp, known or _file_hash(Path(full))]
        return self.known[key][2]

    def current(self, path: Path, key: str) -> bool:
        """Whether ``path`` was written for ``key`` (what went into it) and is untouched since."""
        name = str(path.relative_to(self.path.parent))
        mark = self.known.get(f"made:{name}")
        return mark is not None and mark[0] == key and self.sha256(path) == mark[1]

    def made(self, path: Path, key: str) -> None:
        """``path`` was just written for ``key``."""
        self.known[f"made:{path.relative_to(self.path.parent)}"] = [key, _file_hash(path)]

    def save(self) -> None:
        write_text(self.path, json.dumps(self.known, sort_keys=True))


def _outputs_intact(entry: dict, out: Path, digests: _Digests) -> bool:
    return bool(entry.get("outputs")) and all(digests.sha256(o["path"]) == o["sha256"] for o in entry["outputs"].values())


@single_threaded
def bake(script: Path | str, out: Path | str, options: BakeOptions = BakeOptions(),
         progress: Progress | None = None) -> dict:
    """Bake every line of ``script`` into ``out``; returns the manifest (also ``out/manifest.json``)."""
    script, out = Path(script), Path(out)
    if options.jobs > 1 and not options.scheduler and (options.force or not (out / "manifest.json").is_file()):
        _warm_workers()  # a first bake: the workers' parent imports the pipeline while this one reads the script
    digests = _Digests(out)
    document = load_script(script, digests)
    jobs, head_paths = plan(script, document, options)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BatchError(f"{out}: cannot create the output folder ({error.strerror}); choose another --out") from None
    lock = out / ".assetgen-bake.lock"
    _take_lock(lock, out)
    try:
        return _bake(script, out, options, jobs, head_paths, progress or Progress(), digests)
    finally:
        lock.unlink(missing_ok=True)


def _take_lock(lock: Path, out: Path) -> None:
    """One bake per output folder; a lock left by a killed bake (its process is gone) is taken over."""
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                owner = int(lock.read_text().strip() or 0)
                os.kill(owner, 0)
            except (ValueError, ProcessLookupError, FileNotFoundError):
                lock.unlink(missing_ok=True)  # stale: its bake was killed
                continue
            except PermissionError:
                pass
            raise BatchError(f"{out}: another bake (process {owner}) is writing here; wait for it to finish") from None
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return
    raise BatchError(f"{out}: cannot take the bake lock {lock}")


def _bake(script: Path, out: Path, options: BakeOptions, jobs: list[LineJob], head_paths: dict[str, HeadSpec],
          progress: Progress, digests: "_Digests") -> dict:
    manifest_path = out / "manifest.json"
    # temporaries of a killed bake (atomic writes go to hidden files first); we hold the lock, so none is live
    for leftover in [*out.glob(".*.*"), *out.glob("heads/.*"), *out.glob("lines/*/.*")]:
        if leftover.is_file() and leftover.name not in (".assetgen-bake.lock", ".assetgen-digests.json"):
            leftover.unlink(missing_ok=True)
    previous = {}
    if manifest_path.is_file():
        try:
            previous = {e["id"]: e for e in json.loads(manifest_path.read_text())["lines"]}
        except (ValueError, KeyError):
            previous = {}
    used = sorted({j.head for j in jobs})
    head_hashes = {name: _head_digest(head_paths[name]) for name in used}
    memo: dict = {}
    for job in jobs:
        job.hash = _line_hash(job, head_hashes[job.head], memo)
    pending = [j for j in jobs if options.force or previous.get(j.id, {}).get("hash") != j.hash
               or previous[j.id].get("status") != "baked" or not _outputs_intact(previous[j.id], out, digests)]
    results = {j.id: previous[j.id] for j in jobs if j not in pending}  # still "baked": its outputs are current
    skipped = len(results)
    heads: dict[str, HeadContext] = {}
    head_layers: dict[str, Path] = {}
    for name in sorted({j.head for j in pending}):
        try:
            heads[name] = head_paths[name].prepare()
        except AssetgenError as error:  # that head's lines fail with the reason; the other heads' lines bake
            for job in [j for j in pending if j.head == name]:
                results[job.id] = _failed(job, f"{script}: /heads/{name}: {error}", 0.0)
                pending.remove(job)
    # one head layer (and one LOD chain, built here so the workers receive it) per head, basis and LODs
    for key, job in sorted({_rig_key(j): j for j in pending}.items()):
        levels = heads[job.head].lods(job.settings["basis"], _ratios(job))
        uses_usd = any(f in ("usda", "usdc", "usdz") for j in pending if _rig_key(j) == key for f in j.settings["formats"])
        if uses_usd and heads[job.head].usd_avatar(job.settings["basis"], _ratios(job))[0] is None:  # else: the user's file
            layer, made_of = _head_layer_path(out, job), f"{__version__}:{head_hashes[job.head]}:{key}"
            if not digests.current(layer, made_of):
                rigs = tuple(level.head for level in levels) or (heads[job.head].rig(job.settings["basis"]),)
                usd_format.write(rigs[0], layer, lods=rigs[1:])
                digests.made(layer, made_of)
            head_layers[key] = layer
    progress.start(len(pending), len(jobs))

    last_write = [time.perf_counter()]

    def record(entry: dict, done: int) -> None:
        results[entry["id"]] = entry
        progress.line(done, entry)
        if time.perf_counter() - last_write[0] > 1.0:  # at most once a second: rewriting it per line is O(N²)
            _write_manifest(manifest_path, jobs, results)
            last_write[0] = time.perf_counter()

    try:
        if options.scheduler:
            _run_on_dask(options.scheduler, options.connect_timeout, pending, out, head_layers, heads, record)
        elif options.jobs <= 1 or len(pending) <= 1:
            _init_worker(heads)
            for done, job in enumerate(pending, 1):
                record(bake_line(job, out, head_layers), done)
        else:
            _run_on_pool(options.jobs, pending, out, head_layers, heads, record)
    except AssetgenError:
        raise
    except Exception as error:  # a worker process died (out of memory, killed): keep what finished
        _write_manifest(manifest_path, jobs, results)
        raise BatchError(f"{out}: a bake worker stopped ({type(error).__name__}: {error}); the {len(results) - skipped} lines it "
                         "finished are kept in the manifest; run the bake again to do the rest") from None
    finally:
        progress.finish()
    manifest = _write_manifest(manifest_path, jobs, results)
    for job in pending:  # the writers' digests are current: the next bake need not read these files again
        for output in results[job.id]["outputs"].values():
            digests.sha256(output["path"], known=output["sha256"])
    by_id = {j.id: j for j in jobs}
    usd_lines = [usd_format.DialogueLine(e["id"], out / e["outputs"]["usdc"]["path"], by_id[e["id"]].head,
                                         e["duration"], float(by_id[e["id"]].settings["fps"]),
                                         out / e["outputs"]["wav"]["path"] if "wav" in e["outputs"] else None)
                 for e in manifest["lines"] if e["status"] == "baked" and "usdc" in e["outputs"]]
    if usd_lines:
        fps = max(float(j.settings["fps"]) for j in jobs)
        # the same lines, timings and audio as last time, and the file untouched: nothing to rewrite
        key = hashlib.sha256(repr((fps, usd_lines)).encode()).hexdigest()
        dialogue, flat = out / "dialogue.usda", out / "dialogue.flat.usdc"
        if not digests.current(dialogue, key):
            usd_format.write_dialogue(dialogue, usd_lines, fps)
            digests.made(dialogue, key)
        if options.flat_timeline and not digests.current(flat, key):
            usd_format.write_flat_dialogue(dialogue, flat)
            digests.made(flat, key)
    _write_head_clips(out, manifest, by_id, digests)
    digests.save()
    failed = manifest["summary"]["failed"]
    failed_now = sum(e["status"] == "failed" for e in results.values())  # every failed line was tried this run
    return {**manifest, "run": {"baked": len(jobs) - skipped - failed_now,
                                "skipped": skipped, "failed": failed, "total": len(jobs)}}


def _pool_context():
    """Workers fork from a server that imported the pipeline once ("forkserver"), or start afresh ("spawn"
    where there is no forkserver). Never a plain fork of this process: its BLAS thread pool is not safe
    to reuse in a child."""
    return multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn")


def _warm_workers() -> None:
    """Start the fork server now, with one BLAS thread and the pipeline imported (about a second), so
    the pool's workers start at once when the lines are ready. Two workers that each kept 2 BLAS threads
    oversubscribed the cores and were slower than one."""
    if _pool_context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    saved = {k: os.environ.get(k) for k in BLAS_THREADS}
    os.environ.update({k: "1" for k in BLAS_THREADS})
    try:
        multiprocessing.set_forkserver_preload(["assetgen.export"])
        forkserver.ensure_running()
    finally:
        _restore(saved)


def _restore(saved: dict[str, str | None]) -> None:
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def _run_on_pool(workers: int, pending: list[LineJob], out: Path, head_layers: dict[str, Path],
                 heads: dict[str, HeadContext], record: Callable[[dict, int], None]) -> None:
    _warm_workers()  # a no-op when ``bake`` started it already
    saved = {k: os.environ.get(k) for k in BLAS_THREADS}
    os.environ.update({k: "1" for k in BLAS_THREADS})  # for spawned workers
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context(), initializer=_init_worker,
                                 initargs=(heads,)) as pool:
            # a few lines per task: one round trip per line cost the parent as much CPU as a worker
            size = max(1, min(CHUNK_LINES, len(pending) // (4 * workers)))
            futures = [pool.submit(_bake_lines, pending[k:k + size], out, head_layers) for k in range(0, len(pending), size)]
            done = 0
            for future in as_completed(futures):
                for entry in future.result():
                    done += 1
                    record(entry, done)
    finally:
        _restore(saved)


def _bake_lines(jobs: list[LineJob], out: Path, head_layers: dict[str, Path]) -> list[dict]:
    return [bake_line(job, out, head_layers) for job in jobs]


def _bake_with_heads(job: LineJob, out: Path, head_layers: dict[str, Path], heads: dict[str, HeadContext]) -> dict:
    """A Dask task: the heads arrive once per worker (scattered), not once per line."""
    _init_worker(heads)
    return bake_line(job, out, head_layers)


def _run_on_dask(address: str, timeout: float, pending: list[LineJob], out: Path, head_layers: dict[str, Path],
                 heads: dict[str, HeadContext], record: Callable[[dict, int], None]) -> None:
    """Bake on a Dask cluster. Workers write into ``out`` themselves, so they must see it at the same path
    (one machine, or shared storage); every write is still atomic."""
    try:
        from distributed import Client, as_completed as dask_completed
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


def _ratios(job: LineJob) -> tuple[float, ...]:
    return tuple(float(r) for r in job.settings["lods"] or ())


def _write_head_clips(out: Path, manifest: dict, by_id: dict, digests) -> None:
    """``heads/NAME.glb``: each head (per basis and levels) with every baked line as a named clip, rewritten only
    when one of its lines changed."""
    groups: dict[Path, list[tuple[str, Path, str]]] = {}
    for entry in manifest["lines"]:
        if entry["status"] == "baked" and "glb" in entry["outputs"]:
            job = by_id[entry["id"]]
            glb = entry["outputs"]["glb"]
            groups.setdefault(_head_layer_path(out, job).with_suffix(".glb"), []).append((job.id, out / glb["path"], glb["sha256"]))
    for path, lines in sorted(groups.items()):
        key = hashlib.sha256(repr([(i, h) for i, _, h in lines]).encode()).hexdigest()
        if not digests.current(path, key):
            gltf_line.write_clips(path, [(i, p) for i, p, _ in lines])
            digests.made(path, key)


def _rig_key(job: LineJob) -> str:
    return f"{job.head}:{job.settings['basis']}:{','.join(f'{r:g}' for r in _ratios(job))}"


def _head_layer_path(out: Path, job: LineJob) -> Path:
    """The USD head layer a line references: one per head, basis and LOD chain (``NAME[.pcs][.lod1-0.5].usdc``)."""
    basis, ratios = job.settings["basis"], _ratios(job)
    parts = [job.head] + ([basis] if basis != "visemes" else []) + (["lod" + "-".join(f"{r:g}" for r in ratios)] if ratios else [])
    return out / "heads" / (".".join(parts) + ".usdc")


def _write_manifest(path: Path, jobs: list[LineJob], results: dict[str, dict]) -> dict:
    lines = [{k: v for k, v in results[j.id].items() if k != "seconds"} for j in jobs if j.id in results]
    # each line's state, not what this run did: a resumed bake writes the same manifest as a clean one
    counts = {s: sum(e["status"] == s for e in lines) for s in ("baked", "failed")}
    manifest = {"lines": lines, "summary": {**counts, "total": len(jobs),
                                            "duration": sum(e["duration"] or 0.0 for e in lines)}}
    # one line per line of dialogue: readable and diffable, and the C encoder (indent= is pure Python)
    entries = ",\n  ".join(json.dumps(e, ensure_ascii=False) for e in lines)
    write_text(path, f'{{"lines": [\n  {entries}\n ],\n "summary": {json.dumps(manifest["summary"])}}}\n')
    return manifest
