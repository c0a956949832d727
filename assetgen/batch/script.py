"""A dialogue script read and checked, and planned into line jobs: the YAML or JSON file within its limits
(size, aliases, lines, text, nesting), validated against ``schemas/script.schema.json`` (only the lines not
validated in this output folder before), every line's settings after defaults, its head, audio and timing."""
from __future__ import annotations

from typing import TYPE_CHECKING

from .hashing import line_key
from .job import LineJob

if TYPE_CHECKING:
    from .hashing import Digests
    from .table import Row

import hashlib
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..errors import BatchError, ExportError, SchemaError
from ..formats.suffixes import USD_LINE_FORMATS
from ..gestures.emotion import emotion_settings
from ..gestures.options import gesture_options
from ..head.context import HeadSpec
from ..line.options import ExportOptions
from ..line.targets import target
from ..lod.options import ratios_problem
from ..resources import first_error, pointer, schema_text

SETTINGS = ("head", "language", "backend", "formats", "fps", "basis", "interpolation", "style", "rate", "on_infeasible", "gamma",
            "mp3", "lods", "solver", "intensity", "lag_ms", "seal", "gltf_compression", "textures")
_LINE = ExportOptions()  # a script's defaults are a line's: one source
DEFAULTS = {"language": _LINE.language, "backend": _LINE.backend, "formats": list(_LINE.formats), "fps": _LINE.fps,
            "basis": _LINE.basis, "interpolation": _LINE.interpolation, "style": _LINE.style, "rate": _LINE.rate,
            "on_infeasible": _LINE.on_infeasible, "gamma": None, "mp3": _LINE.mp3, "lods": list(_LINE.lods) or None,
            "solver": _LINE.solver,
            "intensity": _LINE.intensity, "lag_ms": _LINE.lag_ms, "seal": _LINE.seal,
            "gltf_compression": _LINE.gltf_compression, "textures": _LINE.textures}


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
    heads: tuple[tuple[str, str], ...] = ()  # --head NAME=PATH: heads given on the command line (a table's, or overriding a script's)
    columns: tuple[tuple[str, str], ...] = ()  # --column FIELD=HEADER: a loc table's column map
    captions: tuple[str, ...] = ()  # --captions srt,vtt: every line's captions, and dialogue.srt / .vtt
    target: str | None = None  # --target: every line's consumer preset (line.targets), under the flags beside it
    gltf_compression: str | None = None  # overrides every line's (keep, none)
    textures: str | None = None  # overrides every line's (keep, png)
    standalone: bool = False  # --standalone: line glTF files that carry the whole head, not heads/NAME.bin
    clips_per_file: int = 500  # --clips-per-file: a clip file's most lines (heads/NAME.glb, NAME.2.glb, ...)


# What a script may hold: far beyond any studio's (a 10-minute monologue line is about 10,000 characters), and
# little enough that a damaged or hostile script fails at once instead of filling memory.
MAX_SCRIPT_BYTES = 64 * 2**20  # the file, and the document with its YAML aliases expanded
MAX_SCRIPT_LINES = 100_000
MAX_LINE_CHARS = 20_000  # a line's text
MAX_SCRIPT_DEPTH = 32  # nesting of mappings and lists (a script needs 4)
MAX_FPS = 1000.0


RESERVED = {"con", "prn", "aux", "nul", *(f"{kind}{k}" for kind in ("com", "lpt") for k in range(1, 10))}  # Windows' device names


def load_script(path: Path, digests: "Digests | None" = None) -> dict:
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
            from .yaml_load import load as load_yaml

            document = load_yaml(text)  # the safe loader's objects, in a third of its time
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


