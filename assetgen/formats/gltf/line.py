"""A line's animation as glTF: the head (an avatar passed through, or a document of our own) plus its morph
weights, as .glb or .gltf (+ a shared head buffer); every line of a head as named clips in one file; and the
fast check every animation passes before it is written."""
from __future__ import annotations

import os
import struct
from pathlib import Path
from urllib.parse import quote, unquote

import numpy as np
import orjson

from ...atomic import write_bytes
from ...errors import OutputError
from ...head.model import HeadRig
from ..suffixes import packed
from . import avatar as gltf_avatar
from . import container
from .head import head_part

FLOAT = 5126  # an accessor's componentType (pygltflib.FLOAT)


def write_line(head: HeadRig, curves, name: str, path: Path, interpolation: str = "cubic", audio: dict | None = None,
               lods: tuple[HeadRig, ...] = (), head_buffer: Path | None = None, head_turn=None,
               compression: str = "keep", textures: str = "keep") -> Path:
    """The head with one animation of morph weights, as .glb or .gltf + .bin, atomically.

    A glTF avatar (``head.source``) passes through whole (``gltf_avatar``): the animation drives every node
    whose mesh carries the channels, each sampler holding every target of its mesh. Other heads (OBJ, USD,
    the ``pcs`` rig, levels of detail) get a document of our own, the animation on every level's node.
    CUBICSPLINE from exact keys (at the knots alone when they hold the curves, ``Curves.breaks``), else LINEAR
    samples. glTF CUBICSPLINE stores per key all in-tangents, then
    all values, then all out-tangents, in units per second. ``audio`` = {"uri", "mimeType"[, "mp3"]} adds the
    sidecar to MSFT_audio_emitter and the animation's extras, and an MP3 sidecar to KHR_audio_emitter (both
    in extensionsUsed only: Babylon refuses files that require an unratified extension). ``lods``: lighter
    levels of ``head`` (see ``head_document``). ``head_buffer``: the head's binary part goes to that shared file
    (written when it differs) and the line's own binary part (a .glb's BIN chunk, a .gltf's ``.bin``) holds just
    its animation, so the lines of a dialogue do not each carry a copy of the head.

    ``head_turn`` (``gestures.layer.HeadTurn``): the head's rotation as LINEAR node rotation keys at the curves' key
    times (``head_turn_channels``); None writes the weights alone, byte for byte as without it.

    ``compression`` / ``textures`` ("keep", or "none" / "png"): an avatar's meshopt and quantized data decoded into
    float buffers, its WebP textures as PNG (``avatar.avatar_document``).
    """
    nodes = []
    if not lods and gltf_avatar.is_avatar(head.source):
        template, head_blob, extra_buffers = gltf_avatar.avatar_parts(head.source, compression, textures)
        nodes = gltf_avatar.animated_nodes(template, curves.channels)
    own = not nodes
    if own:
        template, head_blob = head_part((head, *lods))
        head_blob, extra_buffers = _padded(head_blob), []
        nodes = [(node, list(head.shape_names)) for node in range(1 + len(lods))]
    # the head's part is shared by every line of it: the line's document copies what it changes (the lists it
    # appends to, the scenes), and its animation's bytes go after the head's, which are not copied
    doc = {key: value for key, value in template.items() if key != "buffers"}
    for key in ("accessors", "bufferViews"):
        if key in doc:
            doc[key] = list(doc[key])
    if "scenes" in doc:
        doc["scenes"] = [dict(scene) for scene in doc["scenes"]]
    doc.setdefault("accessors", [])
    doc.setdefault("bufferViews", [])
    head_size, head_views = len(head_blob), len(doc["bufferViews"])
    tail = _Tail(head_size)
    _add_animation(doc, tail, curves, name, interpolation, audio, nodes, path, every_key=head_turn is not None)
    if head_turn is not None:
        _add_head_turn(doc, tail, curves, nodes, head_turn, own)
    container.pad(tail)
    problems = animation_problems(doc)
    if problems:  # never written: an engine would refuse it, or play it wrong
        raise OutputError(f"{path}: the file would be invalid glTF ({'; '.join(problems)}); nothing was written")
    path = Path(path)
    if head_buffer is None:
        return container.write(doc, head_blob + tail, path, extra_buffers)
    return _save_shared(doc, template["bufferViews"] if head_views else [], head_blob, bytes(tail), path, Path(head_buffer),
                        extra_buffers)


