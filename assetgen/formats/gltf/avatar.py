"""A glTF avatar passed through whole: the input document, every node, mesh, skin, material, texture, image,
animation and extension kept as they are, ready for a line's animation to be added (``line.write_line``).

Buffers become one binary chunk: the GLB's own, then data URIs and external ``.bin`` files, each 16-byte
aligned (buffer views and EXT_meshopt_compression views are re-pointed into it). External images are copied
into it as buffer views, so the output stands alone wherever it is written. Compressed data stays compressed:
EXT_meshopt_compression views and their fallback buffers, and KHR_mesh_quantization accessors, are kept with
the same required extensions (decoding them would grow the file several-fold and lose nothing a consumer
that reads the input cannot read).
"""
from __future__ import annotations

import base64
from pathlib import Path

import orjson

from ...errors import HeadImportError
from ..suffixes import GLTF_SUFFIXES
from . import container
from .check import check_document
from .draco import uses_draco

ALIGN = 16
IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp", ".ktx2": "image/ktx2"}
_CACHE: dict[tuple[str, int, int], tuple[bytes, bytes, bytes]] = {}


def is_avatar(path: Path | None) -> bool:
    return path is not None and Path(path).suffix.lower() in GLTF_SUFFIXES and Path(path).is_file()


def _read_uri(path: Path, uri: str, what: str) -> bytes:
    if not isinstance(uri, str):
        raise HeadImportError(f"{path}: {what} uri {uri!r} is not a file name or data URI; re-export the avatar")
    if uri.startswith("data:"):
        try:
            return base64.b64decode(uri.split(",", 1)[1])
        except (IndexError, ValueError):
            raise HeadImportError(f"{path}: {what} '{uri[:40]}...' is not base64 data; re-export the avatar") from None
    try:
        return (path.parent / uri).read_bytes()
    except (OSError, ValueError) as error:
        raise HeadImportError(f"{path}: {what} '{uri}' cannot be read ({getattr(error, 'strerror', None) or error}); "
                              "keep it beside the file") from None


def avatar_document(path: Path, compression: str = "keep", textures: str = "keep") -> tuple[dict, bytearray, list[dict]]:
    """(document without ``buffers``, the merged binary chunk, the buffers after it) of the avatar at ``path``:
    a fresh copy each call (the caller adds its animation), read once per file version and settings.

    ``compression="none"`` decodes EXT_meshopt_compression and dequantizes KHR_mesh_quantization
    (``decompress``); ``textures="png"`` turns WebP images into PNG (``textures``). "keep" leaves them as they are,
    but Draco-compressed meshes are always decoded."""
    path = Path(path)
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, compression, textures)
    if key not in _CACHE:
        if len(_CACHE) >= 4:
            _CACHE.pop(next(iter(_CACHE)))
        doc, blob, extra = _merged(path)
        if compression == "none" or textures == "png" or uses_draco(doc):
            doc, blob, extra = _converted(path, doc, blob, extra, compression, textures)
        _CACHE[key] = (orjson.dumps(doc), blob, orjson.dumps(extra))  # a fresh copy is one C parse, not a deepcopy
    doc, blob, extra = _CACHE[key]
    return orjson.loads(doc), bytearray(blob), orjson.loads(extra)


_PARTS: dict[tuple, tuple[dict, bytes, list[dict]]] = {}


def avatar_parts(path: Path, compression: str = "keep", textures: str = "keep") -> tuple[dict, bytes, list[dict]]:
    """``avatar_document``'s parts shared, not copied: (document without ``buffers``, the merged binary chunk zero-padded
    to a multiple of 16 bytes, the buffers after it), read once per file version and settings. Never to be changed:
    a line's document copies the lists it appends to (``line.write_line``)."""
    path = Path(path)
    stat = path.stat()
    key = (str(path), stat.st_dev, stat.st_ino, stat.st_mtime_ns, stat.st_size, compression, textures)
    parts = _PARTS.get(key)
    if parts is None:
        doc, blob, extra = avatar_document(path, compression, textures)
        container.pad(blob, ALIGN)
        if len(_PARTS) >= 4:
            _PARTS.pop(next(iter(_PARTS)))
        parts = _PARTS[key] = (doc, bytes(blob), extra)
    return parts