def load_dialogue(path: Path, digests: "Digests | None", options: BakeOptions) -> tuple[dict, "list[Row] | None"]:
    """A script (YAML/JSON) or a loc table (CSV/TSV), as a script document and, for a table, its rows. A
    script's ``lines:`` may name a table beside it: its lines are the table's, its heads and defaults the
    script's."""
    from .table import UNREAD_WORKBOOKS, is_table, table_script

    heads, columns = dict(options.heads), dict(options.columns)
    if path.suffix.lower() in UNREAD_WORKBOOKS:
        raise SchemaError(f"{path}: this workbook format is not read; save it as .xlsx, or the sheet as \"CSV UTF-8\", and "
                          "bake that file")
    if is_table(path):
        return table_script(path, heads, columns, digests=digests)
    document = load_script(path, digests)
    if isinstance(document.get("lines"), str):
        table = _inside(Path(document["lines"]), path.parent, "table", "/lines", path, options.allow_outside)
        if not is_table(table):
            raise SchemaError(f"{path}: /lines: {document['lines']} is not a .csv, .tsv, .txt or .xlsx table; give a list of lines or a table")
        named, rows = table_script(table, heads, columns, script=document, digests=digests)
        return {**document, "lines": named["lines"]}, rows
    return document, None


def _validate_script(document: object, path: Path, digests: "Digests | None") -> None:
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
    keys = valid_line_keys(lines)
    known = set(digests.known.get("valid-lines", ())) if digests is not None else set()
    todo = [k for k, key in enumerate(keys) if key not in known]
    # the lines are independent items of one array: the rest of the script with the new lines only
    if error := first_error({**document, "lines": [lines[k] for k in todo]}, "dialogue"):
        where = error[0]
        if len(where) > 1 and where[0] == "lines":
            where = ["lines", todo[where[1]], *where[2:]]
        raise SchemaError(f"{path}: {pointer(where)}: {_shortened(error[1])}")
    if digests is not None:
        digests.known["valid-lines"] = sorted(set(keys))  # saved with the bake's other digests


def valid_line_keys(lines: list) -> list[str]:
    """Each line's key in an output folder's record of lines that passed the schema (``valid-lines``): its fields,
    the assetgen version and the schema."""
    salt = hashlib.sha256(f"{__version__}\0{schema_text('dialogue')}\0".encode())
    return [line_key(salt, line) for line in lines]


def _shortened(message: str, limit: int = 300) -> str:
    """A schema message on one line, at most ``limit`` characters (it quotes the bad value, which may be long)."""
    message = " ".join(message.split())
    return message if len(message) <= limit else message[: limit - 1] + "…"


def _inside(path: Path, root: Path, what: str, pointer: str, script: Path, allow: bool) -> Path:
    from pathlib import PureWindowsPath

    from .table import portable_path

    if PureWindowsPath(str(path)).drive and not Path(str(path)).is_absolute():  # C:\\VO\\take.wav, on another system
        raise BatchError(f"{script}: {pointer}: {what} {path} is a Windows path; name it relative to the script's folder "
                         "(e.g. takes/vo_001.wav), which every machine reads")
    path = Path(portable_path(str(path)))
    resolved = (root / path).resolve()
    if not allow and root.resolve() not in resolved.parents and resolved != root.resolve():
        raise BatchError(f"{script}: {pointer}: {what} {path} is outside the script's folder; move it there or pass --allow-outside")
    return resolved


def _head_spec(name: str, entry: str | dict, root: Path, script: Path, options: BakeOptions) -> HeadSpec:
    pointer = f"/heads/{name}"
    if isinstance(entry, str):  # the short form: just the file
        entry, path_pointer = {"path": entry}, pointer
    else:
        path_pointer = f"{pointer}/path"
    path = _inside(Path(entry["path"]), root, "head", path_pointer, script, options.allow_outside)
    binding = _inside(Path(entry["binding"]), root, "binding", f"{pointer}/binding", script, options.allow_outside) if "binding" in entry else None
    return HeadSpec(path, options.mesh or entry.get("mesh"), binding)