class _Tail(bytearray):
    """The bytes of a line's buffer 0 after the head's first ``base`` (a multiple of 16), which it does not copy."""

    def __init__(self, base: int = 0):
        super().__init__()
        self.base = base


_PADDED: dict[int, tuple[bytes, bytes]] = {}  # a head part's bytes (by id) → them zero-padded to 16


def _padded(blob: bytes) -> bytes:
    """``blob`` zero-padded to a multiple of 16 bytes, where a line's animation starts; the copy made once per head."""
    if len(blob) % 16 == 0:
        return blob
    cached = _PADDED.get(id(blob))
    if cached is None or cached[0] is not blob:
        if len(_PADDED) >= 4:
            _PADDED.pop(next(iter(_PADDED)))
        cached = _PADDED[id(blob)] = (blob, bytes(container.pad(bytearray(blob), 16)))
    return cached[1]


_HELD: dict[str, tuple[tuple[int, int, int], bytes]] = {}  # a shared head buffer → (its stat when checked, its bytes)


def _holds(path: Path, data: bytes) -> bool:
    """Whether the file at ``path`` holds ``data``: read and compared once per version of the file (size, mtime,
    inode), not again for every line of the head."""
    try:
        stat = os.stat(path)
    except OSError:
        return False
    stamp = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
    known = _HELD.get(str(path))
    if known is not None and known[0] == stamp and (known[1] is data or known[1] == data):
        return True
    try:  # a megabyte read back from the page cache (0.2 ms) is cheaper than hashing it
        same = stat.st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False
    if same:
        _remember(path, data, stamp)
    return same


def _remember(path: Path, data: bytes, stamp: tuple[int, int, int] | None = None) -> None:
    if stamp is None:
        try:
            stat = os.stat(path)
        except OSError:
            return
        stamp = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
    if len(_HELD) >= 16 and str(path) not in _HELD:
        _HELD.pop(next(iter(_HELD)))
    _HELD[str(path)] = (stamp, data)


_MOVED: dict[tuple[int, int], tuple[list, list]] = {}  # (id of a head's views, buffer) → (the views, them moved)


def _moved_views(views: list[dict], buffer: int) -> list[dict]:
    """A head's buffer views (``_moved``) reading ``buffer`` where they read buffer 0, made once per head: the line's
    documents share them and nothing changes them."""
    key = (id(views), buffer)
    cached = _MOVED.get(key)
    if cached is None or cached[0] is not views:
        if len(_MOVED) >= 8:
            _MOVED.pop(next(iter(_MOVED)))
        cached = _MOVED[key] = (views, [_moved(view, 0, buffer) for view in views])
    return cached[1]


def _save_shared(doc: dict, head_views: list[dict], head: bytes, own: bytes, path: Path, head_buffer: Path,
                 extra_buffers: list[dict]) -> Path:
    """The line's file with the head's bytes in the shared ``head_buffer``: a .gltf's buffer 0 is that file and its
    last, ``ID.bin``, the animation; a .glb's buffer 0 is its BIN chunk, the animation (glTF 2.0 §4.4.3.3: the
    chunk is the first buffer), and the head its last buffer, by URI. ``head_views``: the head's buffer views, the
    first of ``doc``'s; ``own``: the animation's bytes, which follow the head's."""
    if not _holds(head_buffer, head):  # every line of the head writes the same bytes: the first writes them
        write_bytes(head_buffer, head)
        _remember(head_buffer, head)
    head_size = len(head)
    shared = {"byteLength": head_size, "uri": quote(Path(os.path.relpath(head_buffer, path.parent)).as_posix())}
    animation = 0 if packed(path) else 1 + len(extra_buffers)
    for view in doc["bufferViews"][len(head_views):]:
        view["buffer"], view["byteOffset"] = animation, view["byteOffset"] - head_size
    if packed(path):  # the chunk, the avatar's extra buffers, then the head by URI
        doc = {**doc, "bufferViews": _moved_views(head_views, 1 + len(extra_buffers)) + doc["bufferViews"][len(head_views):]}
        return container.write(doc, own, path, [*extra_buffers, shared])
    bin_path = container.sidecar(path)
    write_bytes(bin_path, own)
    doc = {**doc, "buffers": [shared] + list(extra_buffers) + [{"byteLength": len(own), "uri": bin_path.name}]}
    return write_bytes(path, container.gltf_text(doc))