def _merged(path: Path) -> tuple[dict, bytes, list[dict]]:
    doc, glb_blob = container.read(path, path.read_bytes())
    check_document(path, doc)  # read_head checked this file already; a file changed since is checked again
    merged = bytearray()
    where: dict[int, int] = {}  # old buffer → its offset in the merged chunk
    kept: dict[int, int] = {}  # old buffer (a meshopt fallback, no data) → its new index after the chunk
    extra: list[dict] = []
    for i, buffer in enumerate(doc.get("buffers", [])):
        if "uri" not in buffer and glb_blob is not None and i == 0:
            if len(glb_blob) < buffer["byteLength"]:
                raise HeadImportError(f"{path}: buffer 0 holds {len(glb_blob)} bytes but declares {buffer['byteLength']} "
                                      "(is the file cut off?); re-export the avatar")
            data = glb_blob[: buffer["byteLength"]]
        elif "uri" in buffer:
            data = _read_uri(path, buffer["uri"], "buffer")
        else:  # no data of its own: EXT_meshopt_compression's fallback, decoded by the consumer
            kept[i] = 1 + len(extra)
            extra.append({k: v for k, v in buffer.items() if k != "uri"})
            continue
        container.pad(merged, ALIGN)
        where[i] = len(merged)
        merged.extend(data)
    for view in doc.get("bufferViews", []):
        _repoint(view, where, kept)
        meshopt = view.get("extensions", {}).get("EXT_meshopt_compression")
        if meshopt is not None:
            _repoint(meshopt, where, kept)
    for image in doc.get("images", []):
        uri = image.get("uri")
        if uri is None or uri.startswith("data:"):
            continue
        data = _read_uri(path, uri, "image")
        container.pad(merged, ALIGN)
        doc.setdefault("bufferViews", []).append({"buffer": 0, "byteOffset": len(merged), "byteLength": len(data)})
        merged.extend(data)
        image.pop("uri")
        image["bufferView"] = len(doc["bufferViews"]) - 1
        image.setdefault("mimeType", IMAGE_TYPES.get(Path(uri).suffix.lower(), "image/png"))
    doc.pop("buffers", None)
    return doc, bytes(merged), extra


def _converted(path: Path, doc: dict, blob: bytes, extra: list[dict], compression: str,
               textures: str) -> tuple[dict, bytes, list[dict]]:
    from . import decompress
    from . import textures as gltf_textures

    replaced = gltf_textures.png_textures(doc, blob, str(path)) if textures == "png" else {}
    if (compression == "none" or uses_draco(doc)) and decompress.is_compressed(doc):  # Draco: always (decompress)
        doc, out, extra = decompress.decompressed(doc, blob, extra, str(path), replaced)
        return doc, bytes(out), extra
    out = bytearray(blob)
    gltf_textures.replace_views(doc, out, replaced)
    return doc, bytes(out), extra


def _repoint(view: dict, where: dict[int, int], kept: dict[int, int]) -> None:
    old = view.get("buffer", 0)
    if old in where:
        view["buffer"] = 0
        view["byteOffset"] = view.get("byteOffset", 0) + where[old]
    else:
        view["buffer"] = kept[old]


def animated_nodes(doc: dict, channels: tuple[str, ...]) -> list[tuple[int, list[str]]]:
    """(node, its mesh's target names) for every node whose mesh carries any of ``channels``: the head, the
    teeth, the tongue, the eyes."""
    wanted = set(channels)
    out = []
    for index, node in enumerate(doc.get("nodes", [])):
        if "mesh" not in node:
            continue
        mesh = doc["meshes"][node["mesh"]]
        primitives = mesh.get("primitives") or [{}]
        count = len(primitives[0].get("targets", []))
        names = next((extras["targetNames"] for extras in (mesh.get("extras"), primitives[0].get("extras"))
                      if isinstance(extras, dict) and isinstance(extras.get("targetNames"), list) and extras["targetNames"]), None)
        names = [str(n) for n in names] if names else [f"target_{i}" for i in range(count)]
        if count and len(names) == count and wanted & set(names):
            out.append((index, names))
    return out