def plan(script: Path, document: dict, options: BakeOptions,
         rows: "list[Row] | None" = None) -> tuple[list[LineJob], dict[str, HeadSpec]]:
    """Lines with their settings resolved, and the heads they use (paths checked).

    ``rows``: the table rows the lines came from (``table.read_rows``), when the script is a loc table. A row's
    problem then fails that row alone (a ``LineJob`` with ``rejected`` set), named by its row and column."""
    root = script.parent
    given = dict(options.heads)
    spelled: dict[str, str] = {}  # heads and scenes name files and folders (heads/NAME.glb, heads/SCENE/): by case-folded name
    for name in [*document["heads"], *given]:
        if spelled.setdefault(name.casefold(), name) != name:
            raise SchemaError(f"{script}: /heads: '{name}' and '{spelled[name.casefold()]}' name the same files where case is "
                              "not told apart (Windows, macOS); spell them alike or give one another name")
    heads = {name: _head_spec(name, entry, root, script, options) for name, entry in document["heads"].items() if name not in given}
    heads.update({name: HeadSpec(Path(path).resolve(), options.mesh, None) for name, path in options.heads})
    given_defaults = document.get("defaults", {})
    preset = target(given_defaults["target"], "/defaults/target").settings() if "target" in given_defaults else {}
    defaults = {**DEFAULTS, **preset, **given_defaults}  # a preset under the settings given beside it
    base = {k: defaults.get(k) for k in SETTINGS}  # every line's settings before its own: once, not per line
    seen: dict[str, int] = {}  # each id's first line or row, by index
    counts = Counter(line.get("id") for line in document["lines"] if isinstance(line, dict))
    jobs = []
    lines = document["lines"]
    for index, line in enumerate(lines):
        row = rows[index] if rows is not None else None

        def at(field: str | None = None, index: int = index, row: "Row | None" = row) -> str:
            if row is None:
                return f"/lines/{index}" + (f"/{field}" if field else "")
            header = row.headers.get(field or "", field)
            return f"row {row.number}" + (f", column '{header}'" if field else f" (id {row.line.get('id', '?')})")

        if row is not None and row.problem:
            jobs.append(_rejected(row, f"{script}: {row.problem}", counts))
            continue
        try:
            key = line["id"].casefold()  # Windows and macOS name files without case: VO_1 and vo_1 are one folder there
            if key in seen:
                first = seen[key]
                where = f"/lines/{first}" if rows is None else f"row {rows[first].number}"
                same = "" if lines[first]["id"] == line["id"] else f" as '{lines[first]['id']}' (the same files where case is not told apart)"
                raise SchemaError(f"{script}: {at('id')}: '{line['id']}' is already used by {where}{same}; ids must be unique")
            scene = line.get("scene")
            if scene is not None and spelled.setdefault(f"scene:{scene.casefold()}", scene) != scene:
                raise SchemaError(f"{script}: {at('scene')}: '{scene}' and '{spelled[f'scene:{scene.casefold()}']}' are one "
                                  "folder where case is not told apart (Windows, macOS); spell the scene alike")
            if key.endswith("."):
                raise SchemaError(f"{script}: {at('id')}: '{line['id']}' ends in '.', which Windows drops from a file name (it "
                                  "would be another id's files there); give the line an id that ends in a letter or digit")
            if key.split(".")[0] in RESERVED:
                raise SchemaError(f"{script}: {at('id')}: '{line['id']}' names a device on Windows (CON, PRN, AUX, NUL, COM1-9, "
                                  "LPT1-9), so its files could not be copied there; give the line another id")
            seen[key] = index
            jobs.append(_plan_line(script, root, line, heads, defaults, base, options, at))
        except (SchemaError, BatchError) as error:
            if row is None:
                raise
            jobs.append(_rejected(row, str(error), counts))
    def usd(job: LineJob) -> bool:
        return any(f in USD_LINE_FORMATS for f in job.settings.get("formats") or ())

    lively = {job.head for job in jobs if usd(job) and ("gestures" in job.settings or "emotion" in job.settings)}
    for job in jobs:  # a head's USD lines share one blendShapes list when some of them carry gestures (its timeline clips them)
        if job.head in lively and usd(job) and "gestures" not in job.settings and "emotion" not in job.settings:
            job.settings["usd_all_shapes"] = True  # only there: a glTF line keeps its hash when another line gets gestures
    return jobs, heads


def _rejected(row: "Row", message: str, counts: dict) -> LineJob:
    """A table row that cannot bake, as a job that fails with ``message``: named by its id when no other row has
    it, else by its row (``row-N``), so the manifest keeps one entry per row."""
    name = row.line.get("id")
    if not isinstance(name, str) or not name or counts.get(name, 0) > 1:
        name = f"row-{row.number}"
    return LineJob(name, str(row.line.get("text", "")), "", {}, None, None, rejected=message)