def _moved(view: dict, old: int, new: int, shift: int = 0) -> dict:
    """A copy of a buffer view (the head's are shared between lines) reading buffer ``new`` ``shift`` bytes further on
    where it read buffer ``old``, its meshopt source too (EXT_meshopt_compression names the buffer of the compressed
    bytes)."""
    def moved(holder: dict) -> dict:
        if holder.get("buffer") != old:
            return dict(holder)
        return {**holder, "buffer": new, **({"byteOffset": holder.get("byteOffset", 0) + shift} if shift else {})}

    view = moved(view)
    meshopt = (view.get("extensions") or {}).get("EXT_meshopt_compression")
    if meshopt:
        view["extensions"] = {**view["extensions"], "EXT_meshopt_compression": moved(meshopt)}
    return view


def write_clips(path: Path, lines: list[tuple[str, Path]], changed: set[str] | None = None,
                referenced: bool = False) -> Path:
    """One GLB of the head with every line as a named animation (clip), how engines import dialogue: the
    first line's file (the avatar and its clip), plus each other line's weights animation, renamed to its id.
    The lines were written for the same head, basis and levels, so their documents agree node for node; each
    clip's audio, if any, is referenced from ``extras.audio`` relative to ``path``.

    ``referenced``: the lines share the head's buffer (not standalone), and so does the clip file: it holds JSON
    alone, the head by the lines' shared buffer and each clip's keys where its line's GLB holds them, by URI
    (``_referencing_clips``). Else it copies the head and every clip's keys into its own BIN chunk.

    ``changed``: ``path`` already holds these very lines, and only the clips of these ids differ: the others are
    copied from it instead of from 500 line files. The bytes are the same either way."""
    path = Path(path)
    if referenced:
        return _referencing_clips(path, lines, changed)
    source = _clip_source(path, [i for i, _ in lines]) if changed is not None else None
    doc, blob = None, bytearray()
    animations = []
    for k, (line_id, line_path) in enumerate(lines):
        reuse = source is not None and line_id not in changed
        if doc is None and reuse:
            doc, blob, extra_buffers = _first_part(*source, len(lines))
            base = doc["animations"][0]
            samplers = base["samplers"]
        elif reuse:
            base, samplers = _copy_clip(*source, k, doc, blob)
        elif doc is None:
            doc, blob, extra_buffers = _inlined(line_path)
            _without_line_sound(doc)
            base = doc["animations"][0]
            samplers = base["samplers"]
        else:  # only its JSON and its animation's bytes are read: a re-bake of one line reads kB per line, not the head
            base, samplers = _copy_animation(line_path, doc, blob)
        animations.append(_clip(line_id, base, samplers, line_path, path, reuse))
    doc["animations"] = animations + doc["animations"][1:]  # the avatar's own animations after the clips
    doc.pop("buffers", None)
    container.pad(blob)
    problems = animation_problems(doc)
    if problems:
        raise OutputError(f"{path}: the file would be invalid glTF ({'; '.join(problems)}); nothing was written")
    return container.write(doc, blob, path, extra_buffers)


def _referencing_clips(path: Path, lines: list[tuple[str, Path]], changed: set[str] | None) -> Path:
    """``write_clips`` for lines that share the head's buffer: a GLB without a BIN chunk whose buffers are the first
    line's file, the avatar's extra buffers, the head's shared buffer, then each other line's file. A line GLB's
    bytes are a buffer like any (glTF 2.0 §3.6.1.1: the resource at the URI): its clip's buffer views read them
    where its BIN chunk begins. So the keys are stored once, in the line, and a changed line rewrites its own
    file and this JSON, not 500 clips' keys."""
    source = _clip_json(path, [i for i, _ in lines]) if changed is not None else None
    doc: dict | None = None
    animations = []
    for k, (line_id, line_path) in enumerate(lines):
        reuse = source is not None and line_id not in changed
        if reuse:  # the clip as this file holds it: its line's file is the same
            base = source["animations"][k]
            if doc is None:
                doc = _first_referencing_part(source, len(lines))
                samplers = base["samplers"]
            else:
                samplers = _append_referenced(base, source, doc, 0)
        else:
            try:
                with open(line_path, "rb") as f:
                    line_doc, start = container.read_json_chunk(f)
                    size = os.fstat(f.fileno()).st_size
            except OSError as error:
                raise _unreadable(line_path, error) from None
            own = {"byteLength": size, "uri": quote(Path(os.path.relpath(line_path, path.parent)).as_posix())}
            base = line_doc["animations"][0]
            if doc is None:
                doc = _as_referenced(line_doc, line_path, path, own, start)
                samplers = base["samplers"]
            else:
                line_doc["buffers"] = [own]
                samplers = _append_referenced(base, line_doc, doc, start)
        animations.append(_clip(line_id, base, samplers, line_path, path, reuse))
    doc["animations"] = animations + doc["animations"][1:]
    problems = animation_problems(doc)
    if problems:
        raise OutputError(f"{path}: the file would be invalid glTF ({'; '.join(problems)}); nothing was written")
    return write_bytes(path, container.glb(orjson.dumps(doc), None))


def _as_referenced(line_doc: dict, line_path: Path, path: Path, own: dict, start: int) -> dict:
    """The first line's document as a clip file at ``path`` begins: its BIN chunk read from the line's file
    (``own``, from byte ``start``), its other URIs relative to ``path``, its sound (one line's) taken off."""
    doc = dict(line_doc)
    buffers = [own]
    for buffer in line_doc["buffers"][1:]:
        if "uri" in buffer:
            target = os.path.relpath(line_path.parent / unquote(buffer["uri"]), path.parent)
            buffer = {**buffer, "uri": quote(Path(target).as_posix())}
        buffers.append(buffer)
    doc["buffers"] = buffers
    doc["bufferViews"] = [_moved(view, 0, 0, start) for view in line_doc["bufferViews"]]
    _without_line_sound(doc)
    return doc


_SOUNDS = ("MSFT_audio_emitter", "KHR_audio_emitter")


def _without_line_sound(doc: dict) -> None:
    """The first line's document as a clip file begins it: without that line's sound (each clip names its own
    in ``extras.audio``), and without the extension lists that leaves empty."""
    for key in _SOUNDS:
        doc.get("extensions", {}).pop(key, None)
        for scene in doc.get("scenes", []):
            scene.get("extensions", {}).pop(key, None)
    doc["extensionsUsed"] = [e for e in doc.get("extensionsUsed", []) if e not in _SOUNDS]
    for key in ("extensions", "extensionsUsed"):
        if not doc.get(key):
            doc.pop(key, None)


def _clip(line_id: str, base: dict, samplers: list[dict], line_path: Path, path: Path, copied: bool) -> dict:
    """The clip of a line's animation ``base``, named by its id, its audio relative to the clip file at ``path``
    (``copied`` from that file: already relative to it)."""
    clip = {"name": line_id, "samplers": samplers, "channels": base["channels"]}
    if copied:
        clip.update({key: base[key] for key in ("extras",) if key in base})
    elif audio := (base.get("extras") or {}).get("audio"):
        relative = os.path.relpath(line_path.parent / audio["uri"], path.parent)
        clip["extras"] = {"audio": {**audio, "uri": Path(relative).as_posix()}}
    return clip


def _unreadable(line_path: Path, error: OSError) -> OutputError:
    """A line's file a clip file reads, gone or unreadable since the line was baked."""
    return OutputError(f"{line_path}: the clip file reads this line's file, which cannot be read ({error.strerror or error}); "
                       "bake again with --force")


def _append_referenced(animation: dict, source: dict, doc: dict, shift: int) -> list[dict]:
    """``animation``'s samplers (from the document ``source``) pointing at copies of their accessors and buffer
    views appended to ``doc``, each view ``shift`` bytes further on in a copy of its buffer appended too; samplers
    that share an accessor (a line's key times) share its copy, views of one buffer one copy of it."""
    accessors: dict[int, int] = {}
    buffers: dict[int, int] = {}

    def copy(index: int) -> int:
        if index not in accessors:
            accessor = dict(source["accessors"][index])
            view = dict(source["bufferViews"][accessor["bufferView"]])
            if view["buffer"] not in buffers:
                doc["buffers"].append(source["buffers"][view["buffer"]])
                buffers[view["buffer"]] = len(doc["buffers"]) - 1
            view["buffer"] = buffers[view["buffer"]]
            if shift:
                view["byteOffset"] = view.get("byteOffset", 0) + shift
            doc["bufferViews"].append(view)
            accessor["bufferView"] = len(doc["bufferViews"]) - 1
            doc["accessors"].append(accessor)
            accessors[index] = len(doc["accessors"]) - 1
        return accessors[index]

    return [{**sampler, "input": copy(sampler["input"]), "output": copy(sampler["output"])} for sampler in animation["samplers"]]