def _plan_line(script: Path, root: Path, line: dict, heads: dict[str, HeadSpec], defaults: dict, base: dict,
               options: BakeOptions, at) -> LineJob:
    """One line's job: its settings after defaults and the overrides, its head and the files it brings (``root``:
    the script's folder)."""
    settings = dict(base)  # every setting in its order, the line's own over the defaults'
    for key in line:
        if key in base:
            settings[key] = line[key]
    try:  # a line's target over the defaults, under its own settings; --target over the script, under the flags
        if "target" in line:
            settings.update({k: v for k, v in target(line["target"], at("target")).settings().items() if k not in line})
        if options.target:
            settings.update(target(options.target).settings())
    except ExportError as error:
        raise SchemaError(f"{script}: {error}") from None
    for field, value in (("gltf_compression", options.gltf_compression), ("textures", options.textures)):
        if value:
            settings[field] = value
        if settings[field] == "keep":  # only where asked: a line that keeps its avatar as it came keeps its hash
            del settings[field]
    head = line.get("speaker") or settings["head"] or (next(iter(heads)) if len(heads) == 1 else None)
    if head not in heads:
        raise SchemaError(f"{script}: {at('speaker') if 'speaker' in line else at()}: head/speaker '{head}' is not one of the "
                          f"heads ({', '.join(heads)}); add it to heads: or pass --head {head}=PATH")
    if options.formats:
        settings["formats"] = list(options.formats)
    if options.solver:
        settings["solver"] = options.solver
    if options.lods:
        settings["lods"] = list(options.lods)
    if not settings["fps"] <= MAX_FPS:  # frames are arrays: a billion a second would fill the memory
        where = at("fps") if "fps" in line else "/defaults/fps"
        raise SchemaError(f"{script}: {where}: {settings['fps']} frames a second; at most {MAX_FPS:g}")
    if settings["lods"] and (problem := ratios_problem(settings["lods"])):
        where = "--lods" if options.lods else at("lods") if "lods" in line else "/defaults/lods"
        raise SchemaError(f"{script}: {where} {list(settings['lods'])}{problem}")
    allow = options.allow_outside
    audio = _inside(Path(line["audio"]), root, "audio", at("audio"), script, allow) if "audio" in line else None
    timing = _inside(Path(line["timing"]), root, "timing", at("timing"), script, allow) if "timing" in line else None
    pins = line.get("pins")
    if isinstance(pins, str):
        pins = _inside(Path(pins), root, "pins", at("pins"), script, allow)
    edits = _inside(Path(line["edits"]), root, "edits", at("edits"), script, allow) if "edits" in line else None
    # the flag, else --target's preset, the line's own setting, its target's, the defaults'; kept only where true,
    # so a line that shares the head keeps its hash
    if options.standalone:
        settings["standalone"] = True
    elif not options.target and "standalone" in line:
        settings["standalone"] = line["standalone"]
    elif "standalone" not in settings:
        settings["standalone"] = bool(defaults.get("standalone"))
    if not settings["standalone"]:
        del settings["standalone"]
    captions = list(options.captions) if options.captions else line.get("captions", defaults.get("captions"))
    if captions:  # only where asked: a line without captions keeps its settings and hash
        settings["captions"] = list(captions)
    gestures = line.get("gestures", defaults.get("gestures"))
    if gestures not in (None, False):  # only where asked: a line without gestures keeps its settings and hash
        try:
            settings["gestures"] = gesture_options(gestures, at("gestures") if "gestures" in line else "/defaults/gestures").to_dict()
        except ExportError as error:
            raise SchemaError(f"{script}: {error}") from None
    emotion = line.get("emotion", defaults.get("emotion"))
    if emotion is not None:  # likewise only where asked
        try:
            settings["emotion"] = [e.to_dict() for e in emotion_settings(emotion, at("emotion") if "emotion" in line else "/defaults/emotion")]
        except ExportError as error:
            raise SchemaError(f"{script}: {error}") from None
    return LineJob(line["id"], line["text"], head, settings, audio, timing, pins=pins, edits=edits,
                   pins_where=f"{script}: {at('pins')}" if pins is not None else "", scene=line.get("scene"))