def _first_referencing_part(old: dict, count: int) -> dict:
    """A referencing clip file of ``count`` lines cut back to its first line's part: the head, that line's clip and
    the avatar's own animations, with the buffers before the other lines'."""
    animations = old["animations"]
    appended = [i for a in animations[1:count] for sampler in a["samplers"] for i in (sampler["input"], sampler["output"])]
    accessors = min(appended) if appended else len(old["accessors"])
    views = min((old["accessors"][i]["bufferView"] for i in appended), default=len(old["bufferViews"]))
    buffers = old["bufferViews"][views]["buffer"] if views < len(old["bufferViews"]) else len(old["buffers"])
    return {**old, "accessors": old["accessors"][:accessors], "bufferViews": old["bufferViews"][:views],
            "buffers": old["buffers"][:buffers], "animations": [animations[0]] + animations[count:]}


def _clip_json(path: Path, ids: list[str]) -> dict | None:
    """The JSON of the referencing clip file at ``path`` when it holds clips of these ids in this order; else None
    (every line's file is read)."""
    try:
        with open(path, "rb") as f:
            old, _ = container.read_json_chunk(f)
        referencing = "uri" in old["buffers"][0]
        names = [a.get("name") for a in old.get("animations", [])[: len(ids)]]
    except (OSError, ValueError, KeyError, IndexError, TypeError, struct.error):
        return None
    return old if referencing and ids and names == ids else None


def _clip_source(path: Path, ids: list[str]) -> tuple[dict, bytes] | None:
    """(JSON, BIN chunk) of the clip file at ``path`` when it holds clips of these ids in this order, to copy the
    unchanged ones from; None when it cannot serve (unreadable, other lines): then every line's file is read."""
    try:
        with open(path, "rb") as f:
            old, offset = container.read_json_chunk(f)  # a GLB assetgen wrote: its BIN chunk follows the JSON
            f.seek(offset)
            chunk = memoryview(f.read())[: old["buffers"][0]["byteLength"]]  # a view: 25 MB are not copied twice
    except (OSError, ValueError, KeyError, IndexError, TypeError, struct.error):
        return None
    names = [a.get("name") for a in old.get("animations", [])[: len(ids)]]
    return (old, chunk) if offset and ids and names == ids else None


def _first_part(old: dict, chunk: bytes, count: int) -> tuple[dict, bytearray, list[dict]]:
    """A clip file of ``count`` lines cut back to its first line's part, as ``write_clips`` begins it: the head,
    that line's clip and the avatar's own animations; (JSON, bytes, the avatar's extra buffers)."""
    animations = old["animations"]
    appended = [i for a in animations[1:count] for sampler in a["samplers"] for i in (sampler["input"], sampler["output"])]
    accessors = min(appended) if appended else len(old["accessors"])  # the copies begin where the first line's end
    views = min((old["accessors"][i]["bufferView"] for i in appended), default=len(old["bufferViews"]))
    start = old["bufferViews"][views]["byteOffset"] if views < len(old["bufferViews"]) else len(chunk)
    doc = {**old, "accessors": old["accessors"][:accessors], "bufferViews": old["bufferViews"][:views],
           "animations": [animations[0]] + animations[count:]}
    extra_buffers = doc.pop("buffers", [])[1:]
    return doc, bytearray(chunk[:start]), extra_buffers


def _copy_clip(old: dict, chunk: bytes, k: int, doc: dict, blob: bytearray) -> tuple[dict, list[dict]]:
    """Clip ``k`` of an old clip file, its accessors' data appended to ``doc`` and ``blob`` as ``_copy_animation``
    appends a line's: the same order, the same padding, so the same bytes."""
    base = old["animations"][k]

    def read(view: dict) -> bytes:
        offset = view.get("byteOffset", 0)
        return chunk[offset : offset + view["byteLength"]]

    return base, _append_samplers(base, old, read, doc, blob)


def _append_samplers(animation: dict, source: dict, read, doc: dict, blob: bytearray) -> list[dict]:
    """``animation``'s samplers (from the document ``source``) pointing at copies of their accessors appended to ``doc``
    and ``blob``, each accessor's data read by ``read(view)``; samplers that share an accessor (a line's key times)
    share its copy."""
    copied: dict[int, int] = {}

    def copy(index: int) -> int:
        if index not in copied:
            accessor = dict(source["accessors"][index])
            data = read(source["bufferViews"][accessor["bufferView"]])
            container.pad(blob)
            doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
            blob.extend(data)
            accessor["bufferView"] = len(doc["bufferViews"]) - 1
            doc["accessors"].append(accessor)
            copied[index] = len(doc["accessors"]) - 1
        return copied[index]

    return [{**sampler, "input": copy(sampler["input"]), "output": copy(sampler["output"])} for sampler in animation["samplers"]]


def _inlined(line_path: Path) -> tuple[dict, bytearray, list[dict]]:
    """A line GLB as one self-contained document: (JSON, the shared head buffer it references then its BIN chunk,
    the avatar's extra buffers): the bytes a standalone line holds, in the same places."""
    try:
        data = line_path.read_bytes()
    except OSError as error:
        raise _unreadable(line_path, error) from None
    doc, chunk = container.read(line_path, data)
    buffers = doc.get("buffers", [])
    shared = [i for i, b in enumerate(buffers) if i > 0 and "uri" in b]  # ours, the last: the extras keep theirs
    if not shared:
        return doc, bytearray(chunk or b""), buffers[1:]
    index = shared[-1]
    try:
        blob = bytearray((line_path.parent / unquote(buffers[index]["uri"])).read_bytes())
    except OSError as error:
        raise OutputError(f"{line_path}: its head buffer {buffers[index]['uri']} cannot be read ({error.strerror}); "
                          "bake again with --force") from None
    container.pad(blob, 16)  # as write_line pads the head before the animation
    base = len(blob)
    blob.extend(chunk or b"")
    doc["bufferViews"] = [_moved(_moved(view, 0, 0, base), index, 0) for view in doc["bufferViews"]]
    del buffers[index]
    return doc, blob, buffers[1:]


def _copy_animation(line_path: Path, doc: dict, blob: bytearray) -> tuple[dict, list[dict]]:
    """A line GLB's first animation, its accessors' data appended to ``doc`` and ``blob``: (animation, samplers
    pointing at the copies). Reads the JSON chunk and the animation's byte ranges only."""
    try:
        f = open(line_path, "rb")
    except OSError as error:
        raise _unreadable(line_path, error) from None
    with f:
        line_doc, chunk = container.read_json_chunk(f)

        def read(view: dict) -> bytes:
            f.seek(chunk + view.get("byteOffset", 0))
            return f.read(view["byteLength"])

        base = line_doc["animations"][0]
        return base, _append_samplers(base, line_doc, read, doc, blob)


def animation_problems(doc: dict) -> list[str]:
    """The project's fast check of a document's weight animations (glTF 2.0 §3.11, §5.7), before it is written:
    each sampler's output holds keys × the targets of every mesh it drives (× 3 for CUBICSPLINE), its input is
    float seconds increasing strictly, and every channel points at a node with a mesh of morph targets."""
    # Apart from validate's glTF rules on purpose: those read a written file through pygltflib and decode its
    # values; this runs on the dict about to be written, before any bytes exist, and its messages name the
    # channel the writer got wrong (the output count is the same glTF 2.0 §5.7 rule as validate's).
    problems = []
    accessors, nodes, meshes = doc.get("accessors", []), doc.get("nodes", []), doc.get("meshes", [])
    for a, animation in enumerate(doc.get("animations", [])):
        for c, channel in enumerate(animation.get("channels", [])):
            target = channel.get("target", {})
            if target.get("path") != "weights":
                continue
            where = f"/animations/{a}/channels/{c}"
            node = target.get("node")
            if node is None or not 0 <= node < len(nodes) or "mesh" not in nodes[node]:
                problems.append(f"{where}: drives a node without a mesh")
                continue
            targets = len((meshes[nodes[node]["mesh"]].get("primitives") or [{}])[0].get("targets", []))
            sampler = animation["samplers"][channel["sampler"]]
            keys = accessors[sampler["input"]]["count"]
            per_key = 3 if sampler.get("interpolation") == "CUBICSPLINE" else 1
            if accessors[sampler["output"]]["count"] != keys * targets * per_key:
                problems.append(f"{where}: sampler {channel['sampler']} holds {accessors[sampler['output']]['count']} values; "
                                f"{keys} keys × {targets} targets{' × 3' if per_key == 3 else ''} are needed")
            bounds = accessors[sampler["input"]]
            if keys > 1 and not bounds.get("min", [0.0])[0] < bounds.get("max", [0.0])[0]:
                problems.append(f"{where}: key times do not increase")
    return problems


def head_turn_channels(doc: dict, nodes: list[tuple[int, list[str]]], turn, times: np.ndarray,
                       own: bool) -> list[tuple[int, str, np.ndarray]]:
    """(node, "rotation" or "translation", (T, 4) or (T, 3) values) that turn the head by ``turn`` at ``times``.

    The node: the joint ``turn.joint`` finds among the nodes' names (the head, else the neck: it turns about its own
    origin, so its translation stays); else the root of the first animated mesh's node tree, about ``turn.pivot``
    (its translation then moves too: c + R(t₀ − c)); a document of our own turns each level's node so. The rotation is
    the head frame's, expressed in the node's parent frame, and applied before the node's own rest rotation. [] when
    the node cannot be turned by TRS keys (a ``matrix`` node, a parent frame that is not a rotation) or the mesh is
    skinned without a named joint (glTF ignores a skinned mesh's node transform)."""
    from ...gestures.layer import quaternions
    from ...head.pivot import local_matrix, node_world_matrices

    all_nodes = doc.get("nodes", [])
    if own:
        targets = [index for index, _ in nodes]
        pivot = turn.pivot
    else:
        found = turn.joint([str(n.get("name", "")) for n in all_nodes])
        if found:
            targets = [found[1]]
            pivot = None
        else:
            parent = {child: i for i, node in enumerate(all_nodes) for child in node.get("children", [])}
            root = nodes[0][0] if nodes else None
            if root is None or "skin" in all_nodes[root]:
                return []
            while root in parent:
                root = parent[root]
            targets, pivot = [root], turn.pivot
    world = node_world_matrices(all_nodes)
    parent_of = {child: i for i, node in enumerate(all_nodes) for child in node.get("children", [])}
    rotations = turn.matrices(times)  # (T, 3, 3) in the head's frame: the world's, for a head read through its nodes
    out = []
    for node in targets:
        if "matrix" in all_nodes[node]:
            return []
        above = world[parent_of[node]] if node in parent_of else np.eye(4)
        linear = above[:3, :3]
        scale = np.cbrt(abs(np.linalg.det(linear)))
        frame = linear / scale if scale > 0 else linear
        if not np.allclose(frame @ frame.T, np.eye(3), atol=1e-6):
            return []
        local = np.einsum("ji,tjk,kl->til", frame, rotations, frame)  # frame⁻¹ R frame: R in the parent's axes
        rest = local_matrix(all_nodes[node])
        rest_rotation = rest[:3, :3] / np.linalg.norm(rest[:3, :3], axis=0)
        out.append((node, "rotation", quaternions(local @ rest_rotation)))
        if pivot is not None:
            centre = (np.linalg.inv(above) @ np.append(pivot, 1.0))[:3]  # the pivot in the parent's frame
            t0 = rest[:3, 3]
            out.append((node, "translation", centre + np.einsum("tij,j->ti", local, t0 - centre)))
    return out


def _accessor(doc: dict, blob: bytearray, values: np.ndarray, bounds: bool = False, kind: str = "SCALAR") -> int:
    """A float32 accessor of ``values`` (flat) appended to ``doc`` and ``blob`` (buffer 0, or its ``_Tail``), its view
    4-byte aligned."""
    container.pad(blob)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": getattr(blob, "base", 0) + len(blob), "byteLength": values.nbytes})
    blob.extend(np.ascontiguousarray(values, dtype=np.float32).tobytes())
    count = len(values) // {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
    entry = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": FLOAT, "count": count, "type": kind}
    if bounds:
        entry.update(min=[float(values.min())], max=[float(values.max())])
    doc["accessors"].append(entry)
    return len(doc["accessors"]) - 1


def _add_head_turn(doc: dict, blob: bytearray, curves, nodes: list[tuple[int, list[str]]], turn, own: bool) -> None:
    """The head's turn as LINEAR rotation (and translation) channels of the line's animation (the first), at the
    weights' key times (their input accessor)."""
    animation = doc["animations"][0]
    times = animation["samplers"][0]["input"]
    for node, kind, values in head_turn_channels(doc, nodes, turn, curves.times, own):
        output = _accessor(doc, blob, values.astype(np.float32).ravel(), kind="VEC4" if kind == "rotation" else "VEC3")
        animation["samplers"].append({"input": times, "output": output, "interpolation": "LINEAR"})
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1, "target": {"node": node, "path": kind}})


def _add_animation(doc: dict, blob: bytearray, curves, name: str, interpolation: str, audio: dict | None,
                   nodes: list[tuple[int, list[str]]], path: Path, every_key: bool = False) -> None:
    """The line's weights as the document's first animation. CUBICSPLINE keys at the knots alone (``curves.breaks``)
    where they hold the curves exactly, unless ``every_key`` (the head turn's LINEAR keys share the key times)."""
    def accessor(values: np.ndarray, bounds: bool = False) -> int:
        return _accessor(doc, blob, values, bounds)

    exact = interpolation == "cubic" and curves.in_tangents is not None
    if not (np.isfinite(curves.weights).all() and np.isfinite(curves.times).all()):
        raise ValueError(f"{path}: animation values are not finite")  # a solver bug: never write it
    parts = [curves.in_tangents, curves.weights, curves.out_tangents] if exact else [curves.weights]
    key_times = curves.times
    if exact and curves.breaks is not None and not every_key:
        key_times, parts = key_times[curves.breaks], [part[curves.breaks] for part in parts]
    times = accessor(key_times.astype(np.float32), bounds=True)
    samplers: dict[tuple[str, ...], int] = {}
    animation_samplers, channels = [], []
    for node, targets in nodes:
        key = tuple(targets)
        if key not in samplers:
            # a sampler holds every morph target of the mesh, in the mesh's order (glTF 2.0 §5.7: output
            # count = keys × targets): the targets no channel drives stay at 0
            position = {t: i for i, t in enumerate(targets)}
            columns = [position.get(c, -1) for c in curves.channels]
            keep = [k for k, c in enumerate(columns) if c >= 0]
            stacked = np.zeros((len(key_times), len(parts), len(targets)))
            for p, values in enumerate(parts):
                stacked[:, p, [columns[k] for k in keep]] = values[:, keep]
            output = (stacked if exact else stacked[:, 0]).astype(np.float32)
            samplers[key] = len(animation_samplers)
            animation_samplers.append({"input": times, "output": accessor(output.ravel()),
                                       "interpolation": "CUBICSPLINE" if exact else "LINEAR"})
        channels.append({"sampler": samplers[key], "target": {"node": node, "path": "weights"}})
    animation = {"name": name, "samplers": animation_samplers, "channels": channels}
    used = list(doc.get("extensionsUsed", []))
    extensions = dict(doc.get("extensions", {}))
    if audio is not None:
        animation["extras"] = {"audio": {"uri": audio["uri"], "mimeType": audio["mimeType"], "startTime": 0.0}}
        extensions["MSFT_audio_emitter"] = {"clips": [{"uri": audio["uri"]}],
                                            "emitters": [{"name": name, "type": "global", "clips": [{"clip": 0}]}]}
        animation["extensions"] = {"MSFT_audio_emitter": {"events": [{"action": "play", "emitter": 0, "time": 0.0}]}}
        used.append("MSFT_audio_emitter")
        if audio.get("mp3"):  # the KHR_audio_emitter draft takes audio/mpeg only: one global emitter on the scene
            extensions["KHR_audio_emitter"] = {
                "audio": [{"uri": audio["mp3"], "mimeType": "audio/mpeg"}],
                "sources": [{"name": name, "audio": 0, "autoPlay": True, "loop": False, "gain": 1.0}],
                "emitters": [{"name": name, "type": "global", "gain": 1.0, "sources": [0]}]}
            if doc.get("scenes"):
                scene = doc["scenes"][doc.get("scene", 0)]
                scene["extensions"] = {**scene.get("extensions", {}), "KHR_audio_emitter": {"emitters": [0]}}
            used.append("KHR_audio_emitter")
    doc["animations"] = [animation] + list(doc.get("animations", []))  # ours first: players default to clip 0
    if used:
        doc["extensionsUsed"] = list(dict.fromkeys(used))
    if extensions:
        doc["extensions"] = extensions
